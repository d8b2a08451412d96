//! Star formation in a run (src/star_formation.rs): a low-resolution disk, whose gas is
//! below the Jeans mass of its kernels, turns some of it into stars at the block ends;
//! mass is kept, the contour stays gas, the log counts what formed, and the run is the
//! same for any thread count and across a restart.

mod common;

use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::engine::Simulation;
use galmix::particles::Kind;
use galmix::star_formation::StarFormation;
use std::collections::HashSet;
use std::path::Path;

/// Model 63 with 300 particles of each kind, star formation on.
fn tiny_disk(extra: &[&str]) -> Params {
    let mut o: Vec<String> = ["n_star", "n_gas", "n_dark"]
        .iter()
        .map(|n| format!("initial_conditions.disk.{n}=300"))
        .collect();
    o.push("star_formation.enabled=true".into());
    o.extend(extra.iter().map(|s| s.to_string()));
    Params::disk_preset(63, &o).unwrap()
}

#[test]
fn stars_form_from_the_gas_with_its_mass_and_the_contour_stays_gas() {
    // at this efficiency nearly all the gas eligible at a block's end forms stars there;
    // this coarse disk's gas is unresolved at n_H of 0.01 to 0.1 cm^-3
    let p = tiny_disk(&[
        "star_formation.efficiency=100",
        "star_formation.density_min_cm3=0",
    ]);
    let recipe = StarFormation::new(
        &p.star_formation,
        p.units.resolve(),
        p.sph.gamma,
        p.sph.n_neighbours,
    );
    let particles = galmix::ic::build(&p).unwrap();
    let mut sim = Simulation::new(p, particles, Box::new(CpuBackend::new())).unwrap();
    let total = |s: &Simulation| s.particles.mass.iter().sum::<f64>();
    let (mass0, gas0) = (total(&sim), sim.particles.count(Kind::Gas));
    let stars0 = sim.particles.count(Kind::Star);
    let members: HashSet<u64> = sim.contours[0].members.iter().copied().collect();
    assert!(!members.is_empty());
    for _ in 0..5 {
        let dt = sim.dt_next.min(sim.dt_max());
        sim.advance(dt).unwrap();
    }
    let p = &sim.particles;
    let formed = sim.stars_formed.count as usize;
    assert!(formed > 0 && formed < gas0, "{formed} of {gas0}");
    assert_eq!(p.count(Kind::Gas), gas0 - formed);
    assert_eq!(p.count(Kind::Star), stars0 + formed);
    assert_eq!(total(&sim), mass0, "no mass made or lost");
    let mut held = 0;
    for i in 0..p.len() {
        if members.contains(&p.id[i]) {
            assert_eq!(p.kind[i], Kind::Gas, "contour member {}", p.id[i]);
            held += usize::from(recipe.eligible(p, i));
        }
    }
    assert!(held > 0, "some of the contour would have formed stars");
}

fn run_in(dir: &Path, p: &Params, threads: usize) -> galmix::engine::run::Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| common::run_in(dir, p, Box::new(CpuBackend::new())))
}

/// What formed, as each snapshot's log line gives it.
fn formed_per_snapshot(dir: &Path) -> Vec<u64> {
    let log = std::fs::read_to_string(dir.join("log.txt")).unwrap();
    log.lines()
        .filter_map(|l| l.split_once("became stars").map(|(head, _)| head))
        .map(|head| {
            let n = head.rsplit("resumed: ").next().unwrap();
            n.split(' ').next().unwrap().parse().unwrap()
        })
        .collect()
}

#[test]
fn star_forming_runs_are_deterministic_and_restart_exactly() {
    let sets = [
        "run.t_end=6",
        "output.snapshot_interval=2",
        "output.checkpoint_every=2",
    ];
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run_in(one.path(), &tiny_disk(&sets), 1);
    run_in(two.path(), &tiny_disk(&sets), 2);
    let formed = formed_per_snapshot(two.path());
    assert_eq!(formed.len(), 3, "snapshots 1 to 3");
    assert!(
        formed.windows(2).all(|w| w[0] <= w[1]) && formed[2] > 0,
        "{formed:?}"
    );
    let energy = |d: &Path| std::fs::read(d.join("energy.csv")).unwrap();
    assert_eq!(energy(one.path()), energy(two.path()), "1 and 2 threads");
    assert_eq!(
        common::files(one.path(), "snapshots"),
        common::files(two.path(), "snapshots")
    );
    // the kinds a checkpoint holds carry the stars formed before it
    let ckpt = two.path().join("checkpoints/ckpt_00000004.bin");
    assert!(ckpt.exists());
    common::restart(&ckpt, &[]);
    assert_eq!(energy(two.path()), energy(one.path()), "after the restart");
    assert_eq!(
        common::files(two.path(), "snapshots"),
        common::files(one.path(), "snapshots")
    );
}

#[test]
fn star_formation_is_refused_where_no_gas_could_form_stars() {
    let o = |sets: &[&str]| {
        let v: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Params::disk_preset(63, &v).unwrap_err().to_string()
    };
    let e = o(&["star_formation.enabled=true", "gravity.solver=\"none\""]);
    assert!(
        e.contains("star_formation.enabled") && e.contains("self-gravity"),
        "{e}"
    );
    let e = o(&["star_formation.enabled=true", "thermal.jeans_floor=1"]);
    assert!(
        e.contains("star_formation.jeans_ratio") && e.contains("jeans_floor"),
        "{e}"
    );
    let e = o(&["star_formation.efficiency=0"]);
    assert!(
        e.contains("star_formation.efficiency") && e.contains("> 0"),
        "{e}"
    );
    // off, the section is not in the parameters' text, so older runs' hashes hold
    let text = Params::disk_preset(63, &[]).unwrap().to_toml_string();
    assert!(!text.contains("star_formation"), "{text}");
}

/// The GPU backend re-reads which particles are gas at each pass: the same disk forms
/// stars there as on the CPU (the first block's densities differ by f32 rounding, so
/// the counts within a few per cent), keeps its mass, and ends with every new star out
/// of the SPH.
#[test]
fn stars_form_on_the_gpu_as_on_the_cpu() {
    let _one = common::serial();
    let Some(g) = common::gpu() else { return };
    // about half the eligible gas in three blocks, far from the last kernel of gas kept
    let p = tiny_disk(&[
        "star_formation.efficiency=5",
        "star_formation.density_min_cm3=0",
    ]);
    let formed = |backend: Box<dyn galmix::backend::Backend>| {
        let particles = galmix::ic::build(&p).unwrap();
        let mut sim = Simulation::new(p.clone(), particles, backend).unwrap();
        let mass0: f64 = sim.particles.mass.iter().sum();
        for _ in 0..3 {
            let dt = sim.dt_next.min(sim.dt_max());
            sim.advance(dt).unwrap();
        }
        assert_eq!(sim.particles.mass.iter().sum::<f64>(), mass0);
        sim.stars_formed.count as f64
    };
    let (cpu, gpu) = (formed(Box::new(CpuBackend::new())), formed(Box::new(g)));
    eprintln!("stars formed in 3 blocks: cpu {cpu}, gpu {gpu}");
    assert!(
        cpu > 30.0 && cpu < 200.0 && (gpu / cpu - 1.0).abs() < 0.05,
        "cpu {cpu}, gpu {gpu}"
    );
}
