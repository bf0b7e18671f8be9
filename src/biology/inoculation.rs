//! Inoculation (Sec. III.A): the first biofilm particles, next to the lower wall.

use crate::config::InoculationRule;
use crate::engine::domain::Domain;
use crate::engine::rng::{Stream, setup_rng};
use crate::particles::{ParticleKind, Particles};
use rand::RngExt;

/// Where the sites lie: the wall between `buffer` and L - `buffer` [r_c] (x = 0 is the inlet
/// plane), cut into equal segments with a site drawn in each, or every site uniform over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sites {
    /// The rule.
    pub rule: InoculationRule,
    /// Length kept free on each side of the inlet plane [r_c].
    pub buffer: f64,
}

/// Turns `count` fluid particles next to the lower wall into biofilm with biomass `c_b0`.
/// Sites: target points (x_k, 0) drawn by `sites` (stream `Inoculation`); the fluid particle
/// nearest to each, ties by id, becomes biofilm (`fixed`: at rest). Returns the ids inoculated,
/// in the order chosen.
pub fn inoculate(
    p: &mut Particles,
    count: usize,
    c_b0: f64,
    domain: &Domain,
    seed: u64,
    fixed: bool,
    sites: Sites,
) -> Vec<u32> {
    let mut rng = setup_rng(seed, Stream::Inoculation);
    let mut chosen = Vec::with_capacity(count);
    let span = domain.length[0] - 2.0 * sites.buffer;
    for k in 0..count {
        let target = match sites.rule {
            InoculationRule::Segments => sites.buffer + (k as f64 + rng.random::<f64>()) * span / count as f64,
            InoculationRule::Uniform => sites.buffer + rng.random::<f64>() * span,
        };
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
pub fn convert_to_biofilm(p: &mut Particles, s: usize, c_b: f64, fixed: bool) {
    p.kind[s] = ParticleKind::Biofilm;
    p.c_b[s] = c_b;
    if fixed {
        p.vx[s] = 0.0;
        p.vy[s] = 0.0;
    }
}
