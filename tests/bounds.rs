//! Inputs a run cannot start from are refused before any work, with an error naming what
//! is wrong: run names that leave runs/, unbounded snapshot counts, initial conditions
//! with no particles or with every particle at one point.

mod common;

use common::params;
use galmix::backend::cpu::CpuBackend;
use galmix::config::Params;
use galmix::engine::run::{self, RunOptions, Silent, Start};
use galmix::io::tipsy::{self, SnapshotInfo};
use galmix::Particles;
use std::path::Path;

fn params_error(overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Params::evrard_default(&o).unwrap_err().to_string()
}

#[test]
fn run_names_stay_under_runs() {
    for name in ["../../x", "a/b", "..", ".", ""] {
        let e = params_error(&[&format!("run.name=\"{name}\"")]);
        assert!(
            e.contains("run.name") && e.contains("one folder name"),
            "{name}: {e}"
        );
    }
    params(&["run.name=\"model63-a_1\""]);
}

#[test]
fn snapshot_count_is_bounded() {
    let e = params_error(&["output.snapshot_interval=1e-12"]);
    assert!(
        e.contains("output.snapshot_interval") && e.contains("snapshots"),
        "{e}"
    );
    params(&["output.snapshot_interval=3e-5"]);
}

/// A run from a TIPSY file holding `p`: its error.
fn run_error_from(dir: &Path, p: &Particles) -> String {
    let base = params(&["initial_conditions.evrard.n_side=8"]);
    let ic = dir.join("ic.tipsy");
    let info = SnapshotInfo {
        time: 0.0,
        units: base.units.resolve(),
        gamma: base.sph.gamma,
        softening: base.gravity.softening,
    };
    tipsy::write(&ic, p, &info).unwrap();
    let run_params = params(&[
        "initial_conditions.generator=\"file\"",
        &format!("initial_conditions.file=\"{}\"", ic.display()),
    ]);
    run::run(
        Start::Fresh(Box::new(run_params)),
        Box::new(CpuBackend::new()),
        &RunOptions {
            out_dir: Some(dir.join("run")),
            force: false,
        },
        &mut Silent,
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn degenerate_initial_conditions_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let e = run_error_from(d.path(), &Particles::default());
    assert!(e.contains("no particles"), "{e}");
    let mut p = galmix::ic::build(&params(&["initial_conditions.evrard.n_side=8"])).unwrap();
    let x = p.pos[0];
    p.pos.iter_mut().for_each(|y| *y = x);
    let e = run_error_from(d.path(), &p);
    assert!(e.contains("at one point"), "{e}");
}
