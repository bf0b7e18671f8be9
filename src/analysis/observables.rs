//! Whole-system observables written to `observables.csv`.

use crate::config::BoxKind;
use crate::particles::ParticleKind;
use crate::sim::Simulation;

/// One row of `observables.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observables {
    /// Step count since the start.
    pub step: u64,
    /// Time from inoculation [time] (negative during equilibration).
    pub time: f64,
    /// Kinetic temperature of the mobile particles [k_B T], from velocities relative to the mean
    /// velocity of their slab (unit-thick slabs across a channel, the whole box otherwise), with
    /// two degrees of freedom removed per slab.
    pub temperature: f64,
    /// Kinetic energy of the mobile particles, sum of v^2 / 2 [energy].
    pub kinetic_energy: f64,
    /// Total momentum x of the mobile particles [m r_c / time].
    pub momentum_x: f64,
    /// Total momentum y of the mobile particles [m r_c / time].
    pub momentum_y: f64,
    /// Sum of c_s over fluid and biofilm particles, and walls where they exchange (dimensionless
    /// amount).
    pub substrate_total: f64,
    /// Sum of c_b over biofilm particles: live biomass (dimensionless amount).
    pub biomass_total: f64,
    /// Number of biofilm particles.
    pub biofilm_count: usize,
    /// Substrate brought in by the inlet since the start.
    pub substrate_inflow: f64,
    /// Substrate consumed by biofilm since the start.
    pub substrate_consumed: f64,
    /// Substrate added by clamping c_s at 0 since the start.
    pub substrate_clamped: f64,
    /// Biomass grown (net of decay) since the start.
    pub biomass_grown: f64,
    /// Biomass discarded by spreading since the start.
    pub biomass_discarded: f64,
    /// Biomass lost to decay since the start (included in `biomass_grown`).
    pub biomass_decayed: f64,
}

/// CSV header matching [`Observables::csv_row`].
pub const HEADER: &str = "step,time,temperature,kinetic_energy,momentum_x,momentum_y,substrate_total,biomass_total,biofilm_count,substrate_inflow,substrate_consumed,substrate_clamped,biomass_grown,biomass_discarded,biomass_decayed";

/// The kinetic temperature of the moving particles against the mean velocity of `slabs` equal
/// slabs across a channel (one, the whole box, in a periodic box): the peculiar kinetic energy
/// per degree of freedom, 2 (n - 1) per slab of n particles; 0 without any.
pub fn slab_temperature(sim: &Simulation, slabs: usize) -> f64 {
    let p = &sim.particles;
    let mobility = sim.mobility();
    let width = sim.config.geometry.width;
    let channel = sim.config.geometry.kind == BoxKind::Channel;
    let slab_of = |y: f64| -> usize { if channel { ((y / width * slabs as f64) as usize).min(slabs - 1) } else { 0 } };
    let mut sum = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); slabs];
    for k in (0..p.len()).filter(|&k| mobility.moves(p.kind[k])) {
        let s = &mut sum[slab_of(p.y[k])];
        s.0 += p.vx[k];
        s.1 += p.vy[k];
        s.2 += p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k];
        s.3 += 1;
    }
    let (mut peculiar, mut dof) = (0.0, 0.0);
    for &(sx, sy, s2, n) in &sum {
        if n > 1 {
            peculiar += s2 - (sx * sx + sy * sy) / n as f64;
            dof += 2.0 * (n - 1) as f64;
        }
    }
    if dof > 0.0 { peculiar / dof } else { 0.0 }
}

impl Observables {
    /// Measures the current state.
    pub fn measure(sim: &Simulation) -> Observables {
        let p = &sim.particles;
        let mobility = sim.mobility();
        let channel = sim.config.geometry.kind == BoxKind::Channel;
        let slabs = if channel { sim.config.geometry.width.ceil().max(1.0) as usize } else { 1 };
        let (mut ke, mut px, mut py) = (0.0, 0.0, 0.0);
        let (mut substrate, mut biomass, mut biofilm) = (0.0, 0.0, 0usize);
        for k in 0..p.len() {
            match p.kind[k] {
                // Walls hold c_s = 0 unless they exchange (`substrate.wall_exchange`).
                ParticleKind::Wall => substrate += p.c_s[k],
                ParticleKind::Biofilm => {
                    substrate += p.c_s[k];
                    biomass += p.c_b[k];
                    biofilm += 1;
                }
                ParticleKind::Fluid => substrate += p.c_s[k],
            }
            if mobility.moves(p.kind[k]) {
                ke += 0.5 * (p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k]);
                px += p.vx[k];
                py += p.vy[k];
            }
        }
        let b = &sim.budget;
        Observables {
            step: sim.step,
            time: sim.time(),
            temperature: slab_temperature(sim, slabs),
            kinetic_energy: ke,
            momentum_x: px,
            momentum_y: py,
            substrate_total: substrate,
            biomass_total: biomass,
            biofilm_count: biofilm,
            substrate_inflow: b.substrate_inflow,
            substrate_consumed: b.substrate_consumed,
            substrate_clamped: b.substrate_clamped,
            biomass_grown: b.biomass_grown,
            biomass_discarded: b.biomass_discarded,
            biomass_decayed: b.biomass_decayed,
        }
    }

    /// The row as CSV (no newline).
    pub fn csv_row(&self) -> String {
        format!(
            "{},{:.6},{:.6},{:.6},{:.6e},{:.6e},{:.6},{:.6},{},{:.6},{:.6},{:.6e},{:.6},{:.6},{:.6}",
            self.step,
            self.time,
            self.temperature,
            self.kinetic_energy,
            self.momentum_x,
            self.momentum_y,
            self.substrate_total,
            self.biomass_total,
            self.biofilm_count,
            self.substrate_inflow,
            self.substrate_consumed,
            self.substrate_clamped,
            self.biomass_grown,
            self.biomass_discarded,
            self.biomass_decayed
        )
    }
}
