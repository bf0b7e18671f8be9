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
use std::collections::BTreeMap;

/// Version of the checkpoint format written: 2, the particle arrays keyed by field name.
/// Format 1 (the eight arrays x, y, vx, vy, fx, fy, c_s, c_b in that order) is still read.
const FORMAT: u32 = 2;

/// The arrays of format 1, in their order.
const FORMAT_1_ARRAYS: [&str; 8] = ["x", "y", "vx", "vy", "fx", "fy", "c_s", "c_b"];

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
    /// Bits of the decayed biomass budget (absent in older checkpoints: 0).
    #[serde(default)]
    pub decayed: u64,
    /// Particle ids, in storage order.
    pub id: Vec<u32>,
    /// Particle kinds (0 fluid, 1 biofilm, 2 wall).
    pub kind: Vec<u8>,
    /// Bits of every f64 field of the particles ([`Particles::FLOAT_FIELDS`]), by name, each in
    /// storage order.
    #[serde(default)]
    pub fields: BTreeMap<String, Vec<u64>>,
    /// Format 1 only: bits of x, y, vx, vy, fx, fy, c_s, c_b, each in storage order.
    #[serde(default, skip_serializing)]
    pub arrays: Option<[Vec<u64>; 8]>,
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

/// Particle fields added after checkpoints were first written: one that lacks them restores
/// them as 0 (the value they start at).
const ADDED_FIELDS: &[&str] = &["laps_behind"];

impl Checkpoint {
    /// Reads the checkpoint file `file`. A file that cannot be read keeps its error kind
    /// (`NotFound`, ...); one that is not a checkpoint is `InvalidData`; both messages name the
    /// file.
    pub fn read(file: &std::path::Path) -> std::io::Result<Checkpoint> {
        let text = std::fs::read_to_string(file).map_err(|e| crate::io::output::named(e, "reading", file))?;
        serde_json::from_str(&text).map_err(|e| {
            std::io::Error::new(std::io::ErrorKind::InvalidData, format!("invalid checkpoint {}: {e}", file.display()))
        })
    }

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
            decayed: b.biomass_decayed.to_bits(),
            id: p.id.clone(),
            kind: p.kind.iter().map(|&k| k as u8).collect(),
            fields: p.float_fields().into_iter().map(|(name, v)| (name.to_string(), bits(v))).collect(),
            arrays: None,
            observables,
            fragments,
            morphology,
        }
    }

    /// The simulation this checkpoint holds, with `config` (which must equal the stored one in
    /// everything but `run.duration` and `output`).
    pub fn restore(&self, config: &Config) -> Result<Simulation, ConfigError> {
        let fields = match (self.format, &self.arrays) {
            (FORMAT, _) => self.fields.clone(),
            (1, Some(arrays)) => FORMAT_1_ARRAYS.iter().map(|n| n.to_string()).zip(arrays.iter().cloned()).collect(),
            _ => {
                return Err(ConfigError(format!(
                    "checkpoint format {} is not supported; allowed: 1, {FORMAT}",
                    self.format
                )));
            }
        };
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
        let kind = self
            .kind
            .iter()
            .map(|&k| {
                ParticleKind::from_index(k)
                    .ok_or_else(|| ConfigError(format!("invalid checkpoint: particle kind {k}; allowed: 0, 1, 2")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut particles = Particles { id: self.id.clone(), kind, ..Particles::default() };
        for (name, values) in particles.float_fields_mut() {
            let Some(stored) = fields.get(name) else {
                if ADDED_FIELDS.contains(&name) {
                    *values = vec![0.0; n];
                    continue;
                }
                return Err(ConfigError(format!("invalid checkpoint: no particle field {name:?}")));
            };
            *values = stored.iter().map(|&b| f64::from_bits(b)).collect();
        }
        if let Some(extra) = fields.keys().find(|k| !Particles::FLOAT_FIELDS.contains(&k.as_str())) {
            return Err(ConfigError(format!(
                "invalid checkpoint: unknown particle field {extra:?}; allowed: {}",
                Particles::FLOAT_FIELDS.join(", ")
            )));
        }
        if particles.kind.len() != n || particles.float_fields().iter().any(|(_, v)| v.len() != n) {
            return Err(ConfigError("invalid checkpoint: arrays of different lengths".into()));
        }
        let [inflow, consumed, clamped, discarded, grown] = self.budget.map(f64::from_bits);
        let budget = Budget {
            substrate_inflow: inflow,
            substrate_consumed: consumed,
            substrate_clamped: clamped,
            biomass_discarded: discarded,
            biomass_grown: grown,
            biomass_decayed: f64::from_bits(self.decayed),
        };
        Ok(Simulation::resume(config, particles, self.step, budget, self.inoculated))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::presets::preset;

    /// A small fig2 channel a few steps in.
    fn small_sim() -> Simulation {
        let mut c = preset("fig2").expect("preset");
        (c.geometry.length, c.geometry.width, c.geometry.wall_relaxation) = (8.0, 4.0, 0.0);
        let mut sim = Simulation::new(&c).expect("simulation");
        sim.advance_by(3);
        sim
    }

    /// A checkpoint restores every field bit for bit, through JSON; one of format 1 (the eight
    /// arrays in order) restores the same state; a missing or unknown field is named.
    #[test]
    fn fields_by_name_and_the_old_format_restore_the_state() {
        let sim = small_sim();
        let c = Checkpoint::of(&sim, Vec::new(), FragmentTracker::default(), Vec::new());
        let json = serde_json::to_string(&c).expect("json");
        let back: Checkpoint = serde_json::from_str(&json).expect("read");
        assert_eq!(back.restore(&sim.config).expect("restore").particles, sim.particles);
        let mut old = back.clone();
        old.format = 1;
        old.arrays = Some(FORMAT_1_ARRAYS.map(|n| back.fields[n].clone()));
        old.fields.clear();
        assert_eq!(old.restore(&sim.config).expect("format 1").particles, sim.particles);
        let mut missing = back.clone();
        missing.fields.remove("c_b");
        let e = missing.restore(&sim.config).err().expect("refused");
        assert!(e.0.contains("no particle field \"c_b\""), "{e}");
        let mut unknown = back;
        unknown.fields.insert("c_q".into(), vec![0; sim.particles.len()]);
        let e = unknown.restore(&sim.config).err().expect("refused");
        assert!(e.0.contains("unknown particle field \"c_q\""), "{e}");
    }
}
