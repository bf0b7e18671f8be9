//! Measurements of the state: observables and budgets, binned fields, morphology (with the COMSTAT
//! metrics of its image), fragments, and
//! the statistics of their series.

pub mod comstat;
pub mod fields;
pub mod fragments;
pub mod morphology;
pub mod observables;
pub mod stats;
