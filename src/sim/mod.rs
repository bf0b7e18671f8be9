//! The simulation: its state and what acts on it as a whole. The files: `setup` (the initial
//! state, and one restored from a checkpoint), `step` (one time step as a list of named rules),
//! `forces` (the rules of the pass), `health` (the blow-up test), `reference` (the pass against
//! the all-pairs reference).

mod forces;
mod health;
mod reference;
mod setup;
pub mod step;

use std::borrow::Cow;

use crate::biology::inoculation::convert_to_biofilm;
use crate::biology::reaction::Reacted;
use crate::config::{BoxKind, Config};
use crate::engine::cells::CellList;
pub use crate::engine::domain::Domain;
use crate::engine::fixed::from_fine;
use crate::engine::neighbours::PairList;
use crate::engine::pass::{PassSettings, Workspace};
use crate::engine::rng::Stream;
use crate::engine::state::apply_permutation;
use crate::model::dpd::{Mobility, PairTable};
use crate::model::exchange::ExchangeParams;
use crate::model::paper::PaperModel;
use crate::model::walls::{Inlet, Walls};
use crate::particles::{ParticleKind, Particles, PermuteScratch};
pub use reference::ReferenceCheck;

/// Running totals of the substrate and biomass budgets (dimensionless amounts: sums of c_s or c_b
/// over particles). Each step's terms are summed exactly (fine fixed point, see `fixed.rs`)
/// before they are added, so the totals do not depend on the thread count or storage order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Budget {
    /// Substrate brought in by fluid re-entering through the inlet.
    pub substrate_inflow: f64,
    /// Substrate taken up by biofilm (Monod sink).
    pub substrate_consumed: f64,
    /// Substrate added by clamping c_s at 0 after a fluctuating exchange.
    pub substrate_clamped: f64,
    /// Biomass discarded by spreading with no fluid particle in range.
    pub biomass_discarded: f64,
    /// Net biomass grown (Eq. 20 over all biofilm particles, decay included).
    pub biomass_grown: f64,
    /// The decay in it (the -k3 c_b term of Eq. 20): biomass grown before decay is
    /// `biomass_grown + biomass_decayed`.
    pub biomass_decayed: f64,
}

impl Budget {
    /// Adds what the reactions of a step did (exact sums of its terms).
    pub fn add_reactions(&mut self, reacted: &Reacted) {
        self.substrate_consumed += from_fine(reacted.consumed);
        self.substrate_clamped += from_fine(reacted.clamped);
        self.biomass_grown += from_fine(reacted.grown);
        self.biomass_decayed += from_fine(reacted.decayed);
    }
}

/// A running simulation.
#[derive(Clone)]
pub struct Simulation {
    /// The resolved configuration.
    pub config: Config,
    /// Particle state.
    pub particles: Particles,
    /// The box.
    pub domain: Domain,
    /// Steps taken since the start.
    pub step: u64,
    /// Budgets since the start.
    pub budget: Budget,
    /// Whether the biofilm has been inoculated.
    pub inoculated: bool,
    /// Force along x on each moving biofilm particle [energy / r_c]; 0 in every run (the paper
    /// drives only the fluid), set by the elasticity validation to shear a bonded slab.
    pub biofilm_force: f64,
    /// Cells of width r_c for spreading, built on demand.
    cells: CellList,
    /// Whether `cells` holds the current positions and storage order.
    cells_current: bool,
    pairs: PairList,
    table: PairTable,
    /// The pair model of the pass, from `table` and `exchange`.
    model: PaperModel,
    mobility: Mobility,
    walls: Option<Walls>,
    inlet: Option<Inlet>,
    exchange: Option<ExchangeParams>,
    noise_stream: Stream,
    work: Workspace,
    pred_vx: Vec<f64>,
    pred_vy: Vec<f64>,
    rate: Vec<f64>,
    /// The particles that spread this step, (id, slot) in order of id (scratch).
    spread_scratch: Vec<(u32, usize)>,
    /// What the health test made during the last step found wrong (see [`Self::step_health`]).
    step_failure: Option<String>,
    sort_scratch: PermuteScratch,
}

impl Simulation {
    /// Time since the start [time].
    pub fn elapsed(&self) -> f64 {
        self.step as f64 * self.config.dpd.dt
    }

    /// Time measured from inoculation (negative during equilibration) [time].
    pub fn time(&self) -> f64 {
        self.elapsed() - self.config.run.equilibration
    }

    /// Which particles are integrated.
    pub fn mobility(&self) -> Mobility {
        self.mobility
    }

    /// The pair model of the pair pass.
    pub fn pair_model(&self) -> &PaperModel {
        &self.model
    }

    /// The Verlet pair list of the pair pass.
    pub fn pair_list(&self) -> &PairList {
        &self.pairs
    }

    /// The pair-pass settings of the current step: its noise, no constant force, forces stored.
    fn pass_settings(&self) -> PassSettings {
        PassSettings::new(self.config.seed, self.noise_stream, self.step)
    }

    /// A cell list (width r_c) of the current positions: the one spreading last built, if it
    /// is still current, else built here.
    pub fn cells(&self) -> Cow<'_, CellList> {
        if self.cells_current {
            Cow::Borrowed(&self.cells)
        } else {
            let mut cells = CellList::new(&self.domain);
            cells.build(&self.particles.x, &self.particles.y);
            Cow::Owned(cells)
        }
    }

    /// Turns every fluid particle for which `inside(x, y)` holds into a biofilm particle with
    /// biomass `c_b` (a prescribed biofilm shape, for validation and cross-validation); returns how
    /// many were turned. Forces are re-evaluated so that the next step starts consistently.
    pub fn place_biofilm(&mut self, inside: impl Fn(f64, f64) -> bool, c_b: f64) -> usize {
        let fixed = !self.mobility.biofilm_moves;
        let mut count = 0;
        for k in 0..self.particles.len() {
            let p = &mut self.particles;
            if p.kind[k] == ParticleKind::Fluid && inside(p.x[k], p.y[k]) {
                convert_to_biofilm(p, k, c_b, fixed);
                if fixed {
                    self.pred_vx[k] = 0.0;
                    self.pred_vy[k] = 0.0;
                }
                count += 1;
            }
        }
        self.forces_only(self.drift());
        count
    }

    /// Re-sorts particle storage in cell order. Results do not depend on storage order.
    pub fn resort(&mut self) {
        self.cells.build(&self.particles.x, &self.particles.y);
        let mut order = std::mem::take(&mut self.sort_scratch.order);
        order.clear();
        order.extend_from_slice(self.cells.cell_order());
        self.permute_storage(&order);
        self.sort_scratch.order = order;
    }

    /// Permutes storage by `order` (new slot k holds old slot order[k]); used by `resort` and by
    /// the tests of storage-order independence.
    pub fn permute_storage(&mut self, order: &[u32]) {
        self.particles.permute(order, &mut self.sort_scratch);
        self.pairs.invalidate();
        for v in [&mut self.pred_vx, &mut self.pred_vy, &mut self.rate] {
            apply_permutation(v, order, &mut self.sort_scratch.values);
        }
        self.cells_current = false;
    }
}

/// The box of a configuration: a channel spans the wall layers below y = 0 and above y = width.
fn domain_of(config: &Config) -> Domain {
    let g = &config.geometry;
    match g.kind {
        BoxKind::Channel => {
            Domain::new([0.0, -g.wall_thickness], [g.length, g.width + 2.0 * g.wall_thickness], [true, false])
        }
        BoxKind::Periodic => Domain::new([0.0, 0.0], [g.length, g.width], [true, true]),
    }
}

/// Whether substrate crosses the periodic x boundary: always in a periodic box; in a channel,
/// where that boundary is the inlet plane, only with `substrate.exchange_across_inlet`.
fn exchange_across_x(config: &Config) -> bool {
    config.geometry.kind == BoxKind::Periodic || config.substrate.exchange_across_inlet
}

#[cfg(test)]
pub(crate) mod testing {
    use super::*;
    use crate::config::presets::preset;

    /// The poiseuille channel shrunk to 12 x 6 (walls relaxed for 0.1).
    pub(crate) fn small_channel() -> Simulation {
        let mut config = preset("poiseuille").expect("preset");
        config.geometry.length = 12.0;
        config.geometry.width = 6.0;
        config.geometry.wall_relaxation = 0.1;
        Simulation::new(&config).expect("simulation")
    }

    /// Preset `name` in a channel 30 long (one chunk per thread on two threads), re-sorted every
    /// 7 steps.
    pub(crate) fn long_channel(name: &str) -> Config {
        let mut config = preset(name).expect("preset");
        (config.geometry.length, config.geometry.wall_relaxation) = (30.0, 0.1);
        config.run.resort_interval = 7;
        config
    }
}
