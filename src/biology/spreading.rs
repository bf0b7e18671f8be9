//! Spreading of excess biomass (Sec. II.B): a biofilm particle above c_b = 1 keeps 1 and gives
//! the excess to its nearest fluid neighbour within r_c, which becomes biofilm.

use super::inoculation::convert_to_biofilm;
use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::particles::{ParticleKind, Particles};

/// Outcome of one spreading pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Spreading {
    /// Particles converted from fluid to biofilm.
    pub converted: usize,
    /// Biomass discarded because no fluid particle was within r_c (dimensionless).
    pub discarded: f64,
}

/// The particles that spread this step: every biofilm particle with c_b > 1, as (id, slot) in
/// order of id, into `givers` (whose contents are replaced).
pub fn givers(p: &Particles, givers: &mut Vec<(u32, usize)>) {
    givers.clear();
    givers.extend((0..p.len()).filter(|&s| p.kind[s] == ParticleKind::Biofilm && p.c_b[s] > 1.0).map(|s| (p.id[s], s)));
    givers.sort_unstable();
}

/// Spreading (Sec. II.B): every particle of `givers` (from [`givers`]), in order of id, keeps 1
/// and gives the excess to the nearest fluid particle within r_c (ties by id), which becomes
/// biofilm; with no fluid particle in range the excess is discarded and counted. `cells` must be
/// built for the current positions. Converted particles are not fluid any more for later events
/// of the pass.
pub fn spread(p: &mut Particles, cells: &CellList, domain: &Domain, givers: &[(u32, usize)], fixed: bool) -> Spreading {
    let mut out = Spreading::default();
    for &(_, s) in givers {
        let excess = p.c_b[s] - 1.0;
        p.c_b[s] = 1.0;
        let mut best: Option<(f64, u32, usize)> = None;
        for t in cells.neighbourhood(p.x[s], p.y[s]) {
            let t = t as usize;
            if p.kind[t] != ParticleKind::Fluid {
                continue;
            }
            let dx = domain.image_x(p.x[t] - p.x[s]);
            let dy = domain.image_y(p.y[t] - p.y[s]);
            let d2 = dx * dx + dy * dy;
            if d2 >= R_C * R_C {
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
                convert_to_biofilm(p, t, excess, fixed);
                out.converted += 1;
            }
            None => out.discarded += excess,
        }
    }
    out
}
