//! The implementations of the validation cases, one file each; each reads its sizes from its spec.

mod budgets;
mod continuum;
mod convergence;
mod crossval;
mod detachment;
mod determinism;
mod diffusion;
mod elasticity;
mod highflow;
mod momentum;
mod monod;
mod morphology;
mod neighbours;
mod penetration;
mod poiseuille;
mod temperature;
mod trends;

pub(super) use crate::analysis::fields::FieldAccumulator;
pub(super) use crate::analysis::observables::Observables;
pub(super) use crate::analysis::stats::{block_means, fit_parabola, mean_and_error};
pub(super) use crate::config::presets::preset;
pub(super) use crate::config::{Config, WallRule};
pub(super) use crate::sim::Simulation;
pub(super) use crate::validation::{Measurement, measured, param, param_list};

/// Runs case `name` with the size table `size`: its measurements and, for cases that print one,
/// a table of what was measured.
pub fn run(name: &str, size: &toml::Table) -> Result<(Vec<Measurement>, Option<String>), String> {
    if name == "convergence" {
        return convergence::convergence(size).map(|(m, table)| (m, Some(table)));
    }
    if name == "trends" {
        return trends::trends(size);
    }
    if name == "morphology" {
        return morphology::morphology(size);
    }
    let measurements = match name {
        "temperature" => temperature::temperature(size),
        "momentum" => momentum::momentum(size),
        "poiseuille" => poiseuille::poiseuille(size),
        "determinism" => determinism::determinism(size),
        "neighbours" => neighbours::neighbours(size),
        "diffusion" => diffusion::diffusion(size),
        "monod" => monod::monod(size),
        "penetration" => penetration::penetration(size),
        "budgets" => budgets::budgets(size),
        "elasticity" => elasticity::elasticity(size),
        "detachment" => detachment::detachment(size),
        "continuum" => continuum::continuum(size),
        "crossval" => crossval::crossval(size),
        "highflow" => highflow::highflow(size),
        _ => Err(format!("no implementation for case {name:?}")),
    };
    measurements.map(|m| (m, None))
}

pub(super) fn new_sim(config: &Config) -> Result<Simulation, String> {
    Simulation::new(config).map_err(|e| e.to_string())
}

/// Advances `sim` by `time` [time].
pub(super) fn advance_for(sim: &mut Simulation, time: f64) {
    let steps = (time / sim.config.dpd.dt).round() as u64;
    for _ in 0..steps {
        sim.advance();
    }
}

/// Samples `f` every `every` steps over `time` [time].
pub(super) fn series(sim: &mut Simulation, time: f64, every: u64, mut f: impl FnMut(&Simulation) -> f64) -> Vec<f64> {
    let steps = (time / sim.config.dpd.dt).round() as u64;
    let mut out = Vec::with_capacity((steps / every) as usize);
    for _ in 0..steps {
        sim.advance();
        if sim.step.is_multiple_of(every) {
            out.push(f(sim));
        }
    }
    out
}

/// The `poiseuille` preset in the size table's channel (`length`, `width`), driven by `g`.
pub(super) fn driven_channel(size: &toml::Table, g: f64) -> Result<Config, String> {
    let mut c = preset("poiseuille").expect("preset exists");
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    c.dpd.body_force = g;
    Ok(c)
}

pub(super) fn equilibrium_box(size: &toml::Table) -> Result<Config, String> {
    let mut c = preset("equilibrium").expect("preset exists");
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    Ok(c)
}
