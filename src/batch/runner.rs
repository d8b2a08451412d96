//! Running a sweep's rows in this process: up to `jobs` at once, each in its own rayon
//! pool with the threads of the current pool shared out, so stopping the process stops
//! every row and leaves no orphans. Each row does what [`inspect`] finds (run, resume
//! from its newest checkpoint, skip, or start again); a row that fails is recorded and
//! the others go on. Results do not depend on the thread count (the engine's reductions
//! are ordered), so neither do they on `jobs`. Batched (`Backends::Batched`), the rows
//! running at once share one GPU through its batching service
//! (src/backend/gpu/service.rs), each row's results bit-identical to its solo run there.

use super::row_state::{inspect, RowState};
use super::{failures, Sweep};
use crate::backend::gpu::service::Service;
use crate::backend::{self, Backend, BackendKind};
use crate::engine::run::{self, Observer, RunOptions, Start};
use crate::engine::Simulation;
use crate::{Error, Result};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// What running one row did.
#[derive(Clone, Debug)]
pub struct RowOutcome {
    pub index: usize,
    pub name: String,
    /// What was found and done ([`RowState::action`]).
    pub action: String,
    /// The row's error, when it failed.
    pub error: Option<String>,
    pub wall_seconds: f64,
}

/// The sweep's directory made ready: `dir/sweep.toml` (the resolved sweep; rewritten only
/// when it changed) and an empty directory per row where there is none.
pub fn prepare(sweep: &Sweep, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let text = sweep.to_toml();
    let file = dir.join("sweep.toml");
    if std::fs::read_to_string(&file).ok().as_deref() != Some(text.as_str()) {
        super::write_shared(&file, &text)?;
    }
    for row in &sweep.rows {
        let d = dir.join(&row.name);
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    }
    Ok(())
}

/// Where the rows' backends come from.
#[derive(Clone, Copy)]
pub enum Backends<'a> {
    /// Each row opens its own, of this kind.
    Open(BackendKind),
    /// Each row is a member of this service's batch, on its one device.
    Batched(&'a Service),
}

impl Backends<'_> {
    fn open(self, row: &str) -> Result<Box<dyn Backend>> {
        match self {
            Backends::Open(kind) => {
                let (backend, note) = backend::open(kind)?;
                if let Some(note) = note {
                    log::info!("row {row}: {note}");
                }
                Ok(backend)
            }
            Backends::Batched(service) => Ok(Box::new(service.member())),
        }
    }
}

/// Run the rows of `sweep` (all, or only row `only_row`) into `dir`, `jobs` at once, on
/// backends of `kind`. Fails before running anything on a bad row index or `jobs`;
/// afterwards a row's failure is in its outcome, not the result.
pub fn run_sweep(
    sweep: &Sweep,
    dir: &Path,
    jobs: usize,
    kind: BackendKind,
    only_row: Option<usize>,
) -> Result<Vec<RowOutcome>> {
    run_sweep_on(sweep, dir, jobs, Backends::Open(kind), only_row)
}

/// `run_sweep` with the rows' backends from `backends`.
pub fn run_sweep_on(
    sweep: &Sweep,
    dir: &Path,
    jobs: usize,
    backends: Backends,
    only_row: Option<usize>,
) -> Result<Vec<RowOutcome>> {
    let n = sweep.rows.len();
    let rows: Vec<usize> = match only_row {
        Some(i) if i >= n => {
            return Err(Error::Invalid(format!(
                "row {i}: the sweep has rows 0 to {}",
                n - 1
            )))
        }
        Some(i) => vec![i],
        None => (0..n).collect(),
    };
    if jobs == 0 {
        return Err(Error::Invalid("jobs = 0: give at least 1".into()));
    }
    prepare(sweep, dir)?;
    let workers = jobs.min(rows.len());
    let threads = (rayon::current_num_threads() / workers).max(1);
    let pools = (0..workers)
        .map(|_| rayon::ThreadPoolBuilder::new().num_threads(threads).build())
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::Invalid(format!("a thread pool of {threads} threads: {e}")))?;
    log::info!(
        "sweep: {} rows, {workers} at once, {threads} threads each",
        rows.len()
    );
    let next = AtomicUsize::new(0);
    let outcomes = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for pool in &pools {
            s.spawn(|| {
                while let Some(&i) = rows.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let outcome = pool.install(|| run_row(sweep, dir, i, backends));
                    outcomes
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push(outcome);
                }
            });
        }
    });
    let mut outcomes = outcomes.into_inner().unwrap_or_else(|e| e.into_inner());
    outcomes.sort_by_key(|o| o.index);
    Ok(outcomes)
}

/// Row `i`: what its directory holds decides the start; a failure (an error or a panic)
/// is recorded in `dir/.failed/`.
fn run_row(sweep: &Sweep, dir: &Path, i: usize, backends: Backends) -> RowOutcome {
    let wall = Instant::now();
    let name = sweep.rows[i].name.clone();
    let mut outcome = RowOutcome {
        index: i,
        name: name.clone(),
        action: String::new(),
        error: None,
        wall_seconds: 0.0,
    };
    let attempt = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        start_row(sweep, dir, i, backends, &mut outcome.action)
    }));
    let error = match attempt {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(e.to_string()),
        Err(panic) => Some(format!("panicked: {}", panic_text(&panic))),
    };
    if let Some(e) = &error {
        log::info!("row {name}: failed: {e}");
        if let Err(w) = failures::record(dir, &name, e) {
            log::info!("row {name}: could not record the failure: {w}");
        }
    }
    outcome.error = error;
    outcome.wall_seconds = wall.elapsed().as_secs_f64();
    outcome
}

fn start_row(
    sweep: &Sweep,
    dir: &Path,
    i: usize,
    backends: Backends,
    action: &mut String,
) -> Result<()> {
    let name = &sweep.rows[i].name;
    let params = sweep.params(i)?;
    let root = dir.join(name);
    let state = inspect(&root, &params);
    *action = state.action();
    log::info!("row {name}: {action}");
    let (start, force) = match state {
        RowState::Done(_) => return Ok(()),
        RowState::NotStarted => (Start::Fresh(Box::new(params)), false),
        RowState::StartAgain { .. } => (Start::Fresh(Box::new(params)), true),
        RowState::Resume {
            checkpoint,
            overrides,
            ..
        } => (Start::Restart(checkpoint, overrides), false),
    };
    failures::clear(dir, name);
    let backend = backends.open(name)?;
    let options = RunOptions {
        out_dir: Some(root),
        force,
    };
    let mut progress = RowProgress {
        name,
        every: 1,
        t_end: 1.0,
    };
    let s = run::run(start, backend, &options, &mut progress)?;
    log::info!(
        "row {name}: finished, {} steps to t = {:.6} in {:.1} s, max |dE/E0| = {:.3e}",
        s.steps,
        s.time,
        s.wall_seconds,
        s.max_energy_error
    );
    Ok(())
}

fn panic_text(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// A row's progress: a line every `output.log_every` steps, named by the row.
struct RowProgress<'a> {
    name: &'a str,
    every: u64,
    t_end: f64,
}

impl Observer for RowProgress<'_> {
    fn started(&mut self, sim: &Simulation, t_end: f64) {
        self.every = sim.params.output.log_every;
        self.t_end = t_end;
    }
    fn stepped(&mut self, sim: &Simulation, dt: f64) {
        if sim.step.is_multiple_of(self.every) {
            log::info!(
                "row {}: step {} t = {:.5} of {:.5} ({:.1} Myr) dt = {:.3e}",
                self.name,
                sim.step,
                sim.time,
                self.t_end,
                sim.time * sim.units.time_myr,
                dt
            );
        }
    }
}
