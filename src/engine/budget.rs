//! The memory a run will need, estimated from its particle count before any work, and
//! checked against what the machine has, so that a run too large for it stops with both
//! numbers instead of an allocation abort.

use crate::config::{IcGenerator, Params};
use crate::{Error, Result};

/// Bytes per particle of a whole run: the particle store and its half-step copy, the
/// neighbour lists, the gravity pass's copies and the AP3M meshes, which grow with N.
/// Measured as the peak resident memory of `galmix bench step` at N = 10^4 and 10^5 on
/// the Evrard sphere (135 MB and 1.26 GB: BENCHMARKS.md).
pub const BYTES_PER_PARTICLE: u64 = 12_000;

/// The particles the initial conditions will hold, where the parameters say (None for a
/// file, whose size is its own bound).
pub fn particle_count(params: &Params) -> Option<u64> {
    let ic = &params.initial_conditions;
    match ic.generator {
        IcGenerator::Evrard => {
            // a sphere cut from an n_side^3 lattice, and a tracer per gas particle with
            // `tracers`
            let cube = u64::from(ic.evrard.n_side).pow(3);
            Some(if ic.evrard.tracers { 2 * cube } else { cube })
        }
        IcGenerator::Lattice => Some(u64::from(ic.lattice.n_side).pow(3)),
        IcGenerator::Sedov => Some(u64::from(ic.sedov.n_side).pow(3)),
        IcGenerator::Disk => {
            let d = &ic.disk;
            Some(u64::from(d.n_gas) + u64::from(d.n_dark) + u64::from(d.n_star))
        }
        IcGenerator::Sod | IcGenerator::File => None,
    }
}

/// The memory the system says is available now (Linux: MemAvailable), if it says.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuse a run whose estimated memory exceeds `available` bytes.
pub fn check(params: &Params, available: Option<u64>) -> Result<()> {
    let (Some(n), Some(have)) = (particle_count(params), available) else {
        return Ok(());
    };
    let need = n.saturating_mul(BYTES_PER_PARTICLE);
    if need > have {
        return Err(Error::Invalid(format!(
            "the run's {n} particles need about {:.1} GB (about {} kB each), and this machine has {:.1} GB available; reduce the particle counts",
            need as f64 / 1e9,
            BYTES_PER_PARTICLE / 1000,
            have as f64 / 1e9
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_larger_than_the_machine_is_refused_with_both_numbers() {
        let o = |s: &str| vec![s.to_string()];
        let p = Params::disk_preset(63, &o("initial_conditions.disk.n_gas=4000000000")).unwrap();
        let e = check(&p, Some(24_000_000_000)).unwrap_err().to_string();
        assert!(
            e.contains("4000108001 particles") && e.contains("24.0 GB"),
            "{e}"
        );
        let p = Params::disk_preset(63, &[]).unwrap();
        assert_eq!(particle_count(&p), Some(148_001));
        check(&p, Some(24_000_000_000)).unwrap();
        let p = Params::evrard_default(&o("initial_conditions.evrard.n_side=32")).unwrap();
        assert_eq!(particle_count(&p), Some(32_768));
        assert!(available_bytes().is_some_and(|b| b > 0));
    }
}
