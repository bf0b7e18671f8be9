//! The commands: `run` (one simulation with outputs), `paper` (every figure), `sweep` (grids).

pub mod paper;
pub mod run;
pub mod sweep;
