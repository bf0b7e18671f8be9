//! Measurements of the state: observables and budgets, binned fields, morphology, fragments, and
//! the statistics of their series.

pub mod fields;
pub mod fragments;
pub mod morphology;
pub mod observables;
pub mod stats;
