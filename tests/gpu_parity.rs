//! The GPU backend against the CPU backend (issue 4): densities and h, hydro forces and
//! du/dt, mesh mass assignment and pair gravity, on Evrard initial conditions and a
//! random periodic box; and bit-identical repeats on one adapter.
//!
//! Runs on whatever adapter wgpu finds (lavapipe in CI). Without one the tests print why
//! and pass, unless GALMIX_REQUIRE_GPU is on (set, and not "0", as .ci/run sets it), when they fail.

mod common;
use common::{gpu, params, serial};

use galmix::backend::cpu::CpuBackend;
use galmix::backend::gpu::{AdapterChoice, GpuBackend};
use galmix::backend::{Backend, SphSetup};
use galmix::domain::Domain;
use galmix::engine::Simulation;
use galmix::gravity::mesh::{Assignment, MeshGeometry};
use galmix::gravity::pp::PpKernel;
use galmix::gravity::{MeshAt, MeshOps, PairTargets};
use galmix::neighbours::CellGrid;
use galmix::particles::{Kind, Particles};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Evrard initial conditions with an infall and random velocities, so the viscosity
/// and du/dt terms are exercised, and the setup their run would use.
fn evrard_case() -> (Particles, SphSetup) {
    let p = params(&["initial_conditions.evrard.n_side=20", "gravity.solver=none"]);
    let mut particles = galmix::ic::build(&p).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for i in 0..particles.len() {
        let x = particles.pos[i];
        particles.vel[i] = -0.4 * x
            + DVec3::new(
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
            );
        particles.u[i] *= rng.gen_range(0.5..1.5);
    }
    let sim = Simulation::new(p, particles.clone(), Box::new(CpuBackend::new())).unwrap();
    let mut fresh = particles;
    fresh.h.iter_mut().for_each(|h| *h = 0.0);
    (fresh, sim.setup)
}

/// A random periodic box of gas with random velocities and energies.
fn periodic_case() -> (Particles, SphSetup) {
    let side = DVec3::new(1.0, 0.8, 1.2);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut p = Particles::default();
    for id in 0..6000u64 {
        let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * side;
        let v = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
        p.push(id, Kind::Gas, 1.0 / 6000.0, x, v, rng.gen_range(0.5..1.5));
    }
    let (_, mut setup) = evrard_case();
    setup.domain = Domain::periodic(side);
    (p, setup)
}

/// max |a - b| / rms |b| over particles.
fn max_over_rms(a: &[DVec3], b: &[DVec3]) -> f64 {
    let rms = (b.iter().map(|v| v.length_squared()).sum::<f64>() / b.len() as f64).sqrt();
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, nan_max)
        / rms
}

/// The larger, or NaN where either is (f64::max drops a NaN, which would hide one).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1e-300))
        .fold(0.0, nan_max)
}

/// Density, h and hydro forces of both backends from the same state, twice (from h = 0,
/// then from the CPU's h, which exercises the keep-h branch of the rule).
fn sph_parity(case: &str, mut cpu_p: Particles, setup: SphSetup, gpu: &mut GpuBackend) {
    let mut cpu = CpuBackend::new();
    for pass in 0..2 {
        // both start from the CPU's previous h (0 on the first pass)
        let mut gpu_p = cpu_p.clone();
        cpu.density(&mut cpu_p, &setup).unwrap();
        gpu.density(&mut gpu_p, &setup).unwrap();
        cpu.hydro_forces(&mut cpu_p, &setup).unwrap();
        gpu.hydro_forces(&mut gpu_p, &setup).unwrap();
        let gas: Vec<usize> = cpu_p.indices_of(Kind::Gas);
        let pick = |v: &[f64]| gas.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let dh = max_rel(&pick(&gpu_p.h), &pick(&cpu_p.h));
        let drho = max_rel(&pick(&gpu_p.density), &pick(&cpu_p.density));
        let da = max_over_rms(&gpu_p.acc_hydro, &cpu_p.acc_hydro);
        let to3 = |v: &[f64]| {
            v.iter()
                .map(|&x| DVec3::new(x, 0.0, 0.0))
                .collect::<Vec<_>>()
        };
        let ddu = max_over_rms(&to3(&gpu_p.dudt), &to3(&cpu_p.dudt));
        let dmu = max_over_rms(&to3(&gpu_p.mu_max), &to3(&cpu_p.mu_max));
        let same_counts = gas
            .iter()
            .filter(|&&i| gpu_p.n_neighbours[i] == cpu_p.n_neighbours[i])
            .count();
        eprintln!(
            "{case} pass {pass}: N = {}, max rel dh {dh:.2e}, drho {drho:.2e}; \
             max|da|/rms|a| {da:.2e}, du/dt {ddu:.2e}, mu_max {dmu:.2e}; \
             neighbour counts equal for {same_counts}/{}",
            gas.len(),
            gas.len()
        );
        assert!(dh <= 1e-5 && drho <= 1e-5, "{case}: h or density off");
        assert!(da <= 1e-4, "{case}: accelerations off: {da:e}");
        assert!(ddu <= 1e-4, "{case}: du/dt off: {ddu:e}");
        assert!(dmu <= 1e-4, "{case}: signal speed off: {dmu:e}");
    }
}

#[test]
fn sph_matches_cpu_on_evrard_initial_conditions() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, setup) = evrard_case();
    sph_parity("evrard", p, setup, &mut g);
}

#[test]
fn sph_matches_cpu_in_a_random_periodic_box() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, setup) = periodic_case();
    sph_parity("periodic box", p, setup, &mut g);
}

/// The keep-h branch (`sph.neighbour_tolerance` = 2) on the GPU: the h and neighbour counts
/// the CPU gives (tests/engine.rs), to f32 round-off in h.
#[test]
fn keep_h_branch_matches_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    for tolerance in [common::KEEP_H_TOLERANCE, 0] {
        let (kept, reset) = common::check_keep_h(&mut g, tolerance, 1e-6);
        eprintln!("gpu, tolerance {tolerance}: {kept} h kept, {reset} reset");
        assert!(reset > 500 && (kept > 1000) == (tolerance > 0));
    }
}

/// Mass assignment parity: a node's GPU mass within NODE_TOL of its CPU mass, where nodes
/// holding less than MASS_FLOOR of the mean occupied node's mass are measured against that
/// floor: the GPU's f32 positions move each weight by ~1e-7 of a cell, an error absolute
/// rather than relative to the node (measured: 4e-6..7e-6 of the mean node at full nodes,
/// up to 6e-5 of their own mass at a tenth of it, 1.4e-3 at a thousandth); the total
/// within TOTAL_TOL (measured up to 6e-8).
const NODE_TOL: f64 = 1e-4;
const MASS_FLOOR: f64 = 0.1;
const TOTAL_TOL: f64 = 1e-6;

/// The bits of what a step integrates from the SPH passes at particle i.
fn integrated_bits_of(p: &Particles, i: usize) -> Vec<u64> {
    let a = p.acc_hydro[i];
    [
        p.h[i],
        p.density[i],
        p.pressure[i],
        p.sound_speed[i],
        p.dudt[i],
        p.mu_max[i],
        a.x,
        a.y,
        a.z,
    ]
    .map(f64::to_bits)
    .to_vec()
}

/// `integrated_bits_of` every gas particle.
fn integrated_bits(p: &Particles) -> Vec<u64> {
    let gas = p.indices_of(Kind::Gas);
    gas.iter().flat_map(|&i| integrated_bits_of(p, i)).collect()
}

/// How the SPH passes are run: the density and hydro passes apart, in one submission,
/// or that begun (for `finish_sph`).
#[derive(Clone, Copy)]
enum Sph {
    Apart,
    Together,
    Begun,
}

/// The whole-gas density and hydro passes, or with `active` the active-set ones, run
/// `how`.
fn run_sph(g: &mut GpuBackend, p: &mut Particles, setup: &SphSetup, active: &[u32], how: Sph) {
    let whole = active.is_empty();
    match how {
        Sph::Apart if whole => {
            g.density(p, setup).unwrap();
            g.hydro_forces(p, setup).unwrap();
        }
        Sph::Apart => {
            g.density_of(p, setup, active).unwrap();
            g.hydro_forces_of(p, setup, active).unwrap();
        }
        Sph::Together if whole => g.density_and_hydro_forces(p, setup).unwrap(),
        Sph::Together => g.density_and_hydro_forces_of(p, setup, active).unwrap(),
        Sph::Begun if whole => g.begin_density_and_hydro_forces(p, setup).unwrap(),
        Sph::Begun => g
            .begin_density_and_hydro_forces_of(p, setup, active)
            .unwrap(),
    }
}

/// The density and hydro passes apart (`run_sph`), and the bytes they sent back.
fn sph_passes(g: &mut GpuBackend, p: &mut Particles, setup: &SphSetup, active: &[u32]) -> u64 {
    let before = g.counters().unwrap();
    run_sph(g, p, setup, active, Sph::Apart);
    g.counters().unwrap().since(&before).bytes_down
}

/// Bytes a density pass sends up, and the density it finds (the `p` it was given).
fn density_up(g: &mut GpuBackend, p: &mut Particles, setup: &SphSetup) -> u64 {
    let before = g.counters().unwrap();
    g.density(p, setup).unwrap();
    g.counters().unwrap().since(&before).bytes_up
}

/// The device keeps the gas's masses, h and densities from one density pass to the
/// next: a pass from the state the last one left sends 8 B less a gas row (positions,
/// velocities and u only), a mass or an h changed on the host is sent again, so the
/// density is still the CPU's, and a hierarchical pass is sent only a bit a row more.
#[test]
fn gas_masses_and_h_are_sent_again_only_where_they_changed() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (mut p, setup) = periodic_case();
    let n = p.count(Kind::Gas) as u64;
    let first = density_up(&mut g, &mut p, &setup);
    let steady = density_up(&mut g, &mut p.clone(), &setup);
    eprintln!("density pass up: {first} B from nothing held, {steady} B from the last pass");
    assert_eq!(first - steady, 8 * n, "masses and h kept on the device");
    let mut cpu = CpuBackend::new();
    let k = 2345;
    for (what, change) in [
        (
            "a mass",
            (|q: &mut Particles, k: usize| q.mass[k] *= 3.0) as fn(&mut _, _),
        ),
        ("an h", |q: &mut Particles, k: usize| q.h[k] *= 1.5),
    ] {
        // the device back to holding p's gas
        density_up(&mut g, &mut p.clone(), &setup);
        let (mut gp, mut cp) = (p.clone(), p.clone());
        change(&mut gp, k);
        change(&mut cp, k);
        let up = density_up(&mut g, &mut gp, &setup);
        cpu.density(&mut cp, &setup).unwrap();
        let err = max_rel(&gp.density, &cp.density).max(max_rel(&gp.h, &cp.h));
        eprintln!("{what} changed: {up} B up; density and h within {err:.1e} of the CPU's");
        assert_eq!(up - steady, 4 * n, "{what} changed: its rows sent again");
        assert!(
            err < 1e-5,
            "{what} changed: the device used what it held ({err:e})"
        );
        // the device now holds the changed values and the h this pass found
        assert_eq!(density_up(&mut g, &mut gp, &setup), steady);
    }
    // a hierarchical pass reads the inactive rows' h and density where the last pass
    // left them, and is sent a bit a row for the active set; its forces are the CPU's
    // from the same state
    let mut q = p.clone();
    density_up(&mut g, &mut q, &setup);
    let mut qc = q.clone();
    let active = every_4th(&q, Kind::Gas);
    for tick in 0..2 {
        let before = g.counters().unwrap();
        g.density_of(&mut q, &setup, &active).unwrap();
        let up = g.counters().unwrap().since(&before).bytes_up;
        g.hydro_forces_of(&mut q, &setup, &active).unwrap();
        cpu.density_of(&mut qc, &setup, &active).unwrap();
        cpu.hydro_forces_of(&mut qc, &setup, &active).unwrap();
        let pick = |v: &[DVec3]| active.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
        let acc = pick(&q.acc_hydro);
        let da = max_over_rms(&acc, &pick(&qc.acc_hydro));
        eprintln!("active-set pass {tick}: {up} B up; max |da|/rms {da:.1e}");
        assert!(
            acc.iter().all(|a| a.is_finite()),
            "tick {tick}: forces not finite"
        );
        assert_eq!(up - steady, 4 * n.div_ceil(32), "tick {tick}");
        assert!(da < 1e-4, "tick {tick}: forces off ({da:e})");
    }
}

/// Without the SPH diagnostics (`set_sph_diagnostics(false)`) the density and hydro
/// passes send back 20 B less a gas row (the neighbour count; the viscous part, a vec4)
/// and leave both 0, and what a step integrates is the same bit for bit, whole-gas and
/// active-set passes alike; with them, the counts and the viscous part are the CPU's.
#[test]
fn sph_diagnostics_are_sent_back_only_when_asked_for() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, setup, moved, active) = periodic_case_and_a_tick();
    let mut cpu = CpuBackend::new();
    let gas = p.indices_of(Kind::Gas);
    for (start, set) in [(&p, &[][..]), (&moved, &active[..])] {
        let rows = if set.is_empty() { gas.len() } else { set.len() };
        // a first pass may read more (the device sizes its reverse lists)
        sph_passes(&mut g, &mut start.clone(), &setup, set);
        let mut runs = Vec::new();
        for on in [true, false] {
            g.set_sph_diagnostics(on);
            let mut gp = start.clone();
            let down = sph_passes(&mut g, &mut gp, &setup, set);
            runs.push((gp, down));
        }
        let ((with, down_with), (without, down_without)) = (&runs[0], &runs[1]);
        eprintln!(
            "{} rows: {down_with} B down with the diagnostics, {down_without} without",
            rows
        );
        assert_eq!(down_with - down_without, 20 * rows as u64);
        assert!(integrated_bits(with) == integrated_bits(without));
        let rows_of: Vec<usize> = if set.is_empty() {
            gas.clone()
        } else {
            set.iter().map(|&i| i as usize).collect()
        };
        assert!(rows_of
            .iter()
            .all(|&i| without.n_neighbours[i] == 0 && without.acc_visc[i] == DVec3::ZERO));
        assert!(rows_of.iter().all(|&i| with.n_neighbours[i] > 0));
    }
    // with them, from the moved state keeping h within N +- 5, so the counts vary
    g.set_sph_diagnostics(true);
    let mut keep = setup;
    keep.rule.tolerance = 5;
    let (mut cp, mut gp) = (moved.clone(), moved.clone());
    cpu.density(&mut cp, &keep).unwrap();
    cpu.hydro_forces(&mut cp, &keep).unwrap();
    sph_passes(&mut g, &mut gp, &keep, &[]);
    let pick = |v: &[DVec3]| gas.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let dv = max_over_rms(&pick(&gp.acc_visc), &pick(&cp.acc_visc));
    let same = gas
        .iter()
        .filter(|&&i| gp.n_neighbours[i] == cp.n_neighbours[i])
        .count();
    let n = keep.rule.n_neighbours as u32;
    let kept = gas.iter().filter(|&&i| cp.n_neighbours[i] != n).count();
    eprintln!(
        "viscous part max|d|/rms {dv:.2e}; neighbour counts the CPU's for {same}/{} \
         ({kept} off N)",
        gas.len()
    );
    assert!(dv <= 1e-4, "viscous part off: {dv:e}");
    // random positions: no two neighbours tie at 2h, so only round-off at 2h differs
    assert!(same * 1000 >= 999 * gas.len(), "neighbour counts off");
}

/// What the SPH passes leave that a step or tracked.csv reads, as bits: the integrated
/// values and the diagnostics.
fn sph_bits(p: &Particles) -> Vec<u64> {
    let gas = p.indices_of(Kind::Gas);
    let diagnostics = gas.iter().flat_map(|&i| {
        let v = p.acc_visc[i];
        [
            p.n_neighbours[i] as u64,
            v.x.to_bits(),
            v.y.to_bits(),
            v.z.to_bits(),
        ]
    });
    integrated_bits(p).into_iter().chain(diagnostics).collect()
}

/// The density and hydro passes in one submission (`density_and_hydro_forces`, and
/// `_of` for an active set) leave what the two passes apart leave, bit for bit, with one
/// submission and one wait fewer: from nothing held (the reverse lists outgrow their
/// room, so they are filled again and the force found again), from the state the last
/// pass left and from a moved state, then two hierarchical ticks (a quarter of the gas
/// active; the force's reach from the largest h found on the device), with and without
/// the diagnostics. From the second pass on they send back the same bytes.
#[test]
fn density_and_hydro_in_one_submission_match_the_passes_apart() {
    let _serial = serial();
    let (p, setup, moved, active) = periodic_case_and_a_tick();
    let passes: [(&Particles, &[u32]); 5] = [
        (&p, &[]),
        (&p, &[]),
        (&moved, &[]),
        (&moved, &active),
        (&moved, &active),
    ];
    for on in [true, false] {
        let Some(mut fused) = gpu() else { return };
        let mut apart = gpu().expect("a second device on the adapter");
        fused.set_sph_diagnostics(on);
        apart.set_sph_diagnostics(on);
        for (k, &(start, set)) in passes.iter().enumerate() {
            let (mut a, mut f) = (start.clone(), start.clone());
            let before = apart.counters().unwrap();
            run_sph(&mut apart, &mut a, &setup, set, Sph::Apart);
            let ca = apart.counters().unwrap().since(&before);
            let before = fused.counters().unwrap();
            run_sph(&mut fused, &mut f, &setup, set, Sph::Together);
            let cf = fused.counters().unwrap().since(&before);
            eprintln!(
                "diagnostics {on}, pass {k} ({} active): apart {} submissions, {} waits, \
                 {} B down; together {}, {}, {} B",
                set.len(),
                ca.submissions,
                ca.waits,
                ca.bytes_down,
                cf.submissions,
                cf.waits,
                cf.bytes_down
            );
            assert!(sph_bits(&a) == sph_bits(&f), "pass {k}: the results differ");
            assert_eq!(ca.submissions - cf.submissions, 1, "pass {k}");
            assert_eq!(ca.waits - cf.waits, 1, "pass {k}");
            if k > 0 {
                assert_eq!(ca.bytes_down, cf.bytes_down, "pass {k}");
            }
        }
    }
}

/// An SPH pass begun (`begin_density_and_hydro_forces`, `_of`) is sent with no wait of
/// its own: the mesh assignment after it waits once, its results land in that wait, and
/// `finish_sph` then stores what the pass run at once leaves, bit for bit, with no wait.
/// From nothing held the reverse lists outgrow their room and are filled again at
/// `finish_sph` (one submission and wait more), after the assignment has put its own
/// member rows on the device. A pass over the gas before `finish_sph` is refused.
#[test]
fn an_sph_pass_sent_lands_in_the_next_pass_wait() {
    let _serial = serial();
    let (p, setup, moved, active) = periodic_case_and_a_tick();
    let geom = MeshGeometry::periodic(setup.domain.size.x, 32);
    let passes: [(&Particles, &[u32]); 4] = [
        (&p, &[]),
        (&moved, &[]),
        (&moved, &active),
        (&moved, &active),
    ];
    let Some(mut now) = gpu() else { return };
    let mut sent = gpu().expect("a second device on the adapter");
    for (k, &(start, set)) in passes.iter().enumerate() {
        let (mut a, mut b) = (start.clone(), start.clone());
        run_sph(&mut now, &mut a, &setup, set, Sph::Together);
        let c0 = sent.counters().unwrap();
        run_sph(&mut sent, &mut b, &setup, set, Sph::Begun);
        let c1 = sent.counters().unwrap();
        sent.assign_mass(&geom, Assignment::Cic, &b.pos, &b.mass)
            .unwrap();
        let c2 = sent.counters().unwrap();
        sent.finish_sph(&mut b, &setup).unwrap();
        let finish = sent.counters().unwrap().since(&c2);
        assert!(sph_bits(&a) == sph_bits(&b), "pass {k}: the results differ");
        let (begin, assign) = (c1.since(&c0), c2.since(&c1));
        assert_eq!((begin.submissions, begin.waits), (1, 0), "pass {k}: sent");
        assert_eq!((assign.submissions, assign.waits), (1, 1), "pass {k}");
        let regrown = (k == 0) as u64;
        assert_eq!(
            (finish.submissions, finish.waits),
            (regrown, regrown),
            "pass {k}: landed in the assignment's wait"
        );
    }
    let mut b = moved.clone();
    sent.begin_density_and_hydro_forces(&mut b, &setup).unwrap();
    let refused = sent.hydro_forces(&mut b, &setup).unwrap_err();
    assert!(refused.to_string().contains("not finished"), "{refused}");
    sent.finish_sph(&mut b, &setup).unwrap();
}

fn node_error(a: &[f64], b: &[f64], total: f64) -> (usize, f64) {
    let occupied = a.iter().filter(|&&x| x > 0.0).count();
    let floor = MASS_FLOOR * total / occupied as f64;
    let worst = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / x.abs().max(floor))
        .fold(0.0, nan_max);
    (occupied, worst)
}

#[test]
fn mass_assignment_matches_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, _) = evrard_case();
    let (box_p, setup) = periodic_case();
    let total: f64 = p.mass.iter().sum();
    let cases = [
        (
            "evrard, isolated",
            MeshGeometry::isolated(DVec3::ZERO, 1.0, 40),
            &p,
            total,
        ),
        (
            "random box, periodic",
            MeshGeometry::periodic(setup.domain.size.x, 32),
            &box_p,
            box_p.mass.iter().sum(),
        ),
    ];
    let mut cpu = CpuBackend::new();
    for (name, geom, parts, total) in cases {
        for scheme in [Assignment::Cic, Assignment::Tsc] {
            let a = cpu
                .assign_mass(&geom, scheme, &parts.pos, &parts.mass)
                .unwrap();
            let b = g
                .assign_mass(&geom, scheme, &parts.pos, &parts.mass)
                .unwrap();
            let (occupied, worst) = node_error(&a, &b, total);
            let (sum_a, sum_b): (f64, f64) = (a.iter().sum(), b.iter().sum());
            let (off_a, off_b) = ((sum_a - total).abs() / total, (sum_b - total).abs() / total);
            eprintln!(
                "{name} {scheme:?}: {occupied} nodes occupied; max |mesh_gpu - mesh_cpu| / \
                 max(mesh_cpu, {MASS_FLOOR:e} of the mean node) = {worst:.2e}; total mass on \
                 the CPU mesh off by {off_a:.1e}, on the GPU mesh {off_b:.1e}"
            );
            assert!(
                worst <= NODE_TOL,
                "{name} {scheme:?}: node mass off by {worst:e}"
            );
            assert!(
                off_a <= 1e-12,
                "{name} {scheme:?}: CPU total off by {off_a:e}"
            );
            assert!(
                off_b <= TOTAL_TOL,
                "{name} {scheme:?}: GPU total off by {off_b:e}"
            );
            let again = g
                .assign_mass(&geom, scheme, &parts.pos, &parts.mass)
                .unwrap();
            assert!(
                again
                    .iter()
                    .zip(&b)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{name} {scheme:?}: two assignments differ"
            );
        }
    }
}

/// Largest |field_gpu - field_cpu| of the mesh interpolation, against the largest field.
const INTERP_TOL: f64 = 1e-5;

#[test]
fn mesh_interpolation_matches_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, _) = evrard_case();
    let (box_p, setup) = periodic_case();
    let cases = [
        (
            "evrard, isolated",
            MeshGeometry::isolated(DVec3::ZERO, 1.0, 40),
            &p,
        ),
        (
            "random box, periodic",
            MeshGeometry::periodic(setup.domain.size.x, 32),
            &box_p,
        ),
    ];
    let mut cpu = CpuBackend::new();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (name, geom, parts) in cases {
        // a field of order 1 that varies from node to node
        let fields: Vec<[f64; 4]> = (0..geom.n * geom.n * geom.n)
            .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
            .collect();
        for scheme in [Assignment::Cic, Assignment::Tsc] {
            let a = cpu.interpolate(&geom, scheme, &fields, &parts.pos).unwrap();
            let b = g.interpolate(&geom, scheme, &fields, &parts.pos).unwrap();
            let again = g.interpolate(&geom, scheme, &fields, &parts.pos).unwrap();
            assert_eq!(
                b, again,
                "{name} {scheme:?}: the device repeats itself exactly"
            );
            let worst = a
                .iter()
                .zip(&b)
                .flat_map(|(x, y)| (0..4).map(move |c| (x[c] - y[c]).abs()))
                .fold(0.0, nan_max);
            eprintln!(
                "{name} {scheme:?}: {} targets, max |field_gpu - field_cpu| = {worst:.2e} \
                 (fields within 1)",
                parts.pos.len()
            );
            assert!(worst < INTERP_TOL, "{name} {scheme:?}: {worst:e}");
        }
    }
}

/// How the device gets a pair pass's sources and targets.
#[derive(Debug, Clone, Copy)]
enum PairInputs {
    /// Both sent.
    Sent,
    /// The targets read from the sources (they are the sources).
    TargetsAsSources,
    /// The sources read from the mesh assignment just made over them, the targets sent.
    SourcesAssigned,
    /// Both read from what the device holds.
    BothHeld,
}

#[test]
fn pair_gravity_matches_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    // a Plummer-like clump in a uniform background
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut pos = Vec::new();
    for k in 0..8000 {
        let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
        pos.push(if k % 2 == 0 { x } else { 0.1 * x });
    }
    // two particles at one point: the pair kernel must find r = 0 between them and
    // leave each target's own mass out, whichever way the positions reach the device
    pos[1] = pos[3];
    let mass: Vec<f64> = (0..pos.len()).map(|k| 1.0 + (k % 3) as f64).collect();
    let members: Vec<u32> = (0..pos.len() as u32).collect();
    let mesh = MeshGeometry::isolated(DVec3::new(0.01, -0.02, 0.03), 0.6, 24);
    for kernel in [
        PpKernel {
            eps: 0.01,
            a_mesh: 0.05,
        },
        PpKernel {
            eps: 0.04,
            a_mesh: 0.02,
        },
    ] {
        let grid = CellGrid::build(&Domain::isolated(), &pos, &members, 0.5 * kernel.range());
        let (c, pairs_c) = CpuBackend::new()
            .short_range_gravity(kernel, &grid, &mass, PairTargets::at(&pos, &mass))
            .unwrap();
        use PairInputs::*;
        let mut sent_up = 0u64;
        for inputs in [Sent, TargetsAsSources, SourcesAssigned, BothHeld] {
            // an assignment over other positions leaves the pair sources to be sent
            let assigned = if matches!(inputs, SourcesAssigned | BothHeld) {
                pos.clone()
            } else {
                pos.iter().map(|&x| 0.5 * x).collect()
            };
            g.assign_mass(&mesh, Assignment::Cic, &assigned, &mass)
                .unwrap();
            let as_sources = matches!(inputs, TargetsAsSources | BothHeld).then_some(&members[..]);
            let targets = PairTargets {
                as_sources,
                ..PairTargets::at(&pos, &mass)
            };
            let before = g.counters().unwrap().bytes_up;
            let (d, pairs_d) = g
                .short_range_gravity(kernel, &grid, &mass, targets)
                .unwrap();
            let up_bytes = g.counters().unwrap().bytes_up - before;
            let up = up_bytes as f64 / pos.len() as f64;
            let ca: Vec<DVec3> = c.iter().map(|r| r.0).collect();
            let da: Vec<DVec3> = d.iter().map(|r| r.0).collect();
            let err = max_over_rms(&da, &ca);
            let phi_c: Vec<f64> = c.iter().map(|r| r.1).collect();
            let phi_d: Vec<f64> = d.iter().map(|r| r.1).collect();
            let rms_phi = (phi_c.iter().map(|x| x * x).sum::<f64>() / phi_c.len() as f64).sqrt();
            let err_phi = phi_c
                .iter()
                .zip(&phi_d)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, nan_max)
                / rms_phi;
            eprintln!(
                "pair gravity {kernel:?}, {inputs:?}: {pairs_c} pairs (gpu {pairs_d}); \
                 max|da|/rms|a| {err:.2e}, max|dphi|/rms|phi| {err_phi:.2e}; {up:.1} B up a particle"
            );
            // pairs at r = range in f32 may fall either side of it
            assert!(pairs_c.abs_diff(pairs_d) as f64 <= 1e-5 * pairs_c as f64);
            assert!(err <= 1e-4 && err_phi <= 1e-4, "{inputs:?}");
            // 16 B a source and 16 a target when sent, nothing for each read from the
            // device: the device sorts the sources it reads into the grid, and targets
            // that are every source come back in the sources' order
            let saved = match inputs {
                Sent => {
                    sent_up = up_bytes;
                    0
                }
                TargetsAsSources | SourcesAssigned => 16,
                BothHeld => 32,
            };
            assert!(
                up_bytes + saved * pos.len() as u64 <= sent_up,
                "{inputs:?}: {up_bytes} B up, {sent_up} sent"
            );
            if matches!(inputs, BothHeld) {
                assert!(up_bytes < 2048, "{up_bytes} B up with both held");
            }
        }
    }
}

/// Two coincident particles and a third through AP3M with the device's pair sums: the
/// potential energy against the pair sum of the S2 pair potential
/// (src/gravity/softening.rs), whose value at r = 0 is -(104/35)/a per unit G m_i m_j.
/// The pair pass with the level's mesh field added (`mesh_and_pair_field`, as AP3M asks
/// it of the GPU: the targets no refinement took first, the others the mesh alone)
/// against the CPU's interpolation plus its pair sum, the targets read from the sources
/// or sent; the mesh-only targets get the interpolation alone.
#[test]
fn mesh_and_pair_field_matches_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    assert!(g.sums_mesh_with_pairs() && !CpuBackend::new().sums_mesh_with_pairs());
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let pos: Vec<DVec3> = (0..6000)
        .map(|k| {
            let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
            if k % 2 == 0 {
                x
            } else {
                0.1 * x
            }
        })
        .collect();
    let mass: Vec<f64> = (0..pos.len()).map(|k| 1.0 + (k % 3) as f64).collect();
    let members: Vec<u32> = (0..pos.len() as u32).collect();
    let geom = MeshGeometry::isolated(DVec3::new(0.01, -0.02, 0.03), 0.6, 24);
    let fields: Vec<[f64; 4]> = (0..geom.n * geom.n * geom.n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1e3..1e3)))
        .collect();
    let kernel = PpKernel {
        eps: 0.01,
        a_mesh: 0.05,
    };
    let grid = CellGrid::build(&Domain::isolated(), &pos, &members, 0.5 * kernel.range());
    // every third target taken by a refinement: the kept first, then those
    let order: Vec<u32> = (0..pos.len() as u32)
        .filter(|k| k % 3 != 0)
        .chain((0..pos.len() as u32).filter(|k| k % 3 == 0))
        .collect();
    let n_pair = order.iter().filter(|&&k| k % 3 != 0).count();
    let t_pos: Vec<DVec3> = order.iter().map(|&k| pos[k as usize]).collect();
    let t_mass: Vec<f64> = order.iter().map(|&k| mass[k as usize]).collect();
    let mut cpu = CpuBackend::new();
    let scheme = Assignment::Tsc;
    let mesh_c = cpu.interpolate(&geom, scheme, &fields, &t_pos).unwrap();
    let kept = PairTargets::at(&t_pos[..n_pair], &t_mass[..n_pair]);
    let (pair_c, pairs_c) = cpu.short_range_gravity(kernel, &grid, &mass, kept).unwrap();
    let want: Vec<(DVec3, f64)> = (0..order.len())
        .map(|j| {
            let m = mesh_c[j];
            let (a, phi) = pair_c.get(j).copied().unwrap_or((DVec3::ZERO, 0.0));
            (a + DVec3::new(m[0], m[1], m[2]), phi + m[3])
        })
        .collect();
    let at = MeshAt {
        geom: &geom,
        scheme,
        fields: &fields,
    };
    for read in [true, false] {
        g.assign_mass(&geom, scheme, &pos, &mass).unwrap();
        let targets = PairTargets {
            as_sources: read.then_some(&order[..]),
            ..PairTargets::at(&t_pos, &t_mass)
        };
        let (got, pairs_g) = g
            .mesh_and_pair_field(kernel, &grid, &mass, targets, n_pair, at)
            .unwrap();
        let acc = |v: &[(DVec3, f64)]| v.iter().map(|r| r.0).collect::<Vec<_>>();
        let phi = |v: &[(DVec3, f64)]| v.iter().map(|r| r.1).collect::<Vec<_>>();
        let da = max_over_rms(&acc(&got), &acc(&want));
        let dphi = max_over_rms_of(&phi(&got), &phi(&want));
        // the mesh-only targets: the interpolation alone
        let only = (n_pair..order.len())
            .flat_map(|j| {
                let (a, p) = got[j];
                let m = mesh_c[j];
                [a.x - m[0], a.y - m[1], a.z - m[2], p - m[3]]
            })
            .fold(0.0f64, |w, d| w.max(d.abs()))
            / 1e3;
        eprintln!(
            "mesh and pairs, targets {}: {pairs_c} pairs (gpu {pairs_g}); max|da|/rms|a| \
             {da:.2e}, max|dphi|/rms|phi| {dphi:.2e}; mesh-only targets within {only:.2e} of \
             the fields' scale",
            if read {
                "read from the sources"
            } else {
                "sent"
            }
        );
        assert!(pairs_c.abs_diff(pairs_g) as f64 <= 1e-5 * pairs_c as f64);
        assert!(da <= 1e-4 && dphi <= 1e-4, "read {read}: {da:e} {dphi:e}");
        assert!(only < INTERP_TOL, "mesh-only targets: {only:e}");
    }
}

/// Gas (two particles in three) and dark matter, half in a clump in a uniform cube (the
/// dark matter's the wider), one dark particle at a gas particle's position, and the
/// setup of an isolated run.
fn gas_and_dark_case() -> (Particles, SphSetup) {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut p = Particles::default();
    for id in 0..6000u64 {
        let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
        let kind = if id % 3 == 1 { Kind::Dark } else { Kind::Gas };
        // the dark matter the wider, so that the pair grid's origin is not the gas's
        let x = match (id % 2, kind) {
            (1, _) => 0.1 * x,
            (_, Kind::Dark) => 1.3 * x,
            _ => x,
        };
        let mass = if kind == Kind::Gas { 1.0 } else { 2.5 } / 6000.0;
        p.push(id, kind, mass, x, DVec3::ZERO, 1.0);
    }
    p.pos[4] = p.pos[3];
    (p, evrard_case().1)
}

/// The mesh assignment reading its gas sources where the density pass left them (and
/// sent the others) against the CPU's assignment, with the passes that read the
/// assignment's sources after it: the interpolation at them and the pair sums with
/// targets sent, one of them coincident with a source of another kind.
#[test]
fn mesh_sources_read_from_the_gas_match_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (mut p, setup) = gas_and_dark_case();
    g.density(&mut p, &setup).unwrap();
    let n_gas = p.kind.iter().filter(|&&k| k == Kind::Gas).count() as u64;
    let geom = MeshGeometry::isolated(DVec3::new(0.01, -0.02, 0.03), 1.2, 32);
    let scheme = Assignment::Tsc;
    let total: f64 = p.mass.iter().sum();
    let mut cpu = CpuBackend::new();
    let up = |g: &GpuBackend| g.counters().unwrap().bytes_up;

    // other masses: no source is the device's gas, all are sent
    let other: Vec<f64> = p.mass.iter().map(|m| 2.0 * m).collect();
    let before = up(&g);
    g.assign_mass(&geom, scheme, &p.pos, &other).unwrap();
    let all_sent = up(&g) - before;
    let before = up(&g);
    let mesh_g = g.assign_mass(&geom, scheme, &p.pos, &p.mass).unwrap();
    let gas_read = up(&g) - before;
    let mesh_c = cpu.assign_mass(&geom, scheme, &p.pos, &p.mass).unwrap();
    let (occupied, worst) = node_error(&mesh_c, &mesh_g, total);

    let mut rng = ChaCha8Rng::seed_from_u64(24);
    let fields: Vec<[f64; 4]> = (0..geom.n * geom.n * geom.n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)))
        .collect();
    let at_g = g.interpolate(&geom, scheme, &fields, &p.pos).unwrap();
    let at_c = cpu.interpolate(&geom, scheme, &fields, &p.pos).unwrap();
    let interp = at_c
        .iter()
        .zip(&at_g)
        .flat_map(|(x, y)| (0..4).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0, nan_max);

    let kernel = PpKernel {
        eps: 0.01,
        a_mesh: 0.04,
    };
    let members: Vec<u32> = (0..p.len() as u32).collect();
    let grid = CellGrid::build(&Domain::isolated(), &p.pos, &members, 0.5 * kernel.range());
    let targets = PairTargets::at(&p.pos, &p.mass);
    let (pair_c, _) = cpu
        .short_range_gravity(kernel, &grid, &p.mass, targets)
        .unwrap();
    let (pair_g, _) = g
        .short_range_gravity(kernel, &grid, &p.mass, targets)
        .unwrap();
    let acc = |v: &[(DVec3, f64)]| v.iter().map(|r| r.0).collect::<Vec<_>>();
    let phi = |v: &[(DVec3, f64)]| v.iter().map(|r| r.1).collect::<Vec<_>>();
    let da = max_over_rms(&acc(&pair_g), &acc(&pair_c));
    let dphi = max_over_rms_of(&phi(&pair_g), &phi(&pair_c));
    eprintln!(
        "gas read from the density pass: {gas_read} B up, {all_sent} with every source \
         sent ({n_gas} gas); {occupied} nodes, max node error {worst:.2e}; interpolation at \
         the sources within {interp:.2e}; pairs with the targets sent max|da|/rms|a| \
         {da:.2e}, max|dphi|/rms|phi| {dphi:.2e}"
    );
    assert_eq!(all_sent - gas_read, 16 * n_gas, "16 B less a gas source");
    assert!(worst <= NODE_TOL, "node mass off by {worst:e}");
    assert!(interp < INTERP_TOL, "interpolation off by {interp:e}");
    assert!(da <= 1e-4 && dphi <= 1e-4, "pairs off: {da:e} {dphi:e}");
}

#[test]
fn coincident_pair_keeps_its_softened_potential() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let a = 0.05;
    let pos = [
        DVec3::new(0.1, 0.2, 0.3),
        DVec3::new(0.1, 0.2, 0.3),
        DVec3::new(0.13, 0.18, 0.31),
    ];
    let mass = [1.0, 2.0, 0.5];
    let mut exact = -mass[0] * mass[1] * 104.0 / 35.0 / a;
    for (i, j) in [(0, 2), (1, 2)] {
        let r = (pos[i] - pos[j]).length();
        exact += mass[i] * mass[j] * galmix::gravity::softening::potential(r, a);
    }
    let gp = galmix::config::GravityParams {
        solver: galmix::config::GravitySolver::Ap3m,
        softening: a,
        ..Default::default()
    };
    let (_, phi) = galmix::gravity::solver::from_params(&gp, 1.0)
        .accelerations(
            &mut g,
            &Domain::isolated(),
            galmix::gravity::solver::Sources {
                pos: &pos,
                mass: &mass,
            },
            galmix::gravity::solver::Targets {
                pos: &pos,
                self_mass: &mass,
            },
        )
        .unwrap();
    let w: f64 = 0.5 * (0..3).map(|i| mass[i] * phi[i]).sum::<f64>();
    eprintln!("coincident pair on the device: W {w:.7e}, pair sum {exact:.7e}");
    // AP3M's accuracy, as on the CPU (the lost pair would be three quarters of W)
    assert!((w - exact).abs() < 1e-2 * exact.abs(), "W {w} vs {exact}");
}

#[test]
fn buffers_beyond_the_binding_limit_are_refused_by_name() {
    let _serial = serial();
    if gpu().is_none() {
        return;
    }
    // 64 KiB of binding holds the 12-byte positions of 5461 particles, not 6000
    let mut g = GpuBackend::with_binding_limit(AdapterChoice::Any, Some(65536)).unwrap();
    let (mut p, setup) = periodic_case();
    let err = g.density(&mut p, &setup).unwrap_err().to_string();
    eprintln!("{err}");
    assert!(
        err.contains("gas positions") && err.contains("limit"),
        "{err}"
    );
    // nothing was written to the particles
    assert!(p.density.iter().all(|&d| d == 0.0));
}

/// `p` with 1500 random tracers in the Evrard sphere's cube.
fn with_tracers(mut p: Particles) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let first = p.len() as u64;
    for k in 0..1500u64 {
        let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) * 1.6 - 0.8;
        let v = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
        p.push(
            first + k,
            Kind::Tracer,
            1e-7,
            x,
            v,
            rng.gen_range(0.02..0.08),
        );
    }
    p
}

/// The tracer pass (issue 5): h, density, the interpolated gas fields and the active
/// tracers' SPH force, against the CPU.
#[test]
fn tracer_pass_matches_cpu() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, setup) = evrard_case();
    let p = with_tracers(p);
    let mut cpu = CpuBackend::new();
    let mut cp = p.clone();
    cpu.density(&mut cp, &setup).unwrap();
    cpu.hydro_forces(&mut cp, &setup).unwrap();
    // the gas's total acceleration, as the simulation would have it after gravity
    for i in 0..cp.len() {
        cp.acc[i] = cp.acc_hydro[i] + DVec3::new(0.1, -0.2, 0.3) * cp.pos[i].length();
    }
    let mut gp = cp.clone();
    g.density(&mut gp.clone(), &setup).unwrap();
    let fc = cpu.tracers(&mut cp, &setup, Some(0.5)).unwrap();
    let fg = g.tracers(&mut gp, &setup, Some(0.5)).unwrap();
    let t = &fc.index;
    assert_eq!(t, &fg.index);
    let pick = |v: &[f64]| t.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    let pick3 = |v: &[DVec3]| t.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    let dh = max_rel(&pick(&gp.h), &pick(&cp.h));
    let drho = max_rel(&pick(&gp.density), &pick(&cp.density));
    let da = max_over_rms(&pick3(&gp.acc_hydro), &pick3(&cp.acc_hydro));
    let dv = max_over_rms(&fg.vel, &fc.vel);
    let das = max_over_rms(&fg.acc, &fc.acc);
    let to3 = |v: &[f64]| {
        v.iter()
            .map(|&x| DVec3::new(x, 0.0, 0.0))
            .collect::<Vec<_>>()
    };
    let ddu = max_over_rms(&to3(&pick(&gp.dudt)), &to3(&pick(&cp.dudt)));
    let dn = max_rel(&fg.norm, &fc.norm);
    eprintln!(
        "tracers: {} in the Evrard sphere: max rel dh {dh:.2e}, drho {drho:.2e}, Shepard norm {dn:.2e}; \
         max|d|/rms: SPH acc {da:.2e}, du/dt {ddu:.2e}, interpolated v {dv:.2e}, a {das:.2e}",
        t.len()
    );
    assert!(dh <= 1e-5 && drho <= 1e-5 && dn <= 1e-5);
    assert!(da <= 1e-4 && ddu <= 1e-4 && dv <= 1e-4 && das <= 1e-4);
}

/// A small Model 63 disk (stars and dark matter dropped: the SPH passes see only gas)
/// with tracers near every 8th gas particle, and its setup.
fn disk_with_tracers_case() -> (Particles, SphSetup) {
    let p = galmix::config::Params::disk_preset(
        63,
        &[
            "initial_conditions.disk.n_dark=200".into(),
            "initial_conditions.disk.n_star=200".into(),
            "initial_conditions.disk.n_gas=3000".into(),
            "gravity.solver=\"none\"".into(),
        ],
    )
    .unwrap();
    let mut particles = galmix::ic::build(&p).unwrap();
    let kind = particles.kind.clone();
    particles.retain(|i| kind[i] == Kind::Gas);
    let sim = Simulation::new(p, particles.clone(), Box::new(CpuBackend::new())).unwrap();
    // h of the gas, to place the tracers within a kernel of it
    let mut with_h = particles.clone();
    CpuBackend::new().density(&mut with_h, &sim.setup).unwrap();
    let gas = particles.indices_of(Kind::Gas);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let first = particles.id.iter().max().unwrap() + 1;
    for (k, &i) in gas.iter().step_by(8).enumerate() {
        let offset = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
        let x = particles.pos[i] + with_h.h[i] * offset;
        let (v, u) = (particles.vel[i], particles.u[i]);
        particles.push(first + k as u64, Kind::Tracer, 1e-9, x, v, u);
    }
    (particles, sim.setup)
}

/// The periodic case, the same state drifted to mid-block and a quarter of its gas as a
/// hierarchical tick's active set: the starts of the SPH pass tests.
fn periodic_case_and_a_tick() -> (Particles, SphSetup, Particles, Vec<u32>) {
    let (p, setup) = periodic_case();
    let moved = mid_block_state(p.clone(), &setup);
    let active = every_4th(&p, Kind::Gas);
    (p, setup, moved, active)
}

/// A state a hierarchical step would meet: the whole-gas passes done on the CPU, then the
/// positions drifted by a tenth of h and u changed by a few per cent (the prediction),
/// and the gas's total acceleration set as after gravity.
fn mid_block_state(mut p: Particles, setup: &SphSetup) -> Particles {
    let mut cpu = CpuBackend::new();
    cpu.density(&mut p, setup).unwrap();
    cpu.hydro_forces(&mut p, setup).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let h_gas = p.h.iter().copied().fold(0.0, f64::max);
    for i in 0..p.len() {
        let offset = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
        let h = if p.kind[i] == Kind::Gas {
            p.h[i]
        } else {
            h_gas
        };
        p.pos[i] += 0.2 * h * offset;
        p.u[i] *= rng.gen_range(0.97..1.03);
        p.acc[i] = p.acc_hydro[i] + DVec3::new(0.1, -0.2, 0.3) * p.pos[i].length();
    }
    p
}

/// Every 4th particle of `kind` (from the first of the kind on).
fn every_4th(p: &Particles, kind: Kind) -> Vec<u32> {
    let of = p.indices_of(kind);
    of.iter().step_by(4).map(|&i| i as u32).collect()
}

/// The active-set passes of both backends on one state, and the GPU's bits.
fn active_passes(b: &mut dyn Backend, mut p: Particles, setup: &SphSetup) -> (Particles, Vec<u64>) {
    let (gas, tracers) = (every_4th(&p, Kind::Gas), every_4th(&p, Kind::Tracer));
    b.density_of(&mut p, setup, &gas).unwrap();
    b.hydro_forces_of(&mut p, setup, &gas).unwrap();
    let fields = b.tracers_of(&mut p, setup, Some(0.5), &tracers).unwrap();
    assert_eq!(fields.index, tracers);
    let bits = (0..p.len())
        .flat_map(|i| integrated_bits_of(&p, i))
        .collect();
    (p, bits)
}

/// max |a - b| / rms |b| of a scalar.
fn max_over_rms_of(a: &[f64], b: &[f64]) -> f64 {
    let to3 = |v: &[f64]| {
        v.iter()
            .map(|&x| DVec3::new(x, 0.0, 0.0))
            .collect::<Vec<_>>()
    };
    max_over_rms(&to3(a), &to3(b))
}

/// GPU against CPU at the particles `at`: (max rel dh, drho; max|d|/rms acc_hydro, du/dt,
/// mu_max).
fn differences(gp: &Particles, cp: &Particles, at: &[u32]) -> [f64; 5] {
    let pick = |v: &[f64]| at.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    let pick3 = |v: &[DVec3]| at.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    [
        max_rel(&pick(&gp.h), &pick(&cp.h)),
        max_rel(&pick(&gp.density), &pick(&cp.density)),
        max_over_rms(&pick3(&gp.acc_hydro), &pick3(&cp.acc_hydro)),
        max_over_rms_of(&pick(&gp.dudt), &pick(&cp.dudt)),
        max_over_rms_of(&pick(&gp.mu_max), &pick(&cp.mu_max)),
    ]
}

/// On the GPU, tracers_of gives the active tracers the bits the whole tracer pass gives
/// them from the same gas state.
fn tracers_of_is_the_whole_pass(gpu: &mut GpuBackend, mut p: Particles, setup: &SphSetup) {
    let (gas, tracers) = (every_4th(&p, Kind::Gas), every_4th(&p, Kind::Tracer));
    gpu.density_of(&mut p, setup, &gas).unwrap();
    let mut whole = p.clone();
    gpu.tracers(&mut whole, setup, Some(0.5)).unwrap();
    gpu.tracers_of(&mut p, setup, Some(0.5), &tracers).unwrap();
    for &t in &tracers {
        let t = t as usize;
        assert_eq!(
            [p.h[t], p.density[t], p.dudt[t], p.mu_max[t]].map(f64::to_bits),
            [whole.h[t], whole.density[t], whole.dudt[t], whole.mu_max[t]].map(f64::to_bits)
        );
        assert_eq!(p.acc_hydro[t], whole.acc_hydro[t]);
    }
}

/// density_of, hydro_forces_of and tracers_of on the GPU against the CPU with a quarter
/// of the gas and of the tracers active, within the whole passes' tolerances (the
/// tracers' force within `tracer_force`); the others' results untouched; the GPU's bits
/// the same on a second call.
fn active_parity(
    case: &str,
    p: Particles,
    setup: SphSetup,
    gpu: &mut GpuBackend,
    tracer_force: f64,
) {
    let before = mid_block_state(p, &setup);
    let (cp, _) = active_passes(&mut CpuBackend::new(), before.clone(), &setup);
    let (gp, bits) = active_passes(gpu, before.clone(), &setup);
    let (_, again) = active_passes(gpu, before.clone(), &setup);
    assert!(bits == again, "{case}: a second GPU call differs");
    tracers_of_is_the_whole_pass(gpu, before.clone(), &setup);
    let (gas, tracers) = (
        every_4th(&before, Kind::Gas),
        every_4th(&before, Kind::Tracer),
    );
    let dg = differences(&gp, &cp, &gas);
    let all: Vec<u32> = before
        .indices_of(Kind::Gas)
        .iter()
        .map(|&i| i as u32)
        .collect();
    let pick = |v: &[f64]| all.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    let dp = max_rel(&pick(&gp.pressure), &pick(&cp.pressure));
    let dc = max_rel(&pick(&gp.sound_speed), &pick(&cp.sound_speed));
    let untouched = (0..before.len() as u32)
        .filter(|i| gas.binary_search(i).is_err() && tracers.binary_search(i).is_err())
        .map(|i| i as usize)
        .all(|i| {
            gp.h[i] == before.h[i]
                && gp.density[i] == before.density[i]
                && gp.acc_hydro[i] == before.acc_hydro[i]
                && gp.dudt[i] == before.dudt[i]
                && gp.mu_max[i] == before.mu_max[i]
        });
    eprintln!(
        "{case}: {} of {} gas active: max rel dh {:.2e}, drho {:.2e}, P (all gas) {dp:.2e}, \
         c {dc:.2e}; max|d|/rms: acc {:.2e}, du/dt {:.2e}, mu_max {:.2e}; inactive untouched {untouched}",
        gas.len(),
        all.len(),
        dg[0],
        dg[1],
        dg[2],
        dg[3],
        dg[4]
    );
    assert!(untouched, "{case}: an inactive particle's results changed");
    assert!(dg[0] <= 1e-5 && dg[1] <= 1e-5, "{case}: h or density off");
    assert!(
        dp <= 1e-5 && dc <= 1e-5,
        "{case}: pressure or sound speed off"
    );
    assert!(dg[2..].iter().all(|&d| d <= 1e-4), "{case}: forces off");
    if tracers.is_empty() {
        return;
    }
    let dt = differences(&gp, &cp, &tracers);
    eprintln!(
        "{case}: {} tracers active: max rel dh {:.2e}, drho {:.2e}; max|d|/rms: acc {:.2e}, \
         du/dt {:.2e}, mu_max {:.2e}",
        tracers.len(),
        dt[0],
        dt[1],
        dt[2],
        dt[3],
        dt[4]
    );
    assert!(
        dt[0] <= 1e-5 && dt[1] <= 1e-5,
        "{case}: tracer h or density off"
    );
    assert!(
        dt[2..].iter().all(|&d| d <= tracer_force),
        "{case}: tracer forces off"
    );
}

#[test]
fn active_set_passes_match_cpu_on_evrard() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, setup) = evrard_case();
    active_parity("evrard, active set", with_tracers(p), setup, &mut g, 1e-4);
}

#[test]
fn active_set_passes_match_cpu_on_a_disk_with_tracers() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (p, setup) = disk_with_tracers_case();
    // the tracers' force within 3e-4: the disk is many h across, so its f32 separations
    // (from the grid corner) round more than the Evrard sphere's, and the max runs over
    // about a hundred tracers; tracers_of_is_the_whole_pass holds the active path to the
    // whole tracer pass bit for bit
    active_parity("disk with tracers, active set", p, setup, &mut g, 3e-4);
}

/// Two GPU simulations of one Evrard state, the first reading the accelerations only
/// summed (a global run that tracks no ids: `set_summed_accelerations`), the second
/// tracking an id, so it reads them apart.
fn summed_and_apart(sets: &[&str]) -> Option<(Simulation, Simulation)> {
    let (g_sum, g_apart) = (gpu()?, gpu()?);
    let p = params(sets);
    let particles = galmix::ic::build(&p).unwrap();
    let summed = Simulation::new(p.clone(), particles.clone(), Box::new(g_sum)).unwrap();
    let mut apart_p = p;
    apart_p.output.track_ids = vec![0];
    let apart = Simulation::new(apart_p, particles, Box::new(g_apart)).unwrap();
    Some((summed, apart))
}

/// With the accelerations read only summed, the gas's hydro acceleration is added into
/// the gravity's pair field on the device rather than sent back: the same total
/// acceleration as the two sent back apart, to f32 round-off, at every particle, from
/// the run's first pass (whose reverse lists are grown and its force found again) on,
/// and the same steps.
#[test]
fn hydro_added_into_the_pair_field_is_the_sum_sent_back_apart() {
    let _serial = serial();
    let Some((mut summed, mut apart)) = summed_and_apart(&["initial_conditions.evrard.n_side=8"])
    else {
        return;
    };
    for pass in 0..3 {
        if pass > 0 {
            summed.compute_forces().unwrap();
            apart.compute_forces().unwrap();
        }
        let (a, b) = (&summed.particles, &apart.particles);
        let err = max_over_rms(&a.acc, &b.acc);
        let hydro_apart = b.acc_hydro.iter().map(|x| x.length()).fold(0.0, f64::max);
        eprintln!("pass {pass}: max |acc summed - acc apart| / rms {err:.3e}");
        assert!(err < 1e-6, "pass {pass}: {err}");
        assert!(hydro_apart > 0.0);
        assert!(
            a.acc_hydro.iter().all(|x| *x == DVec3::ZERO),
            "the hydro part was sent back"
        );
    }
    for step in 0..2 {
        let dt = apart.dt_next;
        summed.advance(dt).unwrap();
        apart.advance(dt).unwrap();
        let (a, b) = (&summed.particles, &apart.particles);
        let err = max_over_rms(&a.vel, &b.vel);
        assert!(err < 1e-6, "step {step}: velocities {err}");
    }
}

/// Where no pair pass has every gas particle as a target (no gravity), the hydro
/// accelerations held on the device come back with the SPH pass's results, bit for bit
/// those sent back at once.
#[test]
fn held_hydro_accelerations_no_pair_pass_took_come_back_with_the_results() {
    let _serial = serial();
    let sets = ["initial_conditions.evrard.n_side=8", "gravity.solver=none"];
    let Some((mut summed, mut apart)) = summed_and_apart(&sets) else {
        return;
    };
    for _ in 0..2 {
        let (a, b) = (&summed.particles, &apart.particles);
        assert!(b.acc_hydro.iter().any(|x| *x != DVec3::ZERO));
        assert_eq!(a.acc_hydro, b.acc_hydro);
        assert_eq!(a.acc, b.acc);
        summed.compute_forces().unwrap();
        apart.compute_forces().unwrap();
    }
}
