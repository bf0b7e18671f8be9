//! Boundaries: the periodic flow direction with its inlet, and the wall surfaces of the channel.
//!
//! The substratum is a layer of frozen `Wall` particles cut from an equilibrated fluid, so the
//! fluid sees a wall with its own density and structure (the approach of Mirheo and of Xu & Meakin,
//! J. Chem. Phys. 130, 234103, 2009). The soft DPD repulsion alone does not keep fluid out, so a
//! fluid particle that crosses a wall surface (y = 0 or y = width) is reflected back. The default
//! is bounce-back (both velocity components reversed), which gives no slip on average; specular
//! reflection (normal component only) is available and gives slip (see the `poiseuille` case).

use std::hint::select_unpredictable;

use multiversion::multiversion;

use crate::config::{InletRule, WallRule};
use crate::engine::fixed::to_fine;
use crate::model::dpd::Mobility;
use crate::particles::{Chunk, ParticleKind};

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
    /// Which crossings it resets.
    pub rule: InletRule,
}

/// One particle's velocity and predicted velocity [r_c / time].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Velocities {
    vx: f64,
    vy: f64,
    px: f64,
    py: f64,
}

/// Mirrors `y` into [0, width] when it lies outside and flips the velocities by `rule`; returns
/// the new y and velocities. Written as selects, for the vectorised loop of
/// [`apply_boundaries`].
#[inline(always)]
fn reflect(y: f64, v: Velocities, walls: &Walls) -> (f64, Velocities) {
    let (below, above) = (y < 0.0, y > walls.width);
    let reflects = below | above;
    let mirrored = if below { -y } else { 2.0 * walls.width - y };
    let y = select_unpredictable(reflects, mirrored.clamp(0.0, walls.width), y);
    let flip_x = reflects & (walls.rule == WallRule::BounceBack);
    let v = Velocities {
        vx: select_unpredictable(flip_x, -v.vx, v.vx),
        vy: select_unpredictable(reflects, -v.vy, v.vy),
        px: select_unpredictable(flip_x, -v.px, v.px),
        py: select_unpredictable(reflects, -v.py, v.py),
    };
    (y, v)
}

/// `x` wrapped into [0, `l`) once: x - l from x >= l, x + l from x < 0 (0 where that rounds up
/// to l). Written as selects.
#[inline(always)]
fn wrap(x: f64, l: f64) -> f64 {
    let raised = x + l;
    let raised = select_unpredictable(raised >= l, 0.0, raised);
    select_unpredictable(x >= l, x - l, select_unpredictable(x < 0.0, raised, x))
}

/// Applies the boundaries to every mobile particle of `p` after it moved: periodic wrap in x
/// (and in y for a periodic box of height `ly` starting at y = 0), wall reflection in a channel,
/// and the inlet: fluid that leaves through the outlet (x >= length) re-enters at x = 0 with the
/// inlet concentration (by the `net-lap` rule only once it has made up its backward crossings,
/// counted in `laps_behind`). `pred` are the chunk's predicted velocities [r_c / time]. Returns the
/// substrate added by the inlet (the sum of c_in - c_s over re-entering particles,
/// dimensionless) in the fine fixed point of [`crate::engine::fixed::to_fine`], whose sums over chunks
/// are exact.
#[allow(clippy::too_many_arguments)]
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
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
    let n = p.len();
    assert!(px.len() == n && py.len() == n, "predicted velocities for another chunk");
    let (x, y, vx, vy, kind) = (&mut p.x[..n], &mut p.y[..n], &mut p.vx[..n], &mut p.vy[..n], &p.kind[..n]);
    // The inlet first (a rare branch), before the positions wrap.
    let mut inflow = 0;
    if let Some(inlet) = inlet {
        let c_s = &mut p.c_s[..n];
        let mut reset = |k: usize, c_s: &mut [f64]| {
            inflow += to_fine(inlet.concentration - c_s[k]);
            c_s[k] = inlet.concentration;
        };
        match inlet.rule {
            InletRule::EveryCrossing => {
                for k in 0..n {
                    if x[k] >= lx && kind[k] == ParticleKind::Fluid {
                        reset(k, c_s);
                    }
                }
            }
            InletRule::NetLap => {
                let behind = &mut p.laps_behind[..n];
                for k in 0..n {
                    if kind[k] != ParticleKind::Fluid {
                        continue;
                    }
                    if x[k] < 0.0 {
                        behind[k] += 1.0;
                    } else if x[k] >= lx && behind[k] > 0.0 {
                        behind[k] -= 1.0;
                    } else if x[k] >= lx {
                        reset(k, c_s);
                    }
                }
            }
        }
    }
    // Then every mobile particle, in selects so that the loop vectorises.
    for k in 0..n {
        let moves = mobility.moves(kind[k]);
        x[k] = select_unpredictable(moves, wrap(x[k], lx), x[k]);
        match walls {
            Some(w) => {
                let v = Velocities { vx: vx[k], vy: vy[k], px: px[k], py: py[k] };
                let (y_new, v_new) = reflect(y[k], v, w);
                y[k] = select_unpredictable(moves, y_new, y[k]);
                let v = if moves { v_new } else { v };
                (vx[k], vy[k], px[k], py[k]) = (v.vx, v.vy, v.px, v.py);
            }
            None => y[k] = select_unpredictable(moves, wrap(y[k], ly), y[k]),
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
            let v = Velocities { vx: 1.0, vy: -2.0, px: 1.0, py: -2.0 };
            let (y, v) = reflect(-0.1, v, &walls);
            assert!((y - 0.1).abs() < 1e-15);
            assert_eq!(v, Velocities { vx: vx_after, vy: 2.0, px: vx_after, py: 2.0 });
            let (y_top, _) = reflect(20.3, v, &walls);
            assert!((y_top - 19.7).abs() < 1e-12);
            assert_eq!(reflect(5.0, v, &walls), (5.0, v), "inside: untouched");
        }
    }

    #[test]
    fn wrap_brings_positions_into_the_box_once() {
        assert_eq!(wrap(10.5, 10.0), 0.5);
        assert_eq!(wrap(-0.5, 10.0), 9.5);
        assert_eq!(wrap(3.0, 10.0), 3.0);
        // -1e-17 + 10 rounds to 10, outside [0, 10): it becomes 0.
        assert_eq!(wrap(-1e-17, 10.0), 0.0);
    }

    #[test]
    fn the_net_lap_inlet_resets_only_a_new_lap() {
        use crate::particles::Particles;
        let (lx, ly) = (10.0, 4.0);
        let run = |rule: InletRule, moves: &[f64]| {
            let mut p = Particles::default();
            p.push(ParticleKind::Fluid, 5.0, 2.0);
            let inlet = Inlet { concentration: 1.0, rule };
            let mut resets = 0;
            for &dx in moves {
                p.x[0] += dx;
                p.c_s[0] = 0.0;
                let (mut px, mut py) = (vec![0.0], vec![0.0]);
                let mut chunk = p.chunks(1).next().expect("one chunk");
                let inflow = apply_boundaries(
                    &mut chunk,
                    (&mut px, &mut py),
                    Mobility { biofilm_moves: false },
                    lx,
                    ly,
                    None,
                    Some(&inlet),
                );
                resets += usize::from(inflow > 0);
            }
            resets
        };
        // Back across the plane, forward again (thermal), then a full lap forward.
        let moves = [-5.5, 1.0, 10.0];
        assert_eq!(run(InletRule::EveryCrossing, &moves), 2);
        assert_eq!(run(InletRule::NetLap, &moves), 1);
    }
}
