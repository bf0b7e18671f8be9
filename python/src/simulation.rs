//! `Simulation`: a running simulation stepped as the command line's run driver steps one (on a
//! team of threads, health-tested after each advance), with the binned fields sampled on the
//! driver's schedule, snapshots as numpy arrays, and checkpoints the command line resumes.

use crate::config::{PyConfig, value_error};
use biofilm_dpd::analysis::fields::{BIN_VALUES, FieldAccumulator};
use biofilm_dpd::analysis::fragments::FragmentTracker;
use biofilm_dpd::analysis::observables::Observables;
use biofilm_dpd::config::Config;
use biofilm_dpd::engine::team::with_team;
use biofilm_dpd::io::checkpoint::Checkpoint;
use biofilm_dpd::io::output::write_atomic;
use biofilm_dpd::sim::Simulation;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Steps advanced between checks for Ctrl-C (a few milliseconds of the paper channel).
const INTERRUPT_EVERY: u64 = 50;

/// An I/O error as the Python exception of its kind, with its message (which names the path).
fn io_error(kind: std::io::ErrorKind, message: String) -> PyErr {
    if kind == std::io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err(message)
    } else {
        PyOSError::new_err(message)
    }
}

/// A running simulation of a configuration.
///
/// `Simulation(config, seed=None, threads=1)` builds the initial state of `config` (with its
/// `seed` replaced by `seed` when given), exactly as `biofilm-dpd run` does: the same config and
/// seed give the same bits, for any number of threads. `advance(steps)` steps it on a team of
/// `threads` threads, without the GIL.
#[pyclass(name = "Simulation", module = "biofilm_dpd")]
pub struct PySimulation {
    sim: Simulation,
    threads: usize,
    /// The fields sampled since the last `fields()` (every `output.sample_every` steps).
    fields: FieldAccumulator,
    /// Rows of observables.csv, fragment tracking and morphology rows: those of the checkpoint
    /// this simulation was resumed from (the initial observables row for a new one), carried
    /// into the checkpoints it writes.
    rows: Vec<String>,
    fragments: FragmentTracker,
    morphology: Vec<String>,
}

impl PySimulation {
    fn wrap(
        sim: Simulation,
        threads: usize,
        rows: Vec<String>,
        fragments: FragmentTracker,
        morphology: Vec<String>,
    ) -> Self {
        let bins = sim.config.output.bins;
        let fields = FieldAccumulator::new(&sim.domain, bins[0], bins[1]);
        PySimulation { sim, threads, fields, rows, fragments, morphology }
    }
}

fn check_threads(threads: usize) -> PyResult<()> {
    if threads == 0 {
        return Err(PyValueError::new_err("invalid threads 0: allowed: >= 1"));
    }
    Ok(())
}

/// Advances `sim` by `steps` as the run driver does: in pieces ending at each field sample
/// (every `output.sample_every` steps from the start), health-tested after each piece; the
/// samples go into `fields`. Sampling only reads the state, so the bits do not depend on it.
/// Checks for Ctrl-C every [`INTERRUPT_EVERY`] steps or so.
fn advance(sim: &mut Simulation, fields: &mut FieldAccumulator, steps: u64) -> PyResult<()> {
    let every = sim.config.output.sample_every;
    let end =
        sim.step.checked_add(steps).ok_or_else(|| PyValueError::new_err("invalid steps: the step count overflows"))?;
    let mut since_check = 0;
    while sim.step < end {
        let sample = (sim.step / every + 1) * every;
        let to = sample.min(end).min(sim.step + INTERRUPT_EVERY);
        let before = sim.step;
        sim.advance_by(to - sim.step);
        sim.step_health().map_err(PyRuntimeError::new_err)?;
        if sim.step == before {
            return Err(PyRuntimeError::new_err(format!("the simulation did not advance at step {before}")));
        }
        if sim.step.is_multiple_of(every) {
            fields.sample(&sim.particles);
        }
        since_check += sim.step - before;
        if since_check >= INTERRUPT_EVERY {
            since_check = 0;
            Python::attach(|py| py.check_signals())?;
        }
    }
    Ok(())
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (config, seed = None, threads = 1))]
    fn new(py: Python<'_>, config: &PyConfig, seed: Option<u64>, threads: usize) -> PyResult<Self> {
        check_threads(threads)?;
        let mut c = config.inner.clone();
        if let Some(s) = seed {
            c.seed = s;
        }
        let sim = py.detach(|| with_team(threads, || Simulation::new(&c))).map_err(value_error)?;
        let first = Observables::measure(&sim).csv_row();
        Ok(PySimulation::wrap(sim, threads, vec![first], FragmentTracker::default(), Vec::new()))
    }

    /// The simulation of a checkpoint: `path` is a checkpoint file or a run directory holding
    /// `checkpoint.json` (as `biofilm-dpd run --resume DIR` takes). `overrides` are `key=value`
    /// changes as `--set` takes on resume (only `run.duration` and `output.*` may change).
    /// It continues bit for bit: N steps, a checkpoint and M more equal N + M steps straight.
    #[staticmethod]
    #[pyo3(signature = (path, threads = 1, overrides = None))]
    fn resume(py: Python<'_>, path: PathBuf, threads: usize, overrides: Option<Vec<String>>) -> PyResult<Self> {
        check_threads(threads)?;
        let file = if path.is_dir() { path.join("checkpoint.json") } else { path.clone() };
        let checkpoint = Checkpoint::read(&file).map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidData => value_error(e),
            kind => io_error(kind, format!("cannot resume {}: {e}", path.display())),
        })?;
        let stored = Config::from_toml(&checkpoint.config, "checkpoint").map_err(value_error)?;
        let config = stored.with_overrides(&overrides.unwrap_or_default()).map_err(value_error)?;
        let sim = py.detach(|| checkpoint.restore(&config)).map_err(value_error)?;
        let Checkpoint { observables, fragments, morphology, .. } = checkpoint;
        Ok(PySimulation::wrap(sim, threads, observables, fragments, morphology))
    }

    /// Advances by `steps` time steps on a team of `threads` threads, with the GIL released.
    /// The binned fields are sampled every `output.sample_every` steps (counted from the start,
    /// as the command line samples them) for `fields()`. Raises `RuntimeError` when a step fails
    /// the health test (a blown-up particle: the message names it); the state is then past the
    /// failing step.
    fn advance(&mut self, py: Python<'_>, steps: u64) -> PyResult<()> {
        let (sim, fields, threads) = (&mut self.sim, &mut self.fields, self.threads);
        py.detach(|| with_team(threads, || advance(sim, fields, steps)))
    }

    /// Time from inoculation [DPD time units]; negative during equilibration.
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    /// Steps taken since the start.
    #[getter]
    fn step(&self) -> u64 {
        self.sim.step
    }

    /// Worker threads of `advance` (the results do not depend on them).
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    #[setter]
    fn set_threads(&mut self, threads: usize) -> PyResult<()> {
        check_threads(threads)?;
        self.threads = threads;
        Ok(())
    }

    /// A copy of the configuration being run.
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.sim.config.clone() }
    }

    /// Whether the biofilm has been inoculated (at the end of equilibration).
    #[getter]
    fn inoculated(&self) -> bool {
        self.sim.inoculated
    }

    /// The box: {"origin": (x0, y0), "length": (lx, ly), "periodic": (px, py)} [r_c]; in a
    /// channel y0 is the bottom of the lower wall layer.
    fn domain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let domain = &self.sim.domain;
        d.set_item("origin", (domain.origin[0], domain.origin[1]))?;
        d.set_item("length", (domain.length[0], domain.length[1]))?;
        d.set_item("periodic", (domain.periodic[0], domain.periodic[1]))?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.sim.particles.len()
    }

    /// A snapshot of the particles, in id order, as a dict of 1-D numpy arrays: `id` (uint32),
    /// `kind` (uint8: 0 fluid, 1 biofilm, 2 wall; see `KINDS`), then float64 `x`, `y`, `vx`,
    /// `vy`, `fx`, `fy` and every carried scalar (`c_s`, `c_b`, ...). The arrays are copied out
    /// of the live state once, then owned by numpy: later steps do not change them, and writing
    /// to them does not change the simulation.
    fn particles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.sim.particles;
        let order = p.slots_by_id();
        let d = PyDict::new(py);
        d.set_item("id", PyArray1::from_vec(py, order.iter().map(|&k| p.id[k]).collect()))?;
        d.set_item("kind", PyArray1::from_vec(py, order.iter().map(|&k| p.kind[k] as u8).collect()))?;
        for (name, values) in p.float_fields() {
            d.set_item(name, PyArray1::from_vec(py, order.iter().map(|&k| values[k]).collect()))?;
        }
        Ok(d)
    }

    /// The binned fields (`output.bins` = [nx, ny] bins over the whole box, walls included)
    /// averaged over the samples taken by `advance` since the last call (every
    /// `output.sample_every` steps), then forgotten; with no sample since, the current state is
    /// sampled once. A dict of 2-D float64 arrays of shape (ny, nx), row iy, column ix: `count`,
    /// `density`, `vx`, `vy`, `c_s`, `c_b`, `frac_fluid`, `frac_biofilm`, `frac_wall` (the
    /// columns of `fields/<step>.csv`); with `x` (nx,) and `y` (ny,) the bin centres [r_c], and
    /// `samples` (int) the number of samples averaged.
    fn fields<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let acc = &mut self.fields;
        if acc.samples() == 0 {
            acc.sample(&self.sim.particles);
        }
        let (nx, ny, samples) = (acc.nx, acc.ny, acc.samples());
        let bins = acc.mean();
        acc.clear();
        let d = PyDict::new(py);
        for (name, get) in BIN_VALUES {
            let grid = Array2::from_shape_vec((ny, nx), bins.iter().map(get).collect()).expect("ny x nx bins");
            d.set_item(name, grid.into_pyarray(py))?;
        }
        d.set_item("x", PyArray1::from_vec(py, bins[..nx].iter().map(|b| b.x).collect()))?;
        d.set_item("y", PyArray1::from_vec(py, bins.iter().step_by(nx).map(|b| b.y).collect()))?;
        d.set_item("samples", samples)?;
        Ok(d)
    }

    /// The observables of the current state (the columns of `observables.csv`): step, time,
    /// temperature, kinetic_energy, momentum_x, momentum_y, substrate_total, biomass_total,
    /// biofilm_count, and the budgets since the start.
    fn observables<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = Observables::measure(&self.sim);
        let d = PyDict::new(py);
        d.set_item("step", o.step)?;
        d.set_item("time", o.time)?;
        d.set_item("temperature", o.temperature)?;
        d.set_item("kinetic_energy", o.kinetic_energy)?;
        d.set_item("momentum_x", o.momentum_x)?;
        d.set_item("momentum_y", o.momentum_y)?;
        d.set_item("substrate_total", o.substrate_total)?;
        d.set_item("biomass_total", o.biomass_total)?;
        d.set_item("biofilm_count", o.biofilm_count)?;
        d.set_item("substrate_inflow", o.substrate_inflow)?;
        d.set_item("substrate_consumed", o.substrate_consumed)?;
        d.set_item("substrate_clamped", o.substrate_clamped)?;
        d.set_item("biomass_grown", o.biomass_grown)?;
        d.set_item("biomass_discarded", o.biomass_discarded)?;
        d.set_item("biomass_decayed", o.biomass_decayed)?;
        Ok(d)
    }

    /// Writes the full state to `path` (a file; or, for an existing directory,
    /// `path/checkpoint.json`) atomically, in the format `biofilm-dpd run --resume DIR` reads
    /// from `DIR/checkpoint.json`; returns the file written. It carries the observables,
    /// fragment and morphology rows of the checkpoint this simulation was resumed from (advances
    /// here add none).
    fn checkpoint(&self, py: Python<'_>, path: PathBuf) -> PyResult<PathBuf> {
        let file = if path.is_dir() { path.join("checkpoint.json") } else { path };
        let checkpoint = Checkpoint::of(&self.sim, self.rows.clone(), self.fragments.clone(), self.morphology.clone());
        let json = serde_json::to_string(&checkpoint).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        py.detach(|| write_atomic(&file, json.as_bytes())).map_err(|e| io_error(e.kind(), e.to_string()))?;
        Ok(file)
    }

    fn __repr__(&self) -> String {
        let s = &self.sim;
        format!(
            "Simulation(step={}, time={}, particles={}, seed={}, threads={})",
            s.step,
            s.time(),
            s.particles.len(),
            s.config.seed,
            self.threads
        )
    }
}
