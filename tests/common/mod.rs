//! Shared by the integration tests: parameters from the embedded defaults, and the GPU
//! adapter (skipped with a printed reason where there is none, unless
//! GALMIX_REQUIRE_GPU is set, as .ci/run does, when its absence fails the test).
#![allow(dead_code)] // each test crate uses its own part

use galmix::backend::gpu::{describe, AdapterChoice, GpuBackend};
use galmix::backend::Backend;
use galmix::config::Params;
use galmix::engine::run::{self, RunOptions, Silent, Start};
use std::path::{Path, PathBuf};

pub fn params(overrides: &[&str]) -> Params {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Params::evrard_default(&o).expect("valid parameters")
}

/// One GPU test at a time: adapters shared by concurrent tests (lavapipe's threads most
/// of all) slow each other down many times over.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn gpu() -> Option<GpuBackend> {
    match GpuBackend::new(AdapterChoice::Any) {
        Ok(g) => {
            eprintln!("adapter: {}", describe(g.adapter()));
            Some(g)
        }
        Err(why) if std::env::var_os("GALMIX_REQUIRE_GPU").is_none() => {
            eprintln!("skipped, no GPU adapter: {why}");
            None
        }
        Err(why) => panic!("GALMIX_REQUIRE_GPU is set but there is no adapter: {why}"),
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
