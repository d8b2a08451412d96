//! Where `contours.max_tracers` first stopped surgery's insertion in a run: from then on
//! the contour's long gaps stay unfilled, so its L is no longer the length of a resolved
//! contour and a fit of λ past that point measures the cap, not the flow.
//!
//! The run says so in its log.txt, once each time the cap starts to bind
//! (`step S: contours.max_tracers = N reached; ...`, src/engine/run.rs); the time of step
//! S is contour.csv's.

use crate::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// The first step at which the cap withheld an insertion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TracerCap {
    pub step: u64,
    /// [Myr]
    pub time: f64,
    pub max_tracers: u64,
}

/// What the log line starts with after `step S: `.
const LINE: &str = "contours.max_tracers = ";

/// The first `step S: contours.max_tracers = N reached` line of `log` whose step is one
/// of the run's rows (`steps`, with `times` in Myr); a line of an abandoned stretch past
/// the last row is not the run's. None where the cap never bound.
pub fn first_binding(log: &str, steps: &[u64], times: &[f64]) -> Option<TracerCap> {
    log.lines().find_map(|line| {
        let rest = line.strip_prefix("step ")?;
        let (step, rest) = rest.split_once(": ")?;
        let (cap, _) = rest.strip_prefix(LINE)?.split_once(' ')?;
        let step: u64 = step.parse().ok()?;
        let k = steps.iter().position(|&s| s == step)?;
        Some(TracerCap {
            step,
            time: times[k],
            max_tracers: cap.parse().ok()?,
        })
    })
}

/// [`first_binding`] of the run in `run` (its log.txt; none if it has no log).
pub fn of_run(run: &Path, steps: &[u64], times: &[f64]) -> Result<Option<TracerCap>> {
    let path = run.join("log.txt");
    match std::fs::read_to_string(&path) {
        Ok(log) => Ok(first_binding(&log, steps, times)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(&path, e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "backend: cpu (1 threads)\n\
        step 40: contour 0: 12 tracers inserted\n\
        step 275: contours.max_tracers = 100000 reached; insertion stops while it binds\n\
        step 300: contours.max_tracers = 100000 reached; insertion stops while it binds\n";

    #[test]
    fn the_first_binding_step_is_found_with_its_time() {
        let steps = [0, 274, 275, 276, 300];
        let times = [0.0, 273.9, 275.0, 276.1, 300.0];
        assert_eq!(
            first_binding(LOG, &steps, &times),
            Some(TracerCap {
                step: 275,
                time: 275.0,
                max_tracers: 100_000
            })
        );
    }

    #[test]
    fn a_binding_past_the_rows_is_not_the_runs() {
        // the rows after a checkpoint were abandoned and run again with a larger cap
        let steps = [0, 200, 274];
        let times = [0.0, 200.0, 273.9];
        assert_eq!(first_binding(LOG, &steps, &times), None);
        assert_eq!(first_binding("step 3: dt 0.1\n", &steps, &times), None);
    }
}
