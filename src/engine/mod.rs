//! The engine: the simulation state (`state`), one step as a list of named passes
//! (`step`), the kick-drift-kick integrator (`integrator`), the timestep criteria
//! (`timestep`), hierarchical steps in power-of-two bins (`hierarchical`, `timebins`),
//! and the run driver with its run directory (`run`, `run_dir`, `manifest`) and its
//! memory budget (`budget`).

pub mod budget;
pub mod hierarchical;
pub mod integrator;
pub mod manifest;
pub mod run;
pub mod run_dir;
pub mod state;
pub mod step;
pub mod timebins;
pub mod timestep;

pub use state::{Energies, Simulation};
