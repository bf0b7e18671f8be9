//! Spreading of excess biomass (Sec. II.B): a biofilm particle above its threshold gives biomass
//! to its nearest fluid neighbour within r_c, which becomes biofilm. The rules
//! ([`SpreadingRule`]) differ in the threshold and the amount: the paper's gives the excess above
//! c_b = 1 at every step, `quantum` lets the excess grow to a quantum first, `divide` halves the
//! giver's biomass.

use super::inoculation::convert_to_biofilm;
use crate::config::{Biofilm, SpreadingRule};
use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::particles::{ParticleKind, Particles};

/// The biomass above which a particle of `biofilm` gives: 1 (c_bm), or 1 + the quantum.
pub fn threshold(biofilm: &Biofilm) -> f64 {
    match biofilm.spreading {
        SpreadingRule::Paper | SpreadingRule::Divide => 1.0,
        SpreadingRule::Quantum => 1.0 + biofilm.spreading_quantum,
    }
}

/// What a giver with biomass `c_b` keeps under `rule` when a fluid neighbour takes the rest.
fn kept(rule: SpreadingRule, c_b: f64) -> f64 {
    match rule {
        SpreadingRule::Paper | SpreadingRule::Quantum => 1.0,
        SpreadingRule::Divide => 0.5 * c_b,
    }
}

/// Outcome of one spreading pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Spreading {
    /// Particles converted from fluid to biofilm.
    pub converted: usize,
    /// Biomass discarded because no fluid particle was within r_c (dimensionless).
    pub discarded: f64,
}

/// The particles that spread this step: every biofilm particle with c_b above `threshold`, as
/// (id, slot) in order of id, into `givers` (whose contents are replaced).
pub fn givers(p: &Particles, threshold: f64, givers: &mut Vec<(u32, usize)>) {
    givers.clear();
    givers.extend(
        (0..p.len()).filter(|&s| p.kind[s] == ParticleKind::Biofilm && p.c_b[s] > threshold).map(|s| (p.id[s], s)),
    );
    givers.sort_unstable();
}

/// Spreading (Sec. II.B) by `rule`: every particle of `givers` (from [`givers`]), in order of id,
/// gives to the nearest fluid particle within r_c (ties by id), which becomes biofilm: the paper's
/// and the quantum rule keep 1 and give the rest, division gives half. With no fluid particle in
/// range the giver keeps 1 and the excess is discarded and counted. `cells` must be built for the
/// current positions. Converted particles are not fluid any more for later events of the pass.
/// Without `across_x` no biomass is given across the periodic x boundary (the inlet plane).
#[allow(clippy::too_many_arguments)]
pub fn spread(
    p: &mut Particles,
    cells: &CellList,
    domain: &Domain,
    givers: &[(u32, usize)],
    rule: SpreadingRule,
    fixed: bool,
    across_x: bool,
) -> Spreading {
    let mut out = Spreading::default();
    for &(_, s) in givers {
        let mut best: Option<(f64, u32, usize)> = None;
        for t in cells.neighbourhood(p.x[s], p.y[s]) {
            let t = t as usize;
            if p.kind[t] != ParticleKind::Fluid {
                continue;
            }
            let dx = domain.image_x(p.x[t] - p.x[s]);
            let dy = domain.image_y(p.y[t] - p.y[s]);
            let d2 = dx * dx + dy * dy;
            if d2 >= R_C * R_C || (!across_x && dx != p.x[t] - p.x[s]) {
                continue;
            }
            let better = match best {
                None => true,
                Some((bd, bid, _)) => d2 < bd || (d2 == bd && p.id[t] < bid),
            };
            if better {
                best = Some((d2, p.id[t], t));
            }
        }
        match best {
            Some((_, _, t)) => {
                let keep = kept(rule, p.c_b[s]);
                convert_to_biofilm(p, t, p.c_b[s] - keep, fixed);
                p.c_b[s] = keep;
                out.converted += 1;
            }
            None => {
                out.discarded += p.c_b[s] - 1.0;
                p.c_b[s] = 1.0;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    /// A giver at c_b = 1.2 with a near and a far fluid particle in range, and a lone giver with
    /// none: what each rule gives, keeps and discards.
    #[test]
    fn each_rule_gives_what_it_says() {
        let domain = Domain::new([0.0, 0.0], [6.0, 6.0], [true, true]);
        let mut base = Particles::default();
        for (id, kind, x, y, c_b) in [
            (0, ParticleKind::Biofilm, 1.0, 1.0, 1.2),
            (1, ParticleKind::Fluid, 1.5, 1.0, 0.0),
            (2, ParticleKind::Fluid, 1.0, 1.8, 0.0),
            (3, ParticleKind::Biofilm, 4.0, 4.0, 1.7),
        ] {
            base.id.push(id);
            base.kind.push(kind);
            for (name, v) in base.float_fields_mut() {
                v.push(match name {
                    "x" => x,
                    "y" => y,
                    "c_b" => c_b,
                    _ => 0.0,
                });
            }
        }
        let mut cells = CellList::new(&domain);
        cells.build(&base.x, &base.y);
        let mut biofilm = Config::default().biofilm;
        for (rule, above, giver, new, lone) in [
            (SpreadingRule::Paper, 1.0, 1.0, 0.2, 1.0),
            (SpreadingRule::Divide, 1.0, 0.6, 0.6, 1.0),
            (SpreadingRule::Quantum, 1.5, 1.2, 0.0, 1.0),
        ] {
            biofilm.spreading = rule;
            assert_eq!(threshold(&biofilm), above);
            let mut p = base.clone();
            let mut list = Vec::new();
            givers(&p, above, &mut list);
            let out = spread(&mut p, &cells, &domain, &list, rule, true, true);
            assert_eq!(p.c_b[0], giver, "{rule:?}");
            assert!((p.c_b[1] - new).abs() < 1e-15, "{rule:?}");
            assert_eq!(p.kind[1] == ParticleKind::Biofilm, new > 0.0, "{rule:?}");
            assert_eq!(p.kind[2], ParticleKind::Fluid, "{rule:?}: the nearest takes it");
            assert_eq!(p.c_b[3], lone, "{rule:?}");
            assert!((out.discarded - 0.7).abs() < 1e-15, "{rule:?}");
        }
    }

    #[test]
    fn across_the_inlet_plane_only_when_allowed() {
        let domain = Domain::new([0.0, 0.0], [6.0, 6.0], [true, false]);
        let mut base = Particles::default();
        base.push(ParticleKind::Biofilm, 0.1, 3.0);
        base.c_b[0] = 1.2;
        base.push(ParticleKind::Fluid, 5.9, 3.0);
        base.push(ParticleKind::Fluid, 0.8, 3.0);
        let mut cells = CellList::new(&domain);
        cells.build(&base.x, &base.y);
        for (across, taker) in [(true, 1), (false, 2)] {
            let mut p = base.clone();
            spread(&mut p, &cells, &domain, &[(0, 0)], SpreadingRule::Divide, true, across);
            assert_eq!(p.kind[taker], ParticleKind::Biofilm, "across = {across}");
            assert_eq!(p.kind[3 - taker], ParticleKind::Fluid, "across = {across}");
        }
    }
}
