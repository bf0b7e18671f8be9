//! Biomass growth and decay, Eq. (13), the cellular-automaton spreading rule
//! and the coupled growth driver.

use std::time::Instant;

use super::flow::{FlowField, solve_flow};
use super::grid::{CellKind, Mask};
use super::params::ContinuumParams;
use super::transport::{SubstrateStepper, solve_substrate_steady};

/// Advances Eq. (13), `dc_b/dt = c_b (c/(k2 + c) - k3)` (1/time), over `dt`
/// (time units) in every biofilm cell with the substrate `c` frozen, by the
/// exact solution `c_b <- c_b exp(dt (c/(k2 + c) - k3))` (`c` clipped at 0).
pub fn grow_biomass(params: &ContinuumParams, mask: &Mask, c: &[f64], cb: &mut [f64], dt: f64) {
    for (k, b) in cb.iter_mut().enumerate() {
        if mask.kinds[k] == CellKind::Biofilm {
            *b = crate::biology::kinetics::grow(*b, c[k].max(0.0), params.k2, params.k3, dt);
        }
    }
}

/// Outcome of one application of [`spread_biomass`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpreadStats {
    /// Fluid cells converted to biofilm.
    pub new_cells: usize,
    /// Biomass moved into the converted cells (normalised density x cells).
    pub moved: f64,
    /// Excess biomass discarded because no fluid cell lay within r_c.
    pub discarded: f64,
}

/// Search radius of the spreading rule, r_c: the DPD rule hands the excess to
/// the nearest fluid particle within one cut-off (Sec. II.B).
pub const SPREAD_RADIUS: f64 = 1.0;

/// Offsets `(di, dj)` of the cells whose centre lies within
/// `max(SPREAD_RADIUS, dx, dy)` of a cell centre (the cell itself excluded;
/// on grids coarser than r_c the 4-neighbours stay in range), grouped by
/// distance: each group holds the offsets of one distance, the groups in
/// increasing distance. Distances that agree to 1e-9 r_c form one group.
fn spread_offsets(dx: f64, dy: f64) -> Vec<Vec<(isize, isize)>> {
    let r = SPREAD_RADIUS.max(dx).max(dy);
    let r2 = r * r * (1.0 + 1e-12);
    let (mi, mj) = ((r * (1.0 + 1e-12) / dx).floor() as isize, (r * (1.0 + 1e-12) / dy).floor() as isize);
    let mut all = Vec::new();
    for dj in -mj..=mj {
        for di in -mi..=mi {
            let d = ((di as f64 * dx).powi(2) + (dj as f64 * dy).powi(2)).sqrt();
            if (di, dj) != (0, 0) && d * d <= r2 {
                all.push((d, di, dj));
            }
        }
    }
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut groups: Vec<(f64, Vec<(isize, isize)>)> = Vec::new();
    for (d, di, dj) in all {
        match groups.last_mut() {
            Some((d0, g)) if d - *d0 <= 1e-9 => g.push((di, dj)),
            _ => groups.push((d, vec![(di, dj)])),
        }
    }
    groups.into_iter().map(|g| g.1).collect()
}

/// Biomass spreading (Sec. II.B of the paper, in the spirit of the DPD rule
/// of `crate::biology::spreading::spread`): every biofilm cell with `c_b > 1` keeps
/// `c_b = 1` and hands the excess `c_b - 1` to the nearest fluid cell whose
/// centre lies within [`SPREAD_RADIUS`] = r_c of its own centre (within one
/// cell spacing on grids coarser than r_c, so that the 4-neighbours are
/// always in range; distance periodic in x; no cells beyond the walls
/// y = 0, width), which becomes
/// biofilm with `c_b` = excess. Among fluid cells at the same (nearest)
/// distance the one with the highest substrate `c` wins, then the lowest
/// cell index. Without a fluid cell in range the excess is discarded and
/// counted. Cells are visited in increasing index order, in repeated passes
/// until no cell exceeds 1, so the result is deterministic and an excess
/// above 1 cascades further.
pub fn spread_biomass(mask: &mut Mask, c: &[f64], cb: &mut [f64]) -> SpreadStats {
    let g = mask.grid;
    let groups = spread_offsets(g.dx, g.dy);
    let (nx, ny) = (g.nx as isize, g.ny as isize);
    let mut stats = SpreadStats::default();
    let mut again = true;
    while again {
        again = false;
        for k in 0..g.cells() {
            if mask.kinds[k] != CellKind::Biofilm || cb[k] <= 1.0 {
                continue;
            }
            let excess = cb[k] - 1.0;
            cb[k] = 1.0;
            let (i, j) = ((k % g.nx) as isize, (k / g.nx) as isize);
            let mut target: Option<usize> = None;
            for group in &groups {
                for &(di, dj) in group {
                    let jj = j + dj;
                    if jj < 0 || jj >= ny {
                        continue;
                    }
                    let n = g.cell((i + di).rem_euclid(nx) as usize, jj as usize);
                    if mask.kinds[n] != CellKind::Fluid {
                        continue;
                    }
                    target = match target {
                        Some(b) if c[b] > c[n] || (c[b] == c[n] && b < n) => Some(b),
                        _ => Some(n),
                    };
                }
                if target.is_some() {
                    break;
                }
            }
            match target {
                Some(n) => {
                    mask.kinds[n] = CellKind::Biofilm;
                    cb[n] = excess;
                    stats.new_cells += 1;
                    stats.moved += excess;
                    again = again || excess > 1.0;
                }
                None => stats.discarded += excess,
            }
        }
    }
    stats
}

/// State of a growth run at one requested time.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time, time units.
    pub time: f64,
    /// Phase mask.
    pub mask: Mask,
    /// Biomass density per cell (normalised by C_bm).
    pub cb: Vec<f64>,
    /// Substrate concentration per cell (normalised by C_sm).
    pub c: Vec<f64>,
    /// Current flow (recomputed after mask changes, at most once per
    /// `flow_update_interval`).
    pub flow: FlowField,
    /// Biomass discarded by the spreading rule up to this time.
    pub discarded_biomass: f64,
}

/// Result of [`grow`].
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthRun {
    /// Snapshots at the requested times, in increasing time.
    pub snapshots: Vec<Snapshot>,
    /// Time steps taken.
    pub steps: usize,
    /// Steady flow solves performed, the initial one included.
    pub flow_solves: usize,
    /// Wall-clock time, seconds.
    pub seconds: f64,
}

/// Couples Eqs. (10)-(13) from `t = 0` to `t_end` (time units): the initial
/// flow and substrate are the steady solutions for `mask` and `cb0`
/// (biomass density per cell, zero outside biofilm cells). Each step of
/// length `params.dt` (shortened to land on the snapshot times) does one
/// backward-Euler substrate step, the exact biomass update of Eq. (13) and
/// the spreading rule; when the mask has changed and at least
/// `flow_update_interval` (time units) have passed since the last flow solve,
/// the steady flow is recomputed (from the previous flow as initial guess).
/// Returns a snapshot at every time of `snapshot_times` (each in
/// `[0, t_end]`).
pub fn grow(
    params: &ContinuumParams,
    mask: &Mask,
    cb0: &[f64],
    t_end: f64,
    flow_update_interval: f64,
    snapshot_times: &[f64],
) -> Result<GrowthRun, String> {
    params.validate()?;
    let start = Instant::now();
    let n = mask.grid.cells();
    if cb0.len() != n {
        return Err(format!("cb0 has {} cells, expected {n}", cb0.len()));
    }
    if let Some(k) = (0..n).find(|&k| cb0[k] != 0.0 && mask.kinds[k] != CellKind::Biofilm) {
        return Err(format!("cb0[{k}] = {}: must be 0 outside biofilm cells", cb0[k]));
    }
    if !(t_end.is_finite() && t_end >= 0.0) {
        return Err(format!("t_end = {t_end}: must be finite and >= 0"));
    }
    let mut times = snapshot_times.to_vec();
    times.sort_by(f64::total_cmp);
    if let Some(t) = times.iter().find(|t| !(0.0..=t_end).contains(*t)) {
        return Err(format!("snapshot time {t}: must be in [0, {t_end}]"));
    }
    let mut mask = mask.clone();
    let mut cb = cb0.to_vec();
    let (mut flow, _) = solve_flow(params, &mask, None)?;
    let (mut c, _) = solve_substrate_steady(params, &mask, &flow, &cb, None)?;
    let mut stepper = SubstrateStepper::new();
    let mut run = GrowthRun { snapshots: Vec::with_capacity(times.len()), steps: 0, flow_solves: 1, seconds: 0.0 };
    let (mut t, mut t_flow, mut dirty, mut discarded) = (0.0, 0.0, false, 0.0);
    let mut next = 0;
    loop {
        while next < times.len() && times[next] <= t + 1e-9 * params.dt {
            run.snapshots.push(Snapshot {
                time: t,
                mask: mask.clone(),
                cb: cb.clone(),
                c: c.clone(),
                flow: flow.clone(),
                discarded_biomass: discarded,
            });
            next += 1;
        }
        if t >= t_end - 1e-9 * params.dt {
            break;
        }
        let target = times.get(next).copied().unwrap_or(t_end).min(t_end);
        let h = params.dt.min(target - t);
        c = stepper.step(params, &mask, &flow, &cb, &c, h)?;
        grow_biomass(params, &mask, &c, &mut cb, h);
        let stats = spread_biomass(&mut mask, &c, &mut cb);
        discarded += stats.discarded;
        dirty = dirty || stats.new_cells > 0;
        t = if target - t <= params.dt { target } else { t + h };
        run.steps += 1;
        if dirty && t - t_flow >= flow_update_interval {
            flow = solve_flow(params, &mask, Some(&flow))?.0;
            run.flow_solves += 1;
            t_flow = t;
            dirty = false;
        }
    }
    run.seconds = start.elapsed().as_secs_f64();
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuum::grid::Grid;

    #[test]
    fn spreading_picks_richest_neighbour_then_lowest_index() {
        let grid = Grid::new(5, 4, 5.0, 4.0);
        let mut mask = Mask::fluid(grid);
        let k = grid.cell(2, 1);
        mask.kinds[k] = CellKind::Biofilm;
        let mut cb = vec![0.0; grid.cells()];
        cb[k] = 1.25;
        let mut c = vec![0.5; grid.cells()];
        c[grid.cell(2, 2)] = 0.9;
        let stats = spread_biomass(&mut mask, &c, &mut cb);
        assert_eq!(stats.new_cells, 1);
        assert_eq!(mask.at(2, 2), CellKind::Biofilm);
        assert_eq!((cb[k], cb[grid.cell(2, 2)]), (1.0, 0.25));
        cb[k] = 1.5;
        let c = vec![0.5; grid.cells()];
        spread_biomass(&mut mask, &c, &mut cb);
        assert_eq!(mask.at(2, 0), CellKind::Biofilm, "tie goes to the lowest index");
        assert_eq!(cb[grid.cell(2, 0)], 0.5);
    }

    #[test]
    fn spreading_cascades_and_discards_when_enclosed() {
        let grid = Grid::new(3, 2, 3.0, 2.0);
        let mut mask = Mask { grid, kinds: vec![CellKind::Biofilm; grid.cells()] };
        let mut cb = vec![1.0; grid.cells()];
        cb[0] = 1.75;
        let stats = spread_biomass(&mut mask, &vec![1.0; grid.cells()], &mut cb);
        assert_eq!(stats.discarded, 0.75);
        let grid = Grid::new(8, 2, 8.0, 2.0);
        let mut mask = Mask::fluid(grid);
        mask.kinds[0] = CellKind::Biofilm;
        let mut cb = vec![0.0; grid.cells()];
        cb[0] = 3.5;
        let stats = spread_biomass(&mut mask, &vec![1.0; grid.cells()], &mut cb);
        assert_eq!(stats.new_cells, 3);
        assert_eq!(stats.discarded, 0.0);
        let total: f64 = cb.iter().sum();
        assert!((total - 3.5).abs() < 1e-12);
    }

    #[test]
    fn spreading_reaches_one_cut_off_on_a_fine_grid() {
        // Cells of 5/12 r_c: the 4- and 8-neighbours are biofilm, the nearest
        // fluid cells are the four at 2 cells (0.83 r_c); the richest wins.
        let grid = Grid::new(12, 12, 5.0, 5.0);
        let centre = grid.cell(6, 6);
        let around = |r: f64| {
            let mut mask = Mask::fluid(grid);
            for j in 0..12 {
                for i in 0..12 {
                    let (x, y) = grid.centre(i, j);
                    let (x0, y0) = grid.centre(6, 6);
                    if (x - x0).hypot(y - y0) < r {
                        mask.kinds[grid.cell(i, j)] = CellKind::Biofilm;
                    }
                }
            }
            mask
        };
        let mut mask = around(0.6);
        let mut cb = vec![0.0; grid.cells()];
        cb[centre] = 1.3;
        let mut c = vec![0.5; grid.cells()];
        c[grid.cell(6, 8)] = 0.7;
        c[grid.cell(7, 8)] = 0.9; // farther (0.93 r_c): not chosen
        let stats = spread_biomass(&mut mask, &c, &mut cb);
        assert_eq!((stats.new_cells, stats.discarded), (1, 0.0));
        assert_eq!(mask.at(6, 8), CellKind::Biofilm);
        // Everything within r_c is biofilm: the excess is discarded.
        let mut mask = around(1.0 + 1e-9);
        cb[centre] = 1.3;
        let stats = spread_biomass(&mut mask, &c, &mut cb);
        assert_eq!(stats.new_cells, 0);
        assert!((stats.discarded - 0.3).abs() < 1e-12);
    }

    #[test]
    fn short_growth_run_grows_biomass_and_snapshots() {
        let params = ContinuumParams { nx: 30, ny: 12, dt: 0.1, ..ContinuumParams::default() };
        let grid = Grid::from_params(&params);
        let mut mask = Mask::fluid(grid);
        let mut cb0 = vec![0.0; grid.cells()];
        for i in 8..12 {
            mask.kinds[grid.cell(i, 0)] = CellKind::Biofilm;
            cb0[grid.cell(i, 0)] = 0.9;
        }
        let run = grow(&params, &mask, &cb0, 3.0, 0.5, &[0.0, 1.25, 3.0]).unwrap();
        let times: Vec<f64> = run.snapshots.iter().map(|s| s.time).collect();
        assert_eq!(times, vec![0.0, 1.25, 3.0]);
        let mass = |s: &Snapshot| s.cb.iter().sum::<f64>();
        let (first, last) = (&run.snapshots[0], &run.snapshots[2]);
        assert!(mass(last) > mass(first));
        assert!(last.mask.count(CellKind::Biofilm) > 4);
        assert!(run.flow_solves >= 2);
        assert!(last.c.iter().all(|&c| (0.0..=1.0 + 1e-12).contains(&c)));
        assert!(last.cb.iter().all(|&b| b <= 1.0));
    }
}
