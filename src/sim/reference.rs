//! The pair pass against the independent all-pairs reference of the paper's model, in any
//! instruction set.

use super::{Simulation, exchange_across_x};
use crate::engine::cells::brute_force_pairs;
use crate::engine::neighbours::listed_pairs_within_cutoff;
use crate::engine::pass::{PassSettings, Workspace, pair_pass};
use crate::engine::simd::Instructions;
use crate::model::paper::{EXCHANGED, PaperModel, paper_reference};
use crate::particles::{ParticleKind, SharedParticles};

/// The pair pass against the brute-force all-pairs reference ([`Simulation::reference_check`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceCheck {
    /// Largest difference of a pair force component, bonds included [energy / r_c].
    pub force_difference: f64,
    /// Largest difference of a substrate exchange rate [1 / time].
    pub rate_difference: f64,
    /// Largest difference of a bond force component (the pass's: its forces less those without
    /// bonds) [energy / r_c].
    pub bond_difference: f64,
    /// Largest bond force component of the reference (0 without bonds) [energy / r_c].
    pub bond_scale: f64,
    /// Pairs within r_c (other than wall-wall pairs, which the list leaves out) found by the list
    /// and not by the all-pairs search, or the other way round.
    pub missing_pairs: usize,
}

impl Simulation {
    /// The pair pass (with the simulation's list as it stands, built up to `skin` / 2 of motion
    /// ago) in the instruction set `instructions` against the brute-force all-pairs reference at
    /// the current state ([`ReferenceCheck`]).
    pub fn reference_check(&self, instructions: Instructions) -> ReferenceCheck {
        let settings = PassSettings { instructions, ..self.pass_settings() };
        let pass = |model: &PaperModel| {
            let mut p = self.particles.clone();
            let mut rate = vec![0.0; p.len()];
            let (mut vx, mut vy) = (self.pred_vx.clone(), self.pred_vy.clone());
            let (vel, work) = ((&mut vx[..], &mut vy[..]), &mut Workspace::default());
            let (pairs, domain, model) = (&self.pairs, &self.domain, (model, &settings));
            let shared = (SharedParticles::new(&mut p), EXCHANGED);
            pair_pass(pairs, domain, shared, vel, model, [&mut rate], work, |_, _, _| {}, |(), ()| ());
            (p.fx, p.fy, rate)
        };
        let (fx, fy, rate) = pass(&self.model);
        let p = &self.particles;
        let c = &self.config;
        let (vel, noise) = ((&self.pred_vx[..], &self.pred_vy[..]), (c.seed, self.noise_stream, self.step));
        let across = exchange_across_x(c);
        let brute = paper_reference(&self.domain, p, vel, &self.table, self.exchange, across, noise, c.dpd.dt);
        let largest = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let force_difference = largest(&fx, &brute.fx).max(largest(&fy, &brute.fy));
        let rate_difference = largest(&rate, &brute.rate);
        let bond_scale = brute.bond_fx.iter().chain(&brute.bond_fy).fold(0.0, |m: f64, f| m.max(f.abs()));
        // The pass's bond forces: its forces less those of the same pass without bonds.
        let without = PaperModel::new(&self.table.without_bonds(), self.exchange, across, c.dpd.dt);
        let (free_x, free_y, _) = pass(&without);
        let bonds = |f: &[f64], free: &[f64]| f.iter().zip(free).map(|(f, g)| f - g).collect::<Vec<_>>();
        let bond_difference =
            largest(&bonds(&fx, &free_x), &brute.bond_fx).max(largest(&bonds(&fy, &free_y), &brute.bond_fy));
        let listed = listed_pairs_within_cutoff(&self.pairs, &p.x, &p.y, &p.id, &self.domain);
        // The list leaves out wall-wall pairs (no force, no substrate).
        let slot = p.slots_by_id();
        let wall = |id: u32| p.kind[slot[id as usize]] == ParticleKind::Wall;
        let mut brute_pairs = brute_force_pairs(&p.x, &p.y, &p.id, &self.domain);
        brute_pairs.retain(|&(a, b)| !(wall(a) && wall(b)));
        let missing_pairs = listed.iter().filter(|q| brute_pairs.binary_search(q).is_err()).count()
            + brute_pairs.iter().filter(|q| listed.binary_search(q).is_err()).count();
        ReferenceCheck { force_difference, rate_difference, bond_difference, bond_scale, missing_pairs }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::testing::long_channel;

    /// The pass gives the same forces and exchange rates, bit for bit, in every instruction set
    /// the CPU offers: in a periodic box (equilibrium) with and without substrate (exchanged
    /// across the periodic x boundary), in the channel (poiseuille), with substrate (fig2) and
    /// with the bonds of a deformable biofilm (fig7, biofilm placed on the lower wall); the
    /// substrate varies along x, so that pairs exchange it.
    #[test]
    fn the_pass_gives_the_same_bits_in_every_instruction_set() {
        let mut box_with_substrate = long_channel("equilibrium");
        box_with_substrate.substrate.enabled = true;
        // (case, config, periodic across, substrate exchanged, bonds)
        let cases = [
            ("equilibrium", long_channel("equilibrium"), true, false, false),
            ("box with substrate", box_with_substrate, true, true, false),
            ("poiseuille", long_channel("poiseuille"), false, false, false),
            ("fig2", long_channel("fig2"), false, true, false),
            ("fig7", long_channel("fig7"), false, true, true),
        ];
        for (name, config, periodic, substrate, bonds) in cases {
            let mut sim = Simulation::new(&config).expect("simulation");
            if bonds {
                assert!(sim.place_biofilm(|x, y| y < 4.0 && (10.0..20.0).contains(&x), 1.0) > 100);
            }
            for _ in 0..5 {
                sim.advance();
            }
            let p = &mut sim.particles;
            for k in 0..p.len() {
                p.c_s[k] = (0.3 * p.x[k]).sin().abs();
            }
            let pass = |instructions| {
                let settings = PassSettings { instructions, ..sim.pass_settings() };
                let (mut p, mut rate) = (sim.particles.clone(), vec![0.0; sim.particles.len()]);
                let (mut vx, mut vy) = (sim.pred_vx.clone(), sim.pred_vy.clone());
                let (vel, work) = ((&mut vx[..], &mut vy[..]), &mut Workspace::default());
                let (pairs, domain, model) = (&sim.pairs, &sim.domain, (&sim.model, &settings));
                let shared = (SharedParticles::new(&mut p), EXCHANGED);
                pair_pass(pairs, domain, shared, vel, model, [&mut rate], work, |_, _, _| {}, |(), ()| ());
                let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<u64>>();
                (bits(&p.fx), bits(&p.fy), bits(&rate))
            };
            let portable = pass(Instructions::Portable);
            assert!(portable.0.iter().any(|&f| f != 0), "{name}: forces were computed");
            assert_eq!(portable.2.iter().any(|&c| c != 0), substrate, "{name}: substrate exchanged");
            assert_eq!(sim.domain.periodic[1], periodic, "{name}: periodic across");
            assert_eq!(sim.mobility.biofilm_moves, bonds, "{name}: bonds between biofilm particles");
            for &instructions in Instructions::available() {
                assert!(pass(instructions) == portable, "{name}: {instructions:?} differs from the portable pass");
            }
        }
    }
}
