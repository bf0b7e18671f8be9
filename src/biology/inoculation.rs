//! Inoculation (Sec. III.A): the first biofilm particles, next to the lower wall.

use crate::engine::domain::Domain;
use crate::engine::rng::{Stream, setup_rng};
use crate::particles::{ParticleKind, Particles};
use rand::RngExt;

/// Turns `count` fluid particles next to the lower wall into biofilm with biomass `c_b0`.
/// Sites: the wall is cut into `count` equal segments and one target point is drawn uniformly in
/// each (stream `Inoculation`); the fluid particle nearest to each target point (x_k, 0), ties by
/// id, becomes biofilm (`fixed`: at rest). Returns the ids inoculated, in the order chosen.
pub fn inoculate(p: &mut Particles, count: usize, c_b0: f64, domain: &Domain, seed: u64, fixed: bool) -> Vec<u32> {
    let mut rng = setup_rng(seed, Stream::Inoculation);
    let mut chosen = Vec::with_capacity(count);
    for k in 0..count {
        let target = (k as f64 + rng.random::<f64>()) * domain.length[0] / count as f64;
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
