//! Measurements of the state: observables and budgets, binned fields, morphology, fragments.

pub mod fields;
pub mod fragments;
pub mod morphology;
pub mod observables;
