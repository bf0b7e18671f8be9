//! The Python extension module `biofilm_dpd._biofilm_dpd`: `Config` (`config.rs`) and
//! `Simulation` (`simulation.rs`) over the library's public API. The bindings hold no physics:
//! they load, step, sample and checkpoint as the command line's run driver does.

mod config;
mod simulation;

use biofilm_dpd::analysis::fields::HEADER as FIELDS_HEADER;
use biofilm_dpd::analysis::morphology::HEADER as MORPHOLOGY_HEADER;
use biofilm_dpd::analysis::observables::HEADER as OBSERVABLES_HEADER;
use biofilm_dpd::particles::{ParticleKind, Particles};
use pyo3::prelude::*;

#[pymodule]
fn _biofilm_dpd(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<config::PyConfig>()?;
    m.add_class::<simulation::PySimulation>()?;
    m.add_function(wrap_pyfunction!(config::presets, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let kinds: Vec<&str> = ParticleKind::ALL.iter().map(|k| k.name()).collect();
    m.add("KINDS", pyo3::types::PyTuple::new(m.py(), kinds)?)?;
    m.add("FLOAT_FIELDS", pyo3::types::PyTuple::new(m.py(), Particles::FLOAT_FIELDS)?)?;
    m.add(
        "OBSERVABLES_COLUMNS",
        pyo3::types::PyTuple::new(m.py(), OBSERVABLES_HEADER.split(',').collect::<Vec<_>>())?,
    )?;
    m.add("MORPHOLOGY_COLUMNS", pyo3::types::PyTuple::new(m.py(), MORPHOLOGY_HEADER.split(',').collect::<Vec<_>>())?)?;
    m.add("FIELDS_COLUMNS", pyo3::types::PyTuple::new(m.py(), FIELDS_HEADER.split(',').collect::<Vec<_>>())?)?;
    Ok(())
}
