//! Biomass: inoculation, growth and decay (Eq. 20), and spreading of excess biomass (Sec. II.B).

use crate::engine::cells::{CellList, Domain};
use crate::engine::rng::{Stream, setup_rng};
use crate::particles::{ParticleKind, Particles};
use rand::RngExt;

/// Eq. (20), dc_b/dt = c_b [c_s / (k2 + c_s) - k3], over one step with c_s held fixed: the exact
/// solution c_b exp(dt [c_s / (k2 + c_s) - k3]). All quantities dimensionless; dt [time].
#[inline]
pub fn grow(c_b: f64, c_s: f64, k2: f64, k3: f64, dt: f64) -> f64 {
    c_b * (dt * (c_s / (k2 + c_s) - k3)).exp()
}

/// The critical substrate concentration c_s^c = k2 k3 / (1 - k3) at which Eq. (20) neither grows
/// nor decays (Sec. II.A).
pub fn critical_concentration(k2: f64, k3: f64) -> f64 {
    k2 * k3 / (1.0 - k3)
}

/// Turns `count` fluid particles next to the lower wall into biofilm with biomass `c_b0`.
/// Sites: the wall is cut into `count` equal segments and one target point is drawn uniformly in
/// each (stream `Inoculation`); the fluid particle nearest to each target point (x_k, 0), ties by
/// id, becomes biofilm (`fixed`: at rest). Returns the ids inoculated, in the order chosen.
pub fn inoculate(p: &mut Particles, count: usize, c_b0: f64, domain: &Domain, seed: u64, fixed: bool) -> Vec<u32> {
    let mut rng = setup_rng(seed, Stream::Inoculation);
    let mut chosen = Vec::with_capacity(count);
    for k in 0..count {
        let target = (k as f64 + rng.random::<f64>()) * domain.lx / count as f64;
        let mut best: Option<(f64, u32, usize)> = None;
        for s in 0..p.len() {
            if p.kind[s] != ParticleKind::Fluid {
                continue;
            }
            let dx = domain.image_x(p.x[s] - target);
            let d2 = dx * dx + p.y[s] * p.y[s];
            let better = match best {
                None => true,
                Some((bd, bid, _)) => d2 < bd || (d2 == bd && p.id[s] < bid),
            };
            if better {
                best = Some((d2, p.id[s], s));
            }
        }
        if let Some((_, id, s)) = best {
            convert_to_biofilm(p, s, c_b0, fixed);
            chosen.push(id);
        }
    }
    chosen
}

/// Makes slot `s` a biofilm particle with biomass `c_b`; a `fixed` (non-deformable) biofilm
/// particle stops, a deformable one keeps its velocity and moves with the biofilm.
pub(crate) fn convert_to_biofilm(p: &mut Particles, s: usize, c_b: f64, fixed: bool) {
    p.kind[s] = ParticleKind::Biofilm;
    p.c_b[s] = c_b;
    if fixed {
        p.vx[s] = 0.0;
        p.vy[s] = 0.0;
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
            if d2 >= 1.0 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn growth_vanishes_at_the_critical_concentration() {
        let (k2, k3) = (0.0875, 0.09);
        let c = critical_concentration(k2, k3);
        assert_relative_eq!(c / (k2 + c), k3, max_relative = 1e-14);
        assert!(grow(0.5, c * 1.01, k2, k3, 1.0) > 0.5);
        assert!(grow(0.5, c * 0.99, k2, k3, 1.0) < 0.5);
    }
}
