//! Boundaries: the periodic flow direction with its inlet, and the wall surfaces of the channel.
//!
//! The substratum is a layer of frozen `Wall` particles cut from an equilibrated fluid, so the
//! fluid sees a wall with its own density and structure (the approach of Mirheo and of Xu & Meakin,
//! J. Chem. Phys. 130, 234103, 2009). The soft DPD repulsion alone does not keep fluid out, so a
//! fluid particle that crosses a wall surface (y = 0 or y = width) is reflected back. The default
//! is bounce-back (both velocity components reversed), which gives no slip on average; specular
//! reflection (normal component only) is available and gives slip (see the `poiseuille` case).

use multiversion::multiversion;

use crate::config::WallRule;
use crate::fixed::to_fine;
use crate::forces::Mobility;
use crate::state::{Chunk, ParticleKind};

/// Where the channel's wall surfaces are, or none for a periodic box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walls {
    /// Upper wall surface y = width [r_c]; the lower one is y = 0.
    pub width: f64,
    /// Reflection rule.
    pub rule: WallRule,
}

/// Substrate given to fluid that re-enters through the inlet (x = 0), or none without substrate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inlet {
    /// Inlet concentration c_s (dimensionless).
    pub concentration: f64,
}

/// Mirrors `y` into [0, width] and flips velocities by `rule`; returns whether it reflected.
#[inline]
fn reflect(y: &mut f64, v: (&mut f64, &mut f64), pv: (&mut f64, &mut f64), walls: &Walls) -> bool {
    let mirrored = if *y < 0.0 {
        -*y
    } else if *y > walls.width {
        2.0 * walls.width - *y
    } else {
        return false;
    };
    *y = mirrored.clamp(0.0, walls.width);
    *v.1 = -*v.1;
    *pv.1 = -*pv.1;
    if walls.rule == WallRule::BounceBack {
        *v.0 = -*v.0;
        *pv.0 = -*pv.0;
    }
    true
}

/// Applies the boundaries to every mobile particle of `p` after it moved: periodic wrap in x
/// (and in y for a periodic box of height `ly` starting at y = 0), wall reflection in a channel,
/// and the inlet: fluid that leaves through the outlet (x >= length) re-enters at x = 0 with the
/// inlet concentration. `pred` are the chunk's predicted velocities [r_c / time]. Returns the
/// substrate added by the inlet (the sum of c_in - c_s over re-entering particles,
/// dimensionless) in the fine fixed point of [`crate::fixed::to_fine`], whose sums over chunks
/// are exact.
#[allow(clippy::too_many_arguments)]
#[multiversion(targets("x86_64+avx2"))]
pub fn apply_boundaries(
    p: &mut Chunk,
    pred: (&mut [f64], &mut [f64]),
    mobility: Mobility,
    lx: f64,
    ly: f64,
    walls: Option<&Walls>,
    inlet: Option<&Inlet>,
) -> i128 {
    let (px, py) = pred;
    assert!(px.len() == p.len() && py.len() == p.len(), "predicted velocities for another chunk");
    let mut inflow = 0;
    for k in 0..p.len() {
        if !mobility.moves(p.kind[k]) {
            continue;
        }
        if p.x[k] >= lx {
            p.x[k] -= lx;
            if let Some(inlet) = inlet
                && p.kind[k] == ParticleKind::Fluid
            {
                inflow += to_fine(inlet.concentration - p.c_s[k]);
                p.c_s[k] = inlet.concentration;
            }
        } else if p.x[k] < 0.0 {
            p.x[k] += lx;
            if p.x[k] >= lx {
                p.x[k] = 0.0;
            }
        }
        match walls {
            Some(w) => {
                reflect(&mut p.y[k], (&mut p.vx[k], &mut p.vy[k]), (&mut px[k], &mut py[k]), w);
            }
            None => {
                if p.y[k] >= ly {
                    p.y[k] -= ly;
                } else if p.y[k] < 0.0 {
                    p.y[k] += ly;
                    if p.y[k] >= ly {
                        p.y[k] = 0.0;
                    }
                }
            }
        }
    }
    inflow
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounce_back_reverses_both_components_specular_only_the_normal() {
        for (rule, vx_after) in [(WallRule::BounceBack, -1.0), (WallRule::Specular, 1.0)] {
            let walls = Walls { width: 20.0, rule };
            let (mut y, mut vx, mut vy, mut px, mut py) = (-0.1, 1.0, -2.0, 1.0, -2.0);
            assert!(reflect(&mut y, (&mut vx, &mut vy), (&mut px, &mut py), &walls));
            assert!((y - 0.1).abs() < 1e-15);
            assert_eq!((vx, vy, px, py), (vx_after, 2.0, vx_after, 2.0));
            let mut y_top = 20.3;
            reflect(&mut y_top, (&mut vx, &mut vy), (&mut px, &mut py), &walls);
            assert!((y_top - 19.7).abs() < 1e-12);
        }
    }
}
