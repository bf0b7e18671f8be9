//! biofilm-dpd: deterministic 2D dissipative particle dynamics of biofilm growth in channel flow,
//! after Xu, Meakin, Tartakovsky & Scheibe, Phys. Rev. E 83, 066702 (2011).
//!
//! Units: reduced DPD units, r_c = m = k_B T = 1. The layers, each using only those below it:
//! `app` (commands) -> `sim` (set-up and the step) -> `model` (pair physics and boundaries) and
//! `biology` (kinetics, reactions, spreading) -> `engine` (particles, cells, pair list, the pair
//! pass, threads, SIMD). `analysis`, `io` and `render` read the state through `sim`; `config`
//! and `continuum` stand beside them. See ARCHITECTURE.md.

pub mod analysis;
pub mod app;
pub mod biology;
pub mod config;
pub mod continuum;
pub mod engine;
pub mod io;
pub mod model;
pub mod particles;
pub mod render;
pub mod sim;
pub mod validation;
