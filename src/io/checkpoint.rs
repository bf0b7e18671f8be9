//! Checkpoints: the full state of a run, so that a resumed run continues bit for bit.
//!
//! The random streams carry no state (pair noise is a function of seed, step and ids), so the
//! state is the particles (forces at the current positions included), the step counter, the
//! budgets and whether inoculation happened. Floating-point values are stored as their IEEE bits,
//! so a checkpoint reads back exactly.

use crate::analysis::fragments::FragmentTracker;
use crate::config::{Config, ConfigError};
use crate::particles::{ParticleKind, Particles};
use crate::sim::{Budget, Simulation};
use serde::{Deserialize, Serialize};

/// Version of the checkpoint format.
const FORMAT: u32 = 1;

/// A serialisable snapshot of a run.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Format version.
    pub format: u32,
    /// The resolved configuration, as TOML.
    pub config: String,
    /// Steps taken.
    pub step: u64,
    /// Whether the biofilm was inoculated.
    pub inoculated: bool,
    /// Budget totals (bits of inflow, consumed, clamped, discarded, grown).
    pub budget: [u64; 5],
    /// Particle ids, in storage order.
    pub id: Vec<u32>,
    /// Particle kinds (0 fluid, 1 biofilm, 2 wall).
    pub kind: Vec<u8>,
    /// Bits of x, y, vx, vy, fx, fy, c_s, c_b, each in storage order.
    pub arrays: [Vec<u64>; 8],
    /// Rows of observables.csv written so far (without header).
    pub observables: Vec<String>,
    /// Fragment tracking (deformable biofilm): rows written and attachment state.
    #[serde(default)]
    pub fragments: FragmentTracker,
    /// Rows of morphology.csv written so far.
    #[serde(default)]
    pub morphology: Vec<String>,
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn floats(v: &[u64]) -> Vec<f64> {
    v.iter().map(|&b| f64::from_bits(b)).collect()
}

impl Checkpoint {
    /// The checkpoint of `sim`, with the observables rows written so far.
    pub fn of(
        sim: &Simulation,
        observables: Vec<String>,
        fragments: FragmentTracker,
        morphology: Vec<String>,
    ) -> Checkpoint {
        let p = &sim.particles;
        let b = &sim.budget;
        Checkpoint {
            format: FORMAT,
            config: sim.config.to_toml(),
            step: sim.step,
            inoculated: sim.inoculated,
            budget: [
                b.substrate_inflow,
                b.substrate_consumed,
                b.substrate_clamped,
                b.biomass_discarded,
                b.biomass_grown,
            ]
            .map(f64::to_bits),
            id: p.id.clone(),
            kind: p.kind.iter().map(|&k| k as u8).collect(),
            arrays: [
                bits(&p.x),
                bits(&p.y),
                bits(&p.vx),
                bits(&p.vy),
                bits(&p.fx),
                bits(&p.fy),
                bits(&p.c_s),
                bits(&p.c_b),
            ],
            observables,
            fragments,
            morphology,
        }
    }

    /// The simulation this checkpoint holds, with `config` (which must equal the stored one in
    /// everything but `run.duration` and `output`).
    pub fn restore(&self, config: &Config) -> Result<Simulation, ConfigError> {
        if self.format != FORMAT {
            return Err(ConfigError(format!("checkpoint format {} is not supported; allowed: {FORMAT}", self.format)));
        }
        let stored = Config::from_toml(&self.config, "checkpoint")?;
        let mut same = config.clone();
        same.run.duration = stored.run.duration;
        same.output = stored.output.clone();
        if same != stored {
            return Err(ConfigError(
                "invalid resume: the configuration differs from the checkpoint's in more than run.duration and output.*".into(),
            ));
        }
        let n = self.id.len();
        if self.kind.len() != n || self.arrays.iter().any(|a| a.len() != n) {
            return Err(ConfigError("invalid checkpoint: arrays of different lengths".into()));
        }
        let kind = self
            .kind
            .iter()
            .map(|&k| match k {
                0 => Ok(ParticleKind::Fluid),
                1 => Ok(ParticleKind::Biofilm),
                2 => Ok(ParticleKind::Wall),
                _ => Err(ConfigError(format!("invalid checkpoint: particle kind {k}; allowed: 0, 1, 2"))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let a = &self.arrays;
        let particles = Particles {
            id: self.id.clone(),
            kind,
            x: floats(&a[0]),
            y: floats(&a[1]),
            vx: floats(&a[2]),
            vy: floats(&a[3]),
            fx: floats(&a[4]),
            fy: floats(&a[5]),
            c_s: floats(&a[6]),
            c_b: floats(&a[7]),
        };
        let [inflow, consumed, clamped, discarded, grown] = self.budget.map(f64::from_bits);
        let budget = Budget {
            substrate_inflow: inflow,
            substrate_consumed: consumed,
            substrate_clamped: clamped,
            biomass_discarded: discarded,
            biomass_grown: grown,
        };
        Ok(Simulation::resume(config, particles, self.step, budget, self.inoculated))
    }
}
