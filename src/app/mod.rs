//! The commands: `run` (one simulation with outputs), `paper` (every figure), `sweep` (grids),
//! `continuum` (the finite-difference model of a configuration).

pub mod claims;
pub mod continuum;
pub mod paper;
pub mod run;
pub mod sweep;
pub mod trend_plots;
pub mod variants;
