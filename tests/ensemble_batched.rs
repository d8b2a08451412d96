//! The batched GPU ensemble: `galmix ensemble --backend gpu --batched` runs three members
//! of a small Evrard sphere at once on one device, every pass over all three, and each
//! member's snapshots, checkpoints and energy.csv are byte-identical to its solo GPU run
//! (global steps; tracers with hierarchical steps). Members that part ways (other sizes,
//! other step counts, one ending first) are served apart and still match their solo
//! runs bit for bit, and so do members of one pair round whose sources reach the device
//! in the two ways (read from the assignment, sent), and a whole-gas and an active-set
//! SPH pass pending together (served apart).
//!
//! Like tests/gpu_runs.rs these pass with a printed reason where wgpu finds no adapter,
//! unless GALMIX_REQUIRE_GPU is on (set, and not "0").

mod common;
use common::{files, galmix, gpu, params, serial, text};

use galmix::backend::cpu::CpuBackend;
use galmix::backend::gpu::service::Service;
use galmix::backend::gpu::AdapterChoice;
use galmix::backend::{Backend, SphSetup};
use galmix::domain::Domain;
use galmix::engine::Simulation;
use galmix::gravity::mesh::{Assignment, MeshGeometry};
use galmix::gravity::pp::PpKernel;
use galmix::gravity::{MeshOps, PairTargets};
use galmix::neighbours::CellGrid;
use galmix::particles::{Kind, Particles};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

const MEMBERS: [&str; 3] = ["control", "px", "mx"];

/// `galmix ensemble` of the control and two variants (particle 5 moved along ±x) with
/// `sets` into `dir/out`, on the GPU, batched or each member alone; what it printed.
fn ensemble(dir: &Path, out: &str, sets: &[&str], batched: bool) -> String {
    let base = format!("{}/params/evrard.toml", env!("CARGO_MANIFEST_DIR"));
    let mut args = vec![
        "ensemble",
        base.as_str(),
        "--perturb",
        "id=5,fraction=0.75,directions=+x,-x",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    args.extend([
        "--from",
        "0",
        "--r200",
        "1",
        "--v200",
        "1",
        "--backend",
        "gpu",
        "--out",
        out,
    ]);
    if batched {
        args.push("--batched");
    }
    let run = galmix(dir, &args);
    let log = text(&run);
    assert!(run.status.success(), "{log}");
    log
}

/// The members' passes per device pass that a batched ensemble printed.
fn members_per_pass(log: &str) -> f64 {
    let line = log
        .lines()
        .find(|l| l.contains("members per pass"))
        .unwrap_or_else(|| panic!("no batching line:\n{log}"));
    let open = line.rfind('(').unwrap();
    line[open + 1..].split(' ').next().unwrap().parse().unwrap()
}

/// Each member's snapshots, checkpoints and energy.csv are the same bytes batched and
/// solo, and the batched run served the members together.
fn batched_matches_solo(case: &str, sets: &[&str]) {
    let _serial = serial();
    if gpu().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    ensemble(tmp.path(), "solo", sets, false);
    let log = ensemble(tmp.path(), "batched", sets, true);
    let together = members_per_pass(&log);
    assert!(together > 2.0, "{case}: {together} members per device pass");
    let mut compared = 0;
    for m in MEMBERS {
        let (a, b) = (
            tmp.path().join("solo").join(m),
            tmp.path().join("batched").join(m),
        );
        for sub in ["snapshots", "checkpoints"] {
            let (x, y) = (files(&a, sub), files(&b, sub));
            assert!(!x.is_empty(), "{case}: {m} wrote no {sub}");
            let names: Vec<_> = x.iter().map(|f| f.0.clone()).collect();
            assert_eq!(x, y, "{case}: {m}'s {sub} differ batched ({names:?})");
            compared += x.len();
        }
        let energy = |d: &Path| std::fs::read(d.join("energy.csv")).unwrap();
        assert_eq!(energy(&a), energy(&b), "{case}: {m}'s energy.csv differs");
    }
    eprintln!(
        "{case}: 3 members batched ({together:.2} per device pass): {compared} snapshot and \
         checkpoint files and 3 energy.csv byte-identical to the solo runs"
    );
}

#[test]
fn three_batched_members_are_byte_identical_to_their_solo_runs() {
    batched_matches_solo(
        "global steps",
        &[
            "initial_conditions.evrard.n_side=8",
            "run.t_end=0.1",
            "output.snapshot_interval=0.05",
            "output.checkpoint_every=5",
        ],
    );
}

/// The tracer and active-set passes batched: tracers in the sphere, hierarchical steps
/// whose second block runs on part of the gas.
#[test]
fn batched_tracers_and_hierarchical_steps_are_byte_identical() {
    batched_matches_solo(
        "tracers, hierarchical steps",
        &[
            "initial_conditions.evrard.n_side=8",
            "initial_conditions.evrard.tracers=true",
            "timestep.scheme=\"hierarchical\"",
            "timestep.dt_max=0.1",
            "run.t_end=0.2",
            "output.snapshot_interval=0.1",
            "output.checkpoint_every=1",
        ],
    );
}

/// Steps of a simulation on `backend`; its final particles.
fn stepped(n_side: u32, steps: usize, backend: Box<dyn Backend>) -> Particles {
    let p = params(&[&format!("initial_conditions.evrard.n_side={n_side}")]);
    let particles = galmix::ic::build(&p).unwrap();
    let mut sim = Simulation::new(p, particles, backend).unwrap();
    for _ in 0..steps {
        let dt = sim.dt_next;
        sim.advance(dt).unwrap();
    }
    sim.particles
}

/// Members of different sizes (their meshes, refinements and pair grids differ) and
/// step counts (they end one after another) through the service, against each alone.
#[test]
fn members_that_part_ways_match_their_solo_runs() {
    let _serial = serial();
    let Some(g) = gpu() else { return };
    let cases = [(6u32, 2usize), (9, 5), (8, 3)];
    let mut solo = vec![stepped(cases[0].0, cases[0].1, Box::new(g))];
    for &(n_side, steps) in &cases[1..] {
        solo.push(stepped(n_side, steps, Box::new(gpu().unwrap())));
    }
    let service = Service::open(AdapterChoice::Any).unwrap();
    let batched: Vec<Particles> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .iter()
            .map(|&(n_side, steps)| {
                let backend = Box::new(service.member());
                s.spawn(move || stepped(n_side, steps, backend))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for ((a, b), (n_side, steps)) in solo.iter().zip(&batched).zip(cases) {
        assert_eq!(a.len(), b.len());
        for i in 0..a.len() {
            assert_eq!(
                (a.pos[i].to_array(), a.vel[i].to_array(), a.u[i].to_bits()),
                (b.pos[i].to_array(), b.vel[i].to_array(), b.u[i].to_bits()),
                "n_side {n_side}, {steps} steps: particle {i} differs batched"
            );
        }
    }
    let (batches, requests) = service.counts();
    assert!(requests > batches, "no pass served two members at once");
    eprintln!(
        "members of n_side {:?} and steps {:?}: {requests} member passes in {batches} device \
         passes, each member bit-identical to its solo run",
        cases.map(|c| c.0),
        cases.map(|c| c.1)
    );
}

/// What the SPH passes leave at the gas, as bits.
fn sph_bits(p: &Particles) -> Vec<u64> {
    let gas = p.indices_of(Kind::Gas);
    gas.iter()
        .flat_map(|&i| {
            let a = p.acc_hydro[i];
            [p.h[i], p.density[i], p.dudt[i], p.mu_max[i], a.x, a.y, a.z].map(f64::to_bits)
        })
        .collect()
}

/// A small Evrard sphere (`n_side` 8), without gravity, as a run starts it: the state
/// and the SPH setup.
fn small_sphere() -> (Particles, SphSetup) {
    let p = params(&["initial_conditions.evrard.n_side=8", "gravity.solver=none"]);
    let sim = Simulation::new(
        p.clone(),
        galmix::ic::build(&p).unwrap(),
        Box::new(CpuBackend::new()),
    )
    .unwrap();
    (sim.particles, sim.setup)
}

/// One member's whole-gas SPH pass (density and hydro force in one submission) and
/// another's active-set one, pending at the service together: they are passes of two
/// kinds, served apart, and each member gets its solo run's results bit for bit.
#[test]
fn whole_and_active_sph_passes_pending_together_match_solo_runs() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (state, setup) = small_sphere();
    let active: Vec<u32> = state
        .indices_u32(Kind::Gas)
        .into_iter()
        .step_by(3)
        .collect();
    let (mut whole, mut part) = (state.clone(), state.clone());
    g.density_and_hydro_forces(&mut whole, &setup).unwrap();
    g.density_and_hydro_forces_of(&mut part, &setup, &active)
        .unwrap();
    let service = Service::open(AdapterChoice::Any).unwrap();
    // each member leaves the service as its thread ends: the service serves a round
    // only once every live member is waiting
    let (mut a, mut b) = (service.member(), service.member());
    let (state, active) = (&state, &active);
    let (batched_whole, batched_part) = std::thread::scope(|s| {
        let ha = s.spawn(move || {
            let mut q = state.clone();
            a.density_and_hydro_forces(&mut q, &setup).map(|_| q)
        });
        let hb = s.spawn(move || {
            let mut q = state.clone();
            b.density_and_hydro_forces_of(&mut q, &setup, active)
                .map(|_| q)
        });
        (ha.join().unwrap().unwrap(), hb.join().unwrap().unwrap())
    });
    assert!(
        sph_bits(&batched_whole) == sph_bits(&whole),
        "the whole-gas member differs"
    );
    assert!(
        sph_bits(&batched_part) == sph_bits(&part),
        "the active-set member differs"
    );
    // each member's pass is sent, then its results collected: two rounds a member
    assert_eq!(service.counts(), (4, 4), "served apart");
}

/// A member that leaves with its SPH pass sent and its results not collected (a run
/// that failed in its gravity) holds nobody up: the next member's pass is served, and
/// what it finds (h, density, the hydro sums) is its solo run's, bit for bit, though the
/// device read the first member's results and dropped them in between.
#[test]
fn a_member_leaving_before_it_collects_holds_nobody_up() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let (state, setup) = small_sphere();
    let mut solo = state.clone();
    g.density_and_hydro_forces(&mut solo, &setup).unwrap();
    let service = Service::open(AdapterChoice::Any).unwrap();
    {
        let mut left = service.member();
        let mut moved = state.clone();
        moved.pos.iter_mut().for_each(|x| *x *= 0.9);
        left.begin_density_and_hydro_forces(&mut moved, &setup)
            .unwrap();
    }
    let mut next = service.member();
    let mut q = state.clone();
    next.density_and_hydro_forces(&mut q, &setup).unwrap();
    assert!(sph_bits(&q) == sph_bits(&solo), "the next member differs");
    drop(next);
    assert_eq!(service.counts(), (3, 3), "sent, sent, collected");
}

/// A member's mesh assignment over `assigned` and a pair pass over its sources at `pos`
/// (read from the assignment where it was over them, else sent), every source a target
/// read from the sources: the field's bits and the pairs summed.
fn assign_then_pairs(
    backend: &mut dyn MeshOps,
    pos: &[DVec3],
    assigned: &[DVec3],
) -> (Vec<[u64; 4]>, u64) {
    let mass: Vec<f64> = (0..pos.len()).map(|k| 1.0 + (k % 5) as f64).collect();
    let mesh = MeshGeometry::isolated(DVec3::ZERO, 1.2, 16);
    backend
        .assign_mass(&mesh, Assignment::Cic, assigned, &mass)
        .unwrap();
    let kernel = PpKernel {
        eps: 0.02,
        a_mesh: 0.06,
    };
    let members: Vec<u32> = (0..pos.len() as u32).collect();
    let grid = CellGrid::build(&Domain::isolated(), pos, &members, 0.5 * kernel.range());
    let targets = PairTargets {
        as_sources: Some(&members),
        ..PairTargets::at(pos, &mass)
    };
    let (field, pairs) = backend
        .short_range_gravity(kernel, &grid, &mass, targets)
        .unwrap();
    let bits = field
        .iter()
        .map(|(a, phi)| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits(), phi.to_bits()])
        .collect();
    (bits, pairs)
}

/// One pair pass over a member whose sources are read from its assignment (sorted into
/// its grid on the device) and one whose sources are sent in grid order: the service
/// serves them in one round, and each gets its solo run's field bit for bit.
#[test]
fn a_pair_round_of_read_and_sent_sources_matches_solo_runs() {
    let _serial = serial();
    let Some(mut g) = gpu() else { return };
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut cloud = |n: usize| -> Vec<DVec3> {
        (0..n)
            .map(|k| {
                let x = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
                if k % 3 == 0 {
                    0.15 * x
                } else {
                    x
                }
            })
            .collect()
    };
    let (pos_a, pos_b) = (cloud(3000), cloud(2000));
    let elsewhere: Vec<DVec3> = pos_b.iter().map(|&x| 0.5 * x).collect();
    let solo_a = assign_then_pairs(&mut g, &pos_a, &pos_a);
    let solo_b = assign_then_pairs(&mut g, &pos_b, &elsewhere);
    let service = Service::open(AdapterChoice::Any).unwrap();
    let (mut a, mut b) = (service.member(), service.member());
    let (batched_a, batched_b) = std::thread::scope(|s| {
        let a = s.spawn(|| assign_then_pairs(&mut a, &pos_a, &pos_a));
        let b = s.spawn(|| assign_then_pairs(&mut b, &pos_b, &elsewhere));
        (a.join().unwrap(), b.join().unwrap())
    });
    let (rounds, requests) = service.counts();
    eprintln!(
        "read and sent pair sources: {requests} member passes in {rounds} rounds; {} and {} \
         pairs, each member's field bit-identical to its solo run",
        solo_a.1, solo_b.1
    );
    assert_eq!(
        (rounds, requests),
        (2, 4),
        "the assignments and the pair passes each in one round"
    );
    assert!(
        batched_a == solo_a,
        "the member that reads its sources differs"
    );
    assert!(batched_b == solo_b, "the member sent its sources differs");
}
