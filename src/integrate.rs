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

use multiversion::multiversion;

use crate::forces::Mobility;
use crate::state::Chunk;

/// First half of a step for the particles of `p`: moves mobile particles, writes the predicted
/// velocities v~ into `pred` [r_c / time] (slices of the chunk's length) and leaves
/// v(t) + dt/2 f(t) in the velocity arrays. `dt` [time], `lambda` dimensionless.
#[multiversion(targets("x86_64+avx2"))]
pub fn predict(p: &mut Chunk, pred: (&mut [f64], &mut [f64]), mobility: Mobility, dt: f64, lambda: f64) {
    let (px, py) = pred;
    assert!(px.len() == p.len() && py.len() == p.len(), "predicted velocities for another chunk");
    for k in 0..p.len() {
        if !mobility.moves(p.kind[k]) {
            px[k] = 0.0;
            py[k] = 0.0;
            continue;
        }
        let (fx, fy) = (p.fx[k], p.fy[k]);
        p.x[k] += dt * p.vx[k] + 0.5 * dt * dt * fx;
        p.y[k] += dt * p.vy[k] + 0.5 * dt * dt * fy;
        px[k] = p.vx[k] + lambda * dt * fx;
        py[k] = p.vy[k] + lambda * dt * fy;
        p.vx[k] += 0.5 * dt * fx;
        p.vy[k] += 0.5 * dt * fy;
    }
}

/// Second half of a step: v(t+dt) = [v(t) + dt/2 f(t)] + dt/2 f(t+dt) for the mobile particles
/// of `p`.
#[multiversion(targets("x86_64+avx2"))]
pub fn correct(p: &mut Chunk, mobility: Mobility, dt: f64) {
    for k in 0..p.len() {
        if mobility.moves(p.kind[k]) {
            p.vx[k] += 0.5 * dt * p.fx[k];
            p.vy[k] += 0.5 * dt * p.fy[k];
        }
    }
}
