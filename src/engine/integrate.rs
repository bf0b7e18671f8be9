//! The modified velocity-Verlet integrator of Groot & Warren (J. Chem. Phys. 107, 4423, 1997),
//! used by the paper (Sec. II.B, ref. [30]):
//!
//! ```text
//! r(t+dt)  = r(t) + dt v(t) + dt^2/2 f(t)
//! v~(t+dt) = v(t) + lambda dt f(t)          predicted velocity, used by the dissipative force
//! f(t+dt)  = F[r(t+dt), v~(t+dt)]
//! v(t+dt)  = v(t) + dt/2 [f(t) + f(t+dt)]
//! ```
//!
//! with m = 1. Only mobile particles are integrated; immobile ones keep zero velocity.

use std::hint::select_unpredictable;

use multiversion::multiversion;

use crate::engine::state::{Core, Kind, KindSet};

/// First half of a step for the particles of `p`: moves the particles of the kinds that move
/// (`moves`), writes the predicted velocities v~ into `pred` [r_c / time] (slices of the chunk's
/// length) and leaves v(t) + dt/2 f(t) in the velocity arrays. `dt` [time], `lambda`
/// dimensionless.
#[multiversion(targets("x86_64+avx2"))]
pub fn predict<K: Kind>(p: Core<K>, pred: (&mut [f64], &mut [f64]), moves: KindSet, dt: f64, lambda: f64) {
    let (px, py) = pred;
    let n = p.len();
    assert!(px.len() == n && py.len() == n, "predicted velocities for another chunk");
    let (x, y, vx, vy) = (&mut p.x[..n], &mut p.y[..n], &mut p.vx[..n], &mut p.vy[..n]);
    let (fx, fy, kind) = (&p.fx[..n], &p.fy[..n], &p.kind[..n]);
    // Selects rather than a branch on the kind (which the compiler would otherwise restore),
    // so that the loop vectorises.
    for k in 0..n {
        let m = moves.contains(kind[k]);
        let (fx, fy) = (fx[k], fy[k]);
        x[k] = select_unpredictable(m, x[k] + (dt * vx[k] + 0.5 * dt * dt * fx), x[k]);
        y[k] = select_unpredictable(m, y[k] + (dt * vy[k] + 0.5 * dt * dt * fy), y[k]);
        px[k] = select_unpredictable(m, vx[k] + lambda * dt * fx, 0.0);
        py[k] = select_unpredictable(m, vy[k] + lambda * dt * fy, 0.0);
        vx[k] = select_unpredictable(m, vx[k] + 0.5 * dt * fx, vx[k]);
        vy[k] = select_unpredictable(m, vy[k] + 0.5 * dt * fy, vy[k]);
    }
}

/// Second half of a step: v(t+dt) = [v(t) + dt/2 f(t)] + dt/2 f(t+dt) for the particles of `p`
/// of the kinds that move (`moves`).
#[multiversion(targets("x86_64+avx2"))]
pub fn correct<K: Kind>(p: Core<K>, moves: KindSet, dt: f64) {
    let n = p.len();
    let (vx, vy) = (&mut p.vx[..n], &mut p.vy[..n]);
    let (fx, fy, kind) = (&p.fx[..n], &p.fy[..n], &p.kind[..n]);
    for k in 0..n {
        let m = moves.contains(kind[k]);
        vx[k] = select_unpredictable(m, vx[k] + 0.5 * dt * fx[k], vx[k]);
        vy[k] = select_unpredictable(m, vy[k] + 0.5 * dt * fy[k], vy[k]);
    }
}
