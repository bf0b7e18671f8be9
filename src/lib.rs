//! biofilm-dpd: deterministic 2D dissipative particle dynamics of biofilm growth in channel flow,
//! after Xu, Meakin, Tartakovsky & Scheibe, Phys. Rev. E 83, 066702 (2011).
//!
//! Units: reduced DPD units, r_c = m = k_B T = 1. See ARCHITECTURE.md for the modules and the
//! order of operations in one time step.

pub mod biomass;
pub mod bonds;
pub mod cells;
pub mod checkpoint;
pub mod config;
pub mod continuum;
pub mod fields;
pub mod fixed;
pub mod forces;
pub mod formats;
pub mod fragments;
pub mod integrate;
pub mod interactions;
pub mod morphology;
pub mod neighbours;
pub mod observables;
pub mod output;
pub mod paper;
pub mod presets;
pub mod provenance;
pub mod reaction;
pub mod render;
pub mod rng;
pub mod run;
pub mod sim;
pub mod simd;
pub mod state;
pub mod substrate;
pub mod sweep;
pub mod team;
pub mod validation;
pub mod walls;
