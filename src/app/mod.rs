//! The application around the engine: the command line (`cli`, one module per
//! subcommand), the benchmarks behind `galmix bench` (`bench`), and the pictures of
//! `galmix plot` and `galmix analyze ... -o` (`plot`, `plot_contour`, `plot_energy`,
//! `plot_length`, `plot_temperature`, `plot_ensemble`, `plot_sweep`, sharing `figure`). Nothing in
//! the engine, physics or I/O modules depends on it.

pub mod bench;
pub mod cli;
pub mod figure;
pub mod plot;
pub mod plot_contour;
pub mod plot_energy;
pub mod plot_ensemble;
pub mod plot_length;
pub mod plot_sweep;
pub mod plot_temperature;
