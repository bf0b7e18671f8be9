//! The engine: particle storage, cells and the Verlet pair list, the pair pass, the integrator,
//! threads, SIMD, fixed-point sums and counter-based noise. It moves geometry, ids, kinds and
//! carried scalars and sums what a model returns; the physics lives in `model` and `biology`.

pub mod cells;
pub mod domain;
pub mod fixed;
pub mod integrate;
pub mod neighbours;
pub mod pass;
pub mod rng;
pub mod simd;
pub mod state;
pub mod store;
pub mod team;
