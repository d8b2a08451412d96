//! The application around the engine: the command line (`cli`, one module per
//! subcommand), the benchmarks behind `galmix bench` (`bench`), and the pictures of
//! `galmix plot` (`plot`) and of `galmix analyze lyapunov -o` (`plot_length`). Nothing in
//! the engine, physics or I/O modules depends on it.

pub mod bench;
pub mod cli;
pub mod plot;
pub mod plot_length;
