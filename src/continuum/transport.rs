//! Substrate advection-diffusion-reaction, Eq. (10), finite volumes on the
//! cell centres of the grid, with the MAC face velocities of the flow.

use std::time::Instant;

use super::flow::{FlowField, face_weights};
use super::grid::{CellKind, Mask};
use super::linalg::{Assembler, LuCache, solve};
use super::params::ContinuumParams;

/// Monod consumption rate `k4 c_b c / (k2 + c)` of Eqs. (10) and (13),
/// substrate per time (dimensionless concentration / time).
pub fn monod_consumption(params: &ContinuumParams, cb: f64, c: f64) -> f64 {
    crate::biology::kinetics::monod_rate(c, cb, params.k2, params.k4)
}

/// Convergence record of a steady substrate solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubstrateReport {
    /// Nonlinear iterations (linear solves), Picard then Newton.
    pub iterations: usize,
    /// Final `|c_new - c_old|_inf / max(1, |c_new|_inf)`.
    pub relative_change: f64,
    /// Wall-clock time of the solve, seconds.
    pub seconds: f64,
}

/// Substrate mass balance of a steady state of Eq. (10), all rates per unit
/// depth (concentration x r_c^2 / time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubstrateBudget {
    /// Advective plus diffusive flux entering through the inlet x = 0.
    pub inflow: f64,
    /// Advective flux leaving through the outlet x = length.
    pub outflow: f64,
    /// Integral of the Monod consumption `k4 c_b c / (k2 + c)` over the domain.
    pub consumption: f64,
    /// `|inflow - outflow - consumption| / inflow`.
    pub relative_residual: f64,
}

/// Assembles `A c = b` for Eq. (10) without the reaction, plus the diagonal
/// `diag` (reaction or 1/dt terms) and right-hand side `extra`.
///
/// Per cell (finite volume divided by the cell area): advective face fluxes
/// with the face velocity of the MAC field and the face value from
/// `params.advection`, diffusive fluxes `D (c_N - c_P) / h`. Faces to wall
/// cells and the walls y = 0, width carry no flux. Inlet face x = 0:
/// advective flux `u c_in`, diffusive flux `D (c_in - c_P) / (dx / 2)`.
/// Outlet face x = length (velocity of the periodic face x = 0): advective
/// flux `u c_P`, no diffusive flux (zero gradient). Wall cells get `c = 0`.
/// The sparsity pattern depends only on the grid.
fn assemble(
    params: &ContinuumParams,
    mask: &Mask,
    flow: &FlowField,
    diag: &[f64],
    extra: &[f64],
) -> (Assembler, Vec<f64>) {
    let g = mask.grid;
    let (dx, dy, d) = (g.dx, g.dy, params.diffusivity);
    let c_in = params.inlet_concentration;
    let mut a = Assembler::new(g.cells());
    let mut b = vec![0.0; g.cells()];
    for j in 0..g.ny {
        for i in 0..g.nx {
            let r = g.cell(i, j);
            let mut nbs: Vec<(usize, f64, f64)> = Vec::with_capacity(4);
            if i + 1 < g.nx {
                nbs.push((g.cell(i + 1, j), flow.u[g.cell(i + 1, j)], dx));
            }
            if i > 0 {
                nbs.push((g.cell(i - 1, j), -flow.u[r], dx));
            }
            if j + 1 < g.ny {
                nbs.push((g.cell(i, j + 1), flow.v[(j + 1) * g.nx + i], dy));
            }
            if j > 0 {
                nbs.push((g.cell(i, j - 1), -flow.v[j * g.nx + i], dy));
            }
            if mask.kinds[r] == CellKind::Wall {
                a.add(r, 1.0);
                for &(k, _, _) in &nbs {
                    a.add(k, 0.0);
                }
                a.finish_row(r);
                continue;
            }
            a.add(r, diag[r]);
            b[r] = extra[r];
            for &(k, f, h) in &nbs {
                if mask.kinds[k] == CellKind::Wall {
                    a.add(k, 0.0);
                    continue;
                }
                let (wp, wn) = face_weights(params.advection, f, h, d);
                a.add(r, d / (h * h) + f * wp / h);
                a.add(k, -d / (h * h) + f * wn / h);
            }
            if i == 0 {
                let f = flow.u[r];
                a.add(r, 2.0 * d / (dx * dx));
                b[r] += 2.0 * d * c_in / (dx * dx) + f * c_in / dx;
            }
            if i + 1 == g.nx {
                a.add(r, flow.u[g.cell(0, j)] / dx);
            }
            a.finish_row(r);
        }
    }
    (a, b)
}

/// Steady Eq. (10) with an extra volumetric source `source` (concentration /
/// time per cell, `None` for zero), from `initial` (the inlet value where
/// `None`). Picard on the Monod term (rate `k4 c_b / (k2 + max(c, 0))`
/// lagged) until the relative change is below 1e-2, then Newton; stops when
/// `|dc|_inf / max(1, |c|_inf) < params.picard_tol`.
pub(crate) fn steady_with_source(
    params: &ContinuumParams,
    mask: &Mask,
    flow: &FlowField,
    cb: &[f64],
    source: Option<&[f64]>,
    initial: Option<&[f64]>,
) -> Result<(Vec<f64>, SubstrateReport), String> {
    params.validate()?;
    let start = Instant::now();
    let g = mask.grid;
    let n = g.cells();
    if cb.len() != n || source.is_some_and(|s| s.len() != n) || initial.is_some_and(|s| s.len() != n) {
        return Err(format!("substrate fields must have {n} cells"));
    }
    let mut c: Vec<f64> = match initial {
        Some(c0) => c0.to_vec(),
        None => vec![params.inlet_concentration; n],
    };
    let (k2, k4) = (params.k2, params.k4);
    let mut cache = LuCache::default();
    let mut newton = false;
    let mut change = f64::INFINITY;
    for it in 1..=params.max_iterations {
        let mut diag = vec![0.0; n];
        let mut extra: Vec<f64> = source.map_or_else(|| vec![0.0; n], <[f64]>::to_vec);
        for k in 0..n {
            if newton {
                let s = k2 + c[k];
                diag[k] = k4 * cb[k] * k2 / (s * s);
                extra[k] -= k4 * cb[k] * c[k] * c[k] / (s * s);
            } else {
                diag[k] = k4 * cb[k] / (k2 + c[k].max(0.0));
            }
        }
        let (asm, b) = assemble(params, mask, flow, &diag, &extra);
        let lu = cache.factor(&asm.build()?)?;
        let next = solve(&lu, &b);
        let scale = next.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
        change = next.iter().zip(&c).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs())) / scale;
        if !change.is_finite() {
            return Err(format!("substrate iteration {it} diverged"));
        }
        c = next;
        if newton && change < params.picard_tol {
            let report =
                SubstrateReport { iterations: it, relative_change: change, seconds: start.elapsed().as_secs_f64() };
            return Ok((c, report));
        }
        newton = newton || change < 1e-2;
    }
    Err(format!(
        "substrate iteration did not converge in {} iterations (relative change {change:.3e})",
        params.max_iterations
    ))
}

/// Steady substrate field of Eq. (10),
/// `v . grad c = D lap c - k4 c_b c / (k2 + c)` (dimensionless concentration,
/// indexed by cell), for the biomass density `cb` per cell (zero in fluid).
/// See [`steady_with_source`] for the iteration and stopping rule.
pub fn solve_substrate_steady(
    params: &ContinuumParams,
    mask: &Mask,
    flow: &FlowField,
    cb: &[f64],
    initial: Option<&[f64]>,
) -> Result<(Vec<f64>, SubstrateReport), String> {
    steady_with_source(params, mask, flow, cb, None, initial)
}

/// Transient integrator of Eq. (10) that keeps the symbolic LU factorisation
/// between steps (the pattern depends only on the grid).
#[derive(Default)]
pub struct SubstrateStepper {
    cache: LuCache,
}

impl SubstrateStepper {
    /// New integrator.
    pub fn new() -> Self {
        Self::default()
    }

    /// One backward-Euler step of length `dt` (time units) of Eq. (10):
    /// `(c' - c)/dt + v . grad c' = D lap c' - k4 c_b c' / (k2 + max(c, 0))`,
    /// the Monod term linearised about the old concentration `c` (keeps
    /// `c' >= 0` for an M-matrix operator). Returns the new concentration.
    pub fn step(
        &mut self,
        params: &ContinuumParams,
        mask: &Mask,
        flow: &FlowField,
        cb: &[f64],
        c: &[f64],
        dt: f64,
    ) -> Result<Vec<f64>, String> {
        let n = mask.grid.cells();
        if cb.len() != n || c.len() != n {
            return Err(format!("substrate fields must have {n} cells"));
        }
        let diag: Vec<f64> = (0..n).map(|k| 1.0 / dt + params.k4 * cb[k] / (params.k2 + c[k].max(0.0))).collect();
        let extra: Vec<f64> = c.iter().map(|x| x / dt).collect();
        let (asm, b) = assemble(params, mask, flow, &diag, &extra);
        let lu = self.cache.factor(&asm.build()?)?;
        Ok(solve(&lu, &b))
    }
}

/// Mass balance of Eq. (10) integrated over the domain: inflow at x = 0,
/// outflow at x = length and Monod consumption, with the same face fluxes as
/// the discretisation (per unit depth, concentration x r_c^2 / time).
pub fn substrate_budget(
    params: &ContinuumParams,
    mask: &Mask,
    flow: &FlowField,
    cb: &[f64],
    c: &[f64],
) -> SubstrateBudget {
    let g = mask.grid;
    let (dx, dy) = (g.dx, g.dy);
    let c_in = params.inlet_concentration;
    let mut inflow = 0.0;
    let mut outflow = 0.0;
    for j in 0..g.ny {
        let first = g.cell(0, j);
        if mask.kinds[first] != CellKind::Wall {
            let f = flow.u[first];
            inflow += (f * c_in + 2.0 * params.diffusivity * (c_in - c[first]) / dx) * dy;
        }
        let last = g.cell(g.nx - 1, j);
        if mask.kinds[last] != CellKind::Wall {
            outflow += flow.u[first] * c[last] * dy;
        }
    }
    let consumption: f64 = (0..g.cells())
        .filter(|&k| mask.kinds[k] != CellKind::Wall)
        .map(|k| monod_consumption(params, cb[k], c[k]) * dx * dy)
        .sum();
    SubstrateBudget {
        inflow,
        outflow,
        consumption,
        relative_residual: (inflow - outflow - consumption).abs() / inflow.abs(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuum::flow::solve_flow;
    use crate::continuum::grid::{Grid, semicircle_mound};

    #[test]
    fn backward_euler_relaxes_to_the_steady_state() {
        let params = ContinuumParams { nx: 40, ny: 16, ..ContinuumParams::default() };
        let grid = Grid::from_params(&params);
        let mask = semicircle_mound(grid, 4.0, 25.0);
        let cb: Vec<f64> = mask.kinds.iter().map(|&k| if k == CellKind::Biofilm { 1.0 } else { 0.0 }).collect();
        let (flow, _) = solve_flow(&params, &mask, None).unwrap();
        let (steady, _) = solve_substrate_steady(&params, &mask, &flow, &cb, None).unwrap();
        let mut stepper = SubstrateStepper::new();
        let mut c = vec![0.0; grid.cells()];
        for _ in 0..400 {
            c = stepper.step(&params, &mask, &flow, &cb, &c, 1.0).unwrap();
        }
        let err = c.iter().zip(&steady).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-9, "transient vs steady: {err}");
        let budget = substrate_budget(&params, &mask, &flow, &cb, &steady);
        assert!(budget.relative_residual < 1e-10, "{budget:?}");
        assert!(steady.iter().all(|&x| (0.0..=1.0 + 1e-12).contains(&x)));
    }
}
