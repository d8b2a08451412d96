//! End-to-end checks of the core engine: lattice density, conservation, determinism across
//! thread counts, bit-for-bit restart, and clear errors for bad input.

mod common;
use common::{files, params};

use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::engine::run::{self, RunOptions, Silent, Start};
use galmix::engine::Simulation;
use galmix::io::tipsy;
use glam::DVec3;
use std::path::Path;

fn sim(p: Params) -> Simulation {
    let particles = galmix::ic::build(&p).unwrap();
    Simulation::new(p, particles, Box::new(CpuBackend::new())).unwrap()
}

fn run_in(dir: &Path, p: Params, threads: usize) -> run::Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| common::run_in(dir, &p, Box::new(CpuBackend::new())))
}

const SMALL_EVRARD: &[&str] = &[
    "initial_conditions.evrard.n_side=12",
    "run.t_end=0.3",
    "output.snapshot_interval=0.1",
    "output.checkpoint_every=10",
];

#[test]
fn uniform_lattice_density_within_one_percent() {
    let p = params(&[
        "initial_conditions.generator=\"lattice\"",
        "initial_conditions.lattice.n_side=16",
        "initial_conditions.lattice.density=2.5",
        "domain.periodic=true",
        "gravity.solver=\"none\"",
    ]);
    let s = sim(p);
    let p = &s.particles;
    for i in 0..p.len() {
        assert!(
            (p.density[i] / 2.5 - 1.0).abs() < 0.01,
            "particle {i}: rho = {}",
            p.density[i]
        );
        // a static uniform lattice feels no pressure force
        assert!(p.acc[i].length() < 1e-9, "particle {i}: a = {}", p.acc[i]);
    }
}

/// The keep-h branch of the smoothing-length rule (`sph.neighbour_tolerance` > 0): a
/// previous h whose 2h holds N ± 2 gas is kept with that count, one holding N ± 3 is set
/// afresh (N inside 2h); with tolerance 0 every one is set afresh.
#[test]
fn smoothing_length_kept_inside_the_tolerance_reset_outside() {
    let mut cpu = CpuBackend::new();
    let (kept, reset) = common::check_keep_h(&mut cpu, common::KEEP_H_TOLERANCE, 1e-12);
    eprintln!(
        "tolerance {}: {kept} h kept, {reset} reset",
        common::KEEP_H_TOLERANCE
    );
    assert!(kept > 1000 && reset > 500, "{kept} kept, {reset} reset");
    let (kept, reset) = common::check_keep_h(&mut cpu, 0, 1e-12);
    eprintln!("tolerance 0: {kept} h kept, {reset} reset");
    assert!(kept == 0 && reset > 1500, "{kept} kept, {reset} reset");
}

#[test]
fn momentum_conserved_to_round_off() {
    // pairwise-antisymmetric forces: SPH and direct-sum gravity (a mesh is not exactly so)
    let p = params(&[
        "initial_conditions.evrard.n_side=12",
        "gravity.solver=\"direct\"",
    ]);
    let particles = galmix::ic::build(&p).unwrap();
    let mut particles = particles;
    // spin and drift the sphere so there is momentum to conserve
    for i in 0..particles.len() {
        let x = particles.pos[i];
        particles.vel[i] =
            DVec3::new(0.1, -0.05, 0.02) + DVec3::Z.cross(x) * 0.3 + DVec3::X.cross(x) * 0.1;
    }
    let mut s = Simulation::new(p, particles, Box::new(CpuBackend::new())).unwrap();
    let (p0, l0) = s.momenta();
    let scale_p: f64 = (0..s.particles.len())
        .map(|i| s.particles.mass[i] * s.particles.vel[i].length())
        .sum();
    let scale_l: f64 = (0..s.particles.len())
        .map(|i| s.particles.mass[i] * s.particles.pos[i].length() * s.particles.vel[i].length())
        .sum();
    for _ in 0..40 {
        let dt = s.dt_next;
        s.advance(dt).unwrap();
    }
    let (p1, l1) = s.momenta();
    let dp = (p1 - p0).length() / scale_p;
    let dl = (l1 - l0).length() / scale_l;
    eprintln!("after 40 steps: |dP|/sum m|v| = {dp:.2e}, |dL|/sum m|x||v| = {dl:.2e}");
    assert!(dp < 1e-13, "linear momentum drifted by {dp:e}");
    assert!(dl < 1e-13, "angular momentum drifted by {dl:e}");
}

#[test]
fn identical_outputs_with_one_and_two_threads() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let c = tempfile::tempdir().unwrap();
    run_in(a.path(), params(SMALL_EVRARD), 1);
    run_in(b.path(), params(SMALL_EVRARD), 2);
    run_in(c.path(), params(SMALL_EVRARD), 2);
    let energy = |d: &Path| std::fs::read(d.join("energy.csv")).unwrap();
    assert!(energy(a.path()).len() > 100);
    assert_eq!(
        energy(a.path()),
        energy(b.path()),
        "energy.csv differs between 1 and 2 threads"
    );
    assert_eq!(
        energy(b.path()),
        energy(c.path()),
        "energy.csv differs between two runs"
    );
    let snaps = files(a.path(), "snapshots");
    assert_eq!(snaps.len(), 8, "4 snapshots with their .iord files");
    assert_eq!(
        snaps,
        files(b.path(), "snapshots"),
        "snapshots differ between 1 and 2 threads"
    );
    assert_eq!(files(b.path(), "snapshots"), files(c.path(), "snapshots"));
}

#[test]
fn restart_continues_bit_for_bit() {
    let whole = tempfile::tempdir().unwrap();
    let split = tempfile::tempdir().unwrap();
    let summary = run_in(whole.path(), params(SMALL_EVRARD), 2);
    assert!(
        summary.steps > 20,
        "test needs a run longer than the restart point"
    );
    // stop early, then continue from the checkpoint at step 10 (not the last one, so the
    // rows and snapshot written after it must be replaced)
    let mut stop = SMALL_EVRARD.to_vec();
    stop.push("run.max_steps=15");
    run_in(split.path(), params(&stop), 2);
    let ckpt = split.path().join("checkpoints/ckpt_00000010.bin");
    assert!(ckpt.exists());
    common::restart(&ckpt, &["run.max_steps=0"]);
    let energy = |d: &Path| std::fs::read_to_string(d.join("energy.csv")).unwrap();
    assert_eq!(
        energy(whole.path()),
        energy(split.path()),
        "energy.csv after restart differs"
    );
    assert_eq!(
        files(whole.path(), "snapshots"),
        files(split.path(), "snapshots")
    );
    // the newest two checkpoints are kept, and are identical; the restart also keeps the
    // checkpoint it started from
    let ck_whole = files(whole.path(), "checkpoints");
    assert_eq!(ck_whole.len(), 2);
    let mut ck_split = files(split.path(), "checkpoints");
    let start = ck_split
        .iter()
        .position(|(p, _)| p.ends_with("ckpt_00000010.bin"));
    ck_split.remove(start.expect("the checkpoint restarted from is kept"));
    assert_eq!(ck_whole, ck_split);
}

#[test]
fn energy_conserved_in_short_evrard() {
    let d = tempfile::tempdir().unwrap();
    let s = run_in(
        d.path(),
        params(&[
            "initial_conditions.evrard.n_side=16",
            "run.t_end=0.8",
            "output.snapshot_interval=0",
        ]),
        2,
    );
    eprintln!(
        "n_side 16 to t = 0.8: {} steps, max |dE/E0| = {:.3e}",
        s.steps, s.max_energy_error
    );
    assert!(
        s.max_energy_error < 2e-3,
        "energy error {:e}",
        s.max_energy_error
    );
}

fn write_ic(path: &Path, edit: impl Fn(&mut galmix::Particles)) {
    let p = params(&["initial_conditions.evrard.n_side=8"]);
    let mut particles = galmix::ic::build(&p).unwrap();
    edit(&mut particles);
    let info = tipsy::SnapshotInfo {
        time: 0.0,
        units: p.units.resolve(),
        gamma: p.sph.gamma,
        softening: p.gravity.softening,
    };
    tipsy::write(path, &particles, &info).unwrap();
}

fn run_error(ic: &Path, out: &Path) -> String {
    let p = params(&[
        "initial_conditions.generator=\"file\"",
        &format!("initial_conditions.file=\"{}\"", ic.display()),
    ]);
    run::run(
        Start::Fresh(Box::new(p)),
        Box::new(CpuBackend::new()),
        &RunOptions {
            out_dir: Some(out.to_path_buf()),
            force: true,
        },
        &mut Silent,
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn bad_initial_conditions_are_named() {
    let d = tempfile::tempdir().unwrap();
    let ic = d.path().join("nan.tipsy");
    write_ic(&ic, |p| p.pos[5].y = f64::NAN);
    let e = run_error(&ic, &d.path().join("r1"));
    assert!(e.contains("particle 5") && e.contains("position"), "{e}");

    let ic = d.path().join("neg.tipsy");
    write_ic(&ic, |p| p.mass[7] = -1.0);
    let e = run_error(&ic, &d.path().join("r2"));
    assert!(e.contains("particle 7") && e.contains("mass"), "{e}");

    // a file that starts from a truncated snapshot names the file
    let ic = d.path().join("cut.tipsy");
    write_ic(&ic, |_| {});
    let bytes = std::fs::read(&ic).unwrap();
    std::fs::write(&ic, &bytes[..bytes.len() - 10]).unwrap();
    let e = run_error(&ic, &d.path().join("r3"));
    assert!(e.contains("cut.tipsy") && e.contains("truncated"), "{e}");
}

#[test]
fn truncated_checkpoint_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let mut p = SMALL_EVRARD.to_vec();
    p.push("run.max_steps=3");
    run_in(d.path(), params(&p), 2);
    let ck = d.path().join("checkpoints/ckpt_00000003.bin");
    let bytes = std::fs::read(&ck).unwrap();
    let cut = d.path().join("cut.bin");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = galmix::io::checkpoint::read(&cut)
        .err()
        .expect("truncated checkpoint must fail")
        .to_string();
    assert!(e.contains("cut.bin") && e.contains("truncated"), "{e}");
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 1;
    std::fs::write(&cut, &flipped).unwrap();
    let e = galmix::io::checkpoint::read(&cut)
        .err()
        .expect("corrupt checkpoint must fail")
        .to_string();
    assert!(e.contains("checksum"), "{e}");
}

fn galmix(args: &[&str], cwd: &Path) -> (bool, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_names_bad_parameters_and_keeps_existing_runs() {
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("bad.toml");
    std::fs::write(&bad, "[sph]\nn_neighbours = 50\nalfa = 0.5\n").unwrap();
    let (ok, err) = galmix(&["run", bad.to_str().unwrap()], d.path());
    assert!(
        !ok && err.contains("bad.toml") && err.contains("alfa"),
        "{err}"
    );

    std::fs::write(&bad, "[timestep]\ndtnorm = 0.0\n").unwrap();
    let (ok, err) = galmix(&["run", bad.to_str().unwrap()], d.path());
    assert!(!ok && err.contains("timestep.dtnorm"), "{err}");

    std::fs::write(&bad, "[sph\nalpha = 1\n").unwrap();
    let (ok, err) = galmix(&["run", bad.to_str().unwrap()], d.path());
    assert!(
        !ok && err.contains("bad.toml") && err.contains("line 1"),
        "{err}"
    );

    let (ok, err) = galmix(&["run", "--set", "gravity.solver=\"fmm\""], d.path());
    assert!(
        !ok && err.contains("solver") && err.contains("direct"),
        "{err}"
    );

    // a run directory that already holds a run is not overwritten
    let out = d.path().join("run");
    let args = [
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "initial_conditions.evrard.n_side=8",
        "--set",
        "run.max_steps=2",
    ];
    let (ok, err) = galmix(&args, d.path());
    assert!(ok, "{err}");
    let before = std::fs::read(out.join("energy.csv")).unwrap();
    let (ok, err) = galmix(&args, d.path());
    assert!(!ok && err.contains("already holds a run"), "{err}");
    assert_eq!(before, std::fs::read(out.join("energy.csv")).unwrap());
}

/// With h set afresh every step (the default) the SPH dynamics do not amplify a small
/// change: two Evrard runs whose timesteps differ by one part in 10^4 stay within 2e-4 of
/// |W(0)| through t = 3. HYDRA's hysteresis (tolerance 2) puts the same pair about 2% apart
/// (BENCHMARKS.md, "The smoothing-length rule").
#[test]
fn evrard_energy_curves_insensitive_to_a_small_timestep_change() {
    use galmix::analysis::energy_curves::{drift, EnergyCurves};
    let curves = |dtnorm: &str| {
        let d = tempfile::tempdir().unwrap();
        run_in(
            d.path(),
            params(&[
                "initial_conditions.evrard.n_side=12",
                "gravity.solver=\"direct\"",
                "output.snapshot_interval=0",
                &format!("timestep.dtnorm={dtnorm}"),
            ]),
            2,
        );
        EnergyCurves::read(&d.path().join("energy.csv")).unwrap()
    };
    let (a, b) = (curves("1.0"), curves("0.9999"));
    let worst = drift(&a, &b, &[3.0])[0].worst();
    eprintln!("n_side 12, dtnorm 1 and 0.9999 to t = 3: curves {worst:.2e} of |W(0)| apart");
    assert!(worst < 2e-4, "energy curves {worst:e} of |W(0)| apart");
}
