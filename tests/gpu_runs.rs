//! Whole runs on the GPU backend: an Evrard collapse to t = 0.8 on each backend with
//! energies that agree within 1e-3, the same with hierarchical timesteps, two GPU runs
//! that are byte-identical, and tracked particles' neighbour counts and viscous parts
//! against the CPU's.
//!
//! Like tests/gpu_parity.rs these pass with a printed reason where wgpu finds no adapter,
//! unless GALMIX_REQUIRE_GPU is on (set, and not "0").

mod common;
use common::{files, gpu, params, run_in, serial};

use galmix::backend::cpu::CpuBackend;
use galmix::backend::gpu::describe;
use std::path::Path;
use std::process::Command;

/// (time, kinetic, thermal, potential, total) of the energy.csv rows at t = k * every.
fn rows_at_outputs(dir: &Path, every: f64) -> Vec<[f64; 5]> {
    let text = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[1], v[3], v[4], v[5], v[6]]
        })
        .filter(|r| {
            let k = (r[0] / every).round();
            (r[0] - k * every).abs() < 1e-9
        })
        .collect()
}

/// An Evrard collapse by `p` on each backend: the largest |dK|/|W0| and relative
/// differences of thermal, potential and total energy over the rows at t = k * every,
/// printed under `case`.
fn energies_against_the_cpu(case: &str, p: &galmix::config::Params, every: f64) -> [f64; 4] {
    let Some(g) = gpu() else { return [0.0; 4] };
    let adapter = describe(g.adapter());
    let dir = tempfile::tempdir().unwrap();
    let (cpu_dir, gpu_dir) = (dir.path().join("cpu"), dir.path().join("gpu"));
    let sc = run_in(&cpu_dir, p, Box::new(CpuBackend::new()));
    let sg = run_in(&gpu_dir, p, Box::new(g));
    let a = rows_at_outputs(&cpu_dir, every);
    let b = rows_at_outputs(&gpu_dir, every);
    assert_eq!(a.len(), b.len());
    let outputs = (p.run.t_end / every).round() as usize + 1;
    assert!(a.len() >= outputs, "rows at t = 0, {every}, ..., t_end");
    let w0 = a[0][3].abs();
    let mut worst = [0.0f64; 4];
    for (x, y) in a.iter().zip(&b) {
        assert!((x[0] - y[0]).abs() < 1e-12);
        // kinetic against |W(0)| (it starts at zero); the others against themselves
        worst[0] = worst[0].max((x[1] - y[1]).abs() / w0);
        for k in 1..4 {
            worst[k] = worst[k].max((x[k + 1] - y[k + 1]).abs() / x[k + 1].abs());
        }
    }
    eprintln!(
        "{case}: Evrard N = {} to t = {}, cpu {} steps, gpu ({adapter}) {} steps: max |dK|/|W0| {:.2e}, \
         max relative d(thermal) {:.2e}, d(potential) {:.2e}, d(total) {:.2e}; \
         energy conservation cpu {:.2e}, gpu {:.2e}",
        galmix::ic::build(p).unwrap().len(),
        p.run.t_end,
        sc.steps,
        sg.steps,
        worst[0],
        worst[1],
        worst[2],
        worst[3],
        sc.max_energy_error,
        sg.max_energy_error
    );
    worst
}

#[test]
fn evrard_to_t_08_energies_agree_with_the_cpu() {
    let _serial = serial();
    let p = params(&[
        "initial_conditions.evrard.n_side=16",
        "run.t_end=0.8",
        "output.snapshot_interval=0.1",
        "output.checkpoint_every=100000",
    ]);
    let worst = energies_against_the_cpu("global steps", &p, 0.1);
    assert!(worst.iter().all(|&w| w <= 1e-3), "{worst:?}");
}

/// Hierarchical timesteps on the GPU: the active-set passes (density_of,
/// hydro_forces_of) in a whole run, against the CPU's run.
#[test]
fn hierarchical_evrard_energies_agree_with_the_cpu() {
    let _serial = serial();
    let p = params(&[
        "initial_conditions.evrard.n_side=12",
        "run.t_end=0.8",
        "output.snapshot_interval=0.1",
        "output.checkpoint_every=100000",
        "timestep.scheme=\"hierarchical\"",
        "timestep.dt_max=0.1",
    ]);
    let Some(g) = gpu() else { return };
    // the first block already spreads the gas over several bins, so the passes run on
    // part of it
    let particles = galmix::ic::build(&p).unwrap();
    let mut sim = galmix::engine::Simulation::new(p.clone(), particles, Box::new(g)).unwrap();
    sim.advance(sim.dt_next).unwrap();
    eprintln!(
        "bin occupancy after the first block: {:?}",
        sim.bin_occupancy
    );
    assert!(sim.bin_occupancy.iter().filter(|&&n| n > 0).count() >= 2);
    let worst = energies_against_the_cpu("hierarchical steps", &p, 0.1);
    assert!(worst.iter().all(|&w| w <= 1e-3), "{worst:?}");
}

#[test]
fn two_gpu_runs_are_byte_identical() {
    let _serial = serial();
    let (Some(g1), Some(g2)) = (gpu(), gpu()) else {
        return;
    };
    let p = params(&[
        "initial_conditions.evrard.n_side=12",
        "run.t_end=0.3",
        "output.snapshot_interval=0.1",
        "output.checkpoint_every=10",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let (d1, d2) = (dir.path().join("a"), dir.path().join("b"));
    let s1 = run_in(&d1, &p, Box::new(g1));
    let s2 = run_in(&d2, &p, Box::new(g2));
    assert_eq!(s1.steps, s2.steps);
    assert_eq!(
        std::fs::read(d1.join("energy.csv")).unwrap(),
        std::fs::read(d2.join("energy.csv")).unwrap()
    );
    let (a, b) = (files(&d1, "snapshots"), files(&d2, "snapshots"));
    assert!(a.len() >= 4);
    assert_eq!(a, b, "snapshots differ");
    assert_eq!(files(&d1, "checkpoints"), files(&d2, "checkpoints"));
    eprintln!(
        "two GPU runs, {} steps: energy.csv, {} snapshot files and the checkpoints identical",
        s1.steps,
        a.len()
    );
}

/// tracked.csv's columns from `name` on, one row per line after the header.
fn tracked_columns(dir: &Path, name: &str, count: usize) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("tracked.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let at = header.iter().position(|&h| h == name).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            v[at..at + count]
                .iter()
                .map(|x| x.parse().unwrap())
                .collect()
        })
        .collect()
}

/// A run that tracks particles gets their neighbour counts and viscous accelerations
/// from the GPU (the backend sends them back only for a run that records them): those
/// of the CPU's run, to the backends' round-off.
#[test]
fn tracked_particles_get_their_neighbour_counts_and_viscous_parts() {
    let _serial = serial();
    let Some(g) = gpu() else { return };
    let p = params(&[
        "initial_conditions.evrard.n_side=10",
        "run.t_end=0.1",
        "output.snapshot_interval=0.1",
        "output.checkpoint_every=100000",
        "output.track_ids=[3, 150, 400]",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let (cpu_dir, gpu_dir) = (dir.path().join("cpu"), dir.path().join("gpu"));
    run_in(&cpu_dir, &p, Box::new(CpuBackend::new()));
    run_in(&gpu_dir, &p, Box::new(g));
    let counts = |d: &Path| tracked_columns(d, "n_neighbours", 1);
    let visc = |d: &Path| tracked_columns(d, "ax_viscous", 3);
    let (nc, ng) = (counts(&cpu_dir), counts(&gpu_dir));
    let (vc, vg) = (visc(&cpu_dir), visc(&gpu_dir));
    assert_eq!(nc.len(), ng.len());
    let scale = vc.iter().flatten().fold(0.0f64, |m, &a| m.max(a.abs()));
    let dv = vc
        .iter()
        .flatten()
        .zip(vg.iter().flatten())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale;
    let same = nc.iter().zip(&ng).filter(|(a, b)| a == b).count();
    let off = nc
        .iter()
        .zip(&ng)
        .fold(0.0f64, |m, (a, b)| m.max((a[0] - b[0]).abs()));
    eprintln!(
        "{} tracked rows: neighbour counts the CPU's in {same}, within {off}; viscous parts \
         max |d| {dv:.2e} of the largest ({scale:.3e})",
        nc.len()
    );
    assert!(
        scale > 0.0,
        "the collapse has viscosity at the tracked particles"
    );
    assert!(ng.iter().all(|n| n[0] > 0.0), "neighbour counts sent back");
    // the lattice's neighbours tie at 2h, so where h differs by round-off a shell of them
    // may fall either side
    assert!(
        same * 4 >= 3 * nc.len() && off <= 8.0,
        "neighbour counts off"
    );
    assert!(dv <= 1e-3, "viscous parts off: {dv:e}");
}

/// A headless start is quiet: with no XDG_RUNTIME_DIR (no desktop session), `--backend gpu`
/// prints no error from a window-system probe before its work, and names its adapter.
#[test]
fn headless_gpu_start_prints_no_probe_error() {
    let _serial = serial();
    if gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "--threads",
        "1",
        "bench",
        "step",
        "--sizes",
        "300",
        "--steps",
        "1",
    ];
    let out = Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(args)
        .args(["--backend", "gpu"])
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .env_remove("MESA_VK_DEVICE_SELECT")
        .current_dir(dir.path())
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stdout}{stderr}");
    assert!(
        !stderr.contains("XDG_RUNTIME_DIR") && !stderr.lines().any(|l| l.starts_with("error")),
        "{stderr}"
    );
    assert!(stdout.contains("device: gpu: "), "{stdout}");
}
