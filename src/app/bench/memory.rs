//! The process's peak resident memory, for the bench reports: Linux's VmHWM ("high water
//! mark" of the resident set) from /proc/self/status, the figure `/usr/bin/time -v` gives
//! as its maximum resident set size. Elsewhere there is no such file and the reports say
//! it is unavailable.

use serde::Serialize;

/// Peak resident memory of the process so far, or why it is not known.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PeakMemory {
    Bytes(u64),
    Unavailable(String),
}

impl PeakMemory {
    /// The peak so far (it covers the whole process, every case run before included).
    pub fn now() -> PeakMemory {
        const STATUS: &str = "/proc/self/status";
        match std::fs::read_to_string(STATUS) {
            Ok(text) => vm_hwm(&text).map_or_else(
                || PeakMemory::Unavailable(format!("{STATUS} has no readable VmHWM line")),
                PeakMemory::Bytes,
            ),
            Err(e) => {
                PeakMemory::Unavailable(format!("{STATUS}: {e} (VmHWM is read on Linux only)"))
            }
        }
    }

    /// MiB, for a table column; "-" when unavailable.
    pub fn mib(&self) -> String {
        match self {
            PeakMemory::Bytes(b) => format!("{:.1}", *b as f64 / 1048576.0),
            PeakMemory::Unavailable(_) => "-".into(),
        }
    }
}

impl std::fmt::Display for PeakMemory {
    fn fmt(&self, t: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PeakMemory::Bytes(b) => write!(
                t,
                "peak resident memory: {:.1} MiB ({:.1} MB; the process's VmHWM)",
                *b as f64 / 1048576.0,
                *b as f64 / 1e6
            ),
            PeakMemory::Unavailable(why) => write!(t, "peak resident memory: unavailable ({why})"),
        }
    }
}

/// The bytes of a /proc/PID/status text's `VmHWM:   1234 kB` line.
fn vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let mut words = line["VmHWM:".len()..].split_whitespace();
    let kb: u64 = words.next()?.parse().ok()?;
    (words.next()? == "kB").then_some(kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_high_water_mark() {
        let status =
            "Name:\tgalmix\nVmPeak:\t  500000 kB\nVmHWM:\t   93752 kB\nVmRSS:\t 90000 kB\n";
        assert_eq!(vm_hwm(status), Some(93752 * 1024));
        assert_eq!(vm_hwm("VmRSS:\t 90000 kB\n"), None);
        assert_eq!(vm_hwm("VmHWM:\t 12 MB\n"), None);
        let now = PeakMemory::now();
        if cfg!(target_os = "linux") {
            // this test process holds at least a megabyte
            assert!(matches!(now, PeakMemory::Bytes(b) if b > 1 << 20), "{now}");
        } else {
            assert!(matches!(now, PeakMemory::Unavailable(_)));
        }
        assert_eq!(PeakMemory::Bytes(3 << 20).mib(), "3.0");
        assert!(PeakMemory::Unavailable("no file".into())
            .to_string()
            .contains("unavailable"));
    }
}
