//! Shared by the integration tests: parameters from the embedded defaults, the built
//! binary run in a directory (`galmix`), and the GPU
//! adapter (skipped with a printed reason where there is none, unless
//! GALMIX_REQUIRE_GPU is on, as .ci/run sets it, when its absence fails the test).
#![allow(dead_code)] // each test crate uses its own part

use galmix::backend::cpu::CpuBackend;
use galmix::backend::gpu::{describe, AdapterChoice, GpuBackend};
use galmix::backend::{Backend, SphSetup};
use galmix::config::Params;
use galmix::engine::run::{self, RunOptions, Silent, Start};
use galmix::engine::Simulation;
use galmix::particles::{Kind, Particles};
use galmix::sph::kernel::SUPPORT;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

pub fn params(overrides: &[&str]) -> Params {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Params::evrard_default(&o).expect("valid parameters")
}

/// The built binary run with `args` in `dir`; what it printed is echoed for the test log.
/// A command's stdout and stderr together, for assertion messages.
pub fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

pub fn galmix(dir: &Path, args: &[&str]) -> std::process::Output {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the galmix binary starts");
    eprintln!(
        "$ galmix {}\n{}{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// One GPU test at a time: adapters shared by concurrent tests (lavapipe's threads most
/// of all) slow each other down many times over.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Is the switch `var` (GALMIX_REQUIRE_GPU, GALMIX_REQUIRE_PYNBODY) on?
pub fn switch_on(var: &str) -> bool {
    reads_on(std::env::var_os(var).as_deref())
}

/// A switch's value: unset, empty and "0" are off; any other value is on.
fn reads_on(value: Option<&std::ffi::OsStr>) -> bool {
    value.is_some_and(|v| !v.is_empty() && v != "0")
}

pub fn gpu() -> Option<GpuBackend> {
    match GpuBackend::new(AdapterChoice::Any) {
        Ok(g) => {
            eprintln!("adapter: {}", describe(g.adapter()));
            Some(g)
        }
        Err(why) if !switch_on("GALMIX_REQUIRE_GPU") => {
            eprintln!("skipped, no GPU adapter: {why}");
            None
        }
        Err(why) => panic!("GALMIX_REQUIRE_GPU is on but there is no adapter: {why}"),
    }
}

/// A fresh run into `dir` (overwriting), silently.
pub fn run_in(dir: &Path, p: &Params, backend: Box<dyn Backend>) -> run::Summary {
    run::run(
        Start::Fresh(Box::new(p.clone())),
        backend,
        &RunOptions {
            out_dir: Some(dir.to_path_buf()),
            force: true,
        },
        &mut Silent,
    )
    .unwrap()
}

/// A restart from `ckpt` into its own run directory with these overrides, silently.
pub fn restart(ckpt: &Path, overrides: &[&str]) -> run::Summary {
    run::run(
        Start::Restart(
            ckpt.to_path_buf(),
            overrides.iter().map(|s| s.to_string()).collect(),
        ),
        Box::new(galmix::backend::cpu::CpuBackend::new()),
        &RunOptions {
            out_dir: None,
            force: false,
        },
        &mut Silent,
    )
    .unwrap()
}

/// Every file under `dir/sub`, sorted, with contents.
pub fn files(dir: &Path, sub: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join(sub))
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            (
                PathBuf::from(p.file_name().unwrap()),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// The neighbour tolerance of the keep-h case, and the offsets from N of the gas counts
/// inside the previous 2h it gives the particles (in turn).
pub const KEEP_H_TOLERANCE: u32 = 2;
const KEEP_H_OFFSETS: [i64; 6] = [-3, -2, -1, 1, 2, 3];

/// What the density pass must give one particle of the keep-h case.
pub struct KeepH {
    pub h: f64,
    pub count: u32,
    pub kept: bool,
}

/// The keep-h branch of the smoothing-length rule (src/sph/smoothing_length.rs): 2000 gas
/// particles at random in a unit cube, each given a previous h whose 2h holds N + k gas
/// (k from KEEP_H_OFFSETS), with the setup of `sph.neighbour_tolerance = tolerance`.
/// Expected from the brute-force sorted distances: the previous h and its count N + k where
/// |k| <= tolerance, else h afresh (halfway between the N-th and (N+1)-th neighbour over the
/// support, N inside 2h). Particles with two neighbour distances within 1e-4 of each other
/// at a boundary used are left out of the expectations (None), so f32 cannot flip a count.
pub fn keep_h_case(tolerance: u32) -> (Particles, SphSetup, Vec<Option<KeepH>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let mut p = Particles::default();
    for id in 0..2000u64 {
        let x = DVec3::new(rng.gen(), rng.gen(), rng.gen());
        p.push(id, Kind::Gas, 1.0 / 2000.0, x, DVec3::ZERO, 1.0);
    }
    let pr = params(&[
        "gravity.solver=\"none\"",
        &format!("sph.neighbour_tolerance={tolerance}"),
    ]);
    let setup = Simulation::new(pr, p.clone(), Box::new(CpuBackend::new()))
        .unwrap()
        .setup;
    assert_eq!(
        setup.rule.tolerance, tolerance as usize,
        "the parameter reaches the rule"
    );
    let n = setup.rule.n_neighbours;
    let mut expect = Vec::with_capacity(p.len());
    for i in 0..p.len() {
        let mut d: Vec<f64> = (0..p.len())
            .filter(|&j| j != i)
            .map(|j| (p.pos[i] - p.pos[j]).length())
            .collect();
        d.sort_by(f64::total_cmp);
        let k = KEEP_H_OFFSETS[i % KEEP_H_OFFSETS.len()];
        let inside = (n as i64 + k) as usize;
        // a previous h with `inside` gas within 2h
        p.h[i] = 0.5 * (d[inside - 1] + d[inside]) / SUPPORT;
        let clear = |m: usize| d[m] - d[m - 1] > 1e-4 * d[m];
        let kept = k.unsigned_abs() <= tolerance as u64;
        expect.push((clear(inside) && clear(n)).then(|| KeepH {
            h: if kept {
                p.h[i]
            } else {
                0.5 * (d[n - 1] + d[n]) / SUPPORT
            },
            count: if kept { inside as u32 } else { n as u32 },
            kept,
        }));
    }
    (p, setup, expect)
}

/// Runs the density pass of `backend` on the keep-h case and checks every particle's h (to
/// `rel`) and neighbour count (exactly); returns how many kept and how many reset h.
pub fn check_keep_h(backend: &mut dyn Backend, tolerance: u32, rel: f64) -> (usize, usize) {
    let (mut p, setup, expect) = keep_h_case(tolerance);
    backend.density(&mut p, &setup).unwrap();
    let (mut kept, mut reset) = (0, 0);
    for (i, e) in expect.iter().enumerate() {
        let Some(e) = e else { continue };
        let what = if e.kept { "kept" } else { "reset" };
        assert!(
            (p.h[i] - e.h).abs() <= rel * e.h,
            "particle {i}: h {} not {what} ({})",
            p.h[i],
            e.h
        );
        assert_eq!(p.n_neighbours[i], e.count, "particle {i} ({what})");
        if e.kept {
            kept += 1;
        } else {
            reset += 1;
        }
    }
    (kept, reset)
}

#[cfg(test)]
mod tests {
    /// "0" and the empty string are off, as an unset variable is.
    #[test]
    fn zero_reads_as_off() {
        assert!(!super::reads_on(None));
        for (value, on) in [("0", false), ("", false), ("1", true), ("yes", true)] {
            let v = std::ffi::OsStr::new(value);
            assert_eq!(super::reads_on(Some(v)), on, "{value:?}");
        }
    }
}
