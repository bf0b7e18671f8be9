//! Binned field output in the project's field-CSV format.

use std::path::Path;

use super::flow::FlowField;
use super::grid::{CellKind, Mask};

/// One bin of the field CSV (`count` and `density` are 0 for the continuum: no particles).
pub use crate::analysis::fields::Bin as BinRow;
/// Header of the field CSV, shared with the particle code.
pub use crate::analysis::fields::HEADER as FIELD_CSV_HEADER;

/// Output bins: `nx x ny` equal rectangles over `[x_lo, x_hi] x [y_lo, y_hi]`
/// (r_c); x must lie within `[0, length]`, y may extend into the walls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BinGrid {
    /// Bins along x.
    pub nx: usize,
    /// Bins along y.
    pub ny: usize,
    /// Left edge, r_c.
    pub x_lo: f64,
    /// Right edge, r_c.
    pub x_hi: f64,
    /// Bottom edge, r_c.
    pub y_lo: f64,
    /// Top edge, r_c.
    pub y_hi: f64,
}

fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Averages the cell fields over each bin, weighting every cell by its
/// overlap area with the bin; `c` and `cb` are per cell.
pub fn bin_fields(bins: &BinGrid, mask: &Mask, flow: &FlowField, c: &[f64], cb: &[f64]) -> Result<Vec<BinRow>, String> {
    let g = mask.grid;
    let ordered = bins.x_hi > bins.x_lo && bins.y_hi > bins.y_lo;
    if bins.nx == 0 || bins.ny == 0 || !ordered {
        return Err(format!("bin grid {bins:?}: needs nx, ny >= 1 and hi > lo"));
    }
    if bins.x_lo < 0.0 || bins.x_hi > g.length * (1.0 + 1e-12) {
        return Err(format!("bin x range [{}, {}]: must lie within [0, {}]", bins.x_lo, bins.x_hi, g.length));
    }
    if c.len() != g.cells() || cb.len() != g.cells() {
        return Err(format!("c and cb must have {} cells", g.cells()));
    }
    let bw = (bins.x_hi - bins.x_lo) / bins.nx as f64;
    let bh = (bins.y_hi - bins.y_lo) / bins.ny as f64;
    let mut rows = Vec::with_capacity(bins.nx * bins.ny);
    for iy in 0..bins.ny {
        let (y0, y1) = (bins.y_lo + iy as f64 * bh, bins.y_lo + (iy + 1) as f64 * bh);
        for ix in 0..bins.nx {
            let (x0, x1) = (bins.x_lo + ix as f64 * bw, bins.x_lo + (ix + 1) as f64 * bw);
            let area = bw * bh;
            let inside = overlap(y0, y1, 0.0, g.width) * bw;
            let (mut af, mut ab, mut aw) = (0.0, 0.0, area - inside);
            let (mut svx, mut svy, mut sc, mut scb) = (0.0, 0.0, 0.0, 0.0);
            let i0 = ((x0 / g.dx).floor().max(0.0) as usize).min(g.nx - 1);
            let i1 = ((x1 / g.dx).ceil() as usize).min(g.nx);
            let j0 = ((y0.max(0.0) / g.dy).floor() as usize).min(g.ny);
            let j1 = ((y1.min(g.width) / g.dy).ceil().max(0.0) as usize).min(g.ny);
            for j in j0..j1 {
                for i in i0..i1 {
                    let a = overlap(x0, x1, i as f64 * g.dx, (i + 1) as f64 * g.dx)
                        * overlap(y0, y1, j as f64 * g.dy, (j + 1) as f64 * g.dy);
                    if a <= 0.0 {
                        continue;
                    }
                    let k = g.cell(i, j);
                    match mask.kinds[k] {
                        CellKind::Wall => aw += a,
                        kind => {
                            if kind == CellKind::Fluid {
                                af += a;
                                let (vx, vy) = flow.cell_velocity(i, j);
                                svx += a * vx;
                                svy += a * vy;
                            } else {
                                ab += a;
                            }
                            sc += a * c[k];
                            scb += a * cb[k];
                        }
                    }
                }
            }
            let wet = af + ab;
            rows.push(BinRow {
                ix,
                iy,
                x: 0.5 * (x0 + x1),
                y: 0.5 * (y0 + y1),
                count: 0.0,
                density: 0.0,
                vx: svx / area,
                vy: svy / area,
                c_s: if wet > 0.0 { sc / wet } else { 0.0 },
                c_b: scb / area,
                frac_fluid: af / area,
                frac_biofilm: ab / area,
                frac_wall: aw / area,
            });
        }
    }
    Ok(rows)
}

/// Writes the binned fields (see [`bin_fields`]) as CSV with header
/// [`FIELD_CSV_HEADER`]; `count` and `density` are 0 (no particles). The
/// file is written atomically (temporary file, then rename).
pub fn write_field_csv(
    path: &Path,
    bins: &BinGrid,
    mask: &Mask,
    flow: &FlowField,
    c: &[f64],
    cb: &[f64],
) -> Result<(), String> {
    let rows = bin_fields(bins, mask, flow, c, cb)?;
    crate::io::output::write_atomic(path, crate::analysis::fields::bins_csv(&rows).as_bytes())
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuum::flow::solve_flow;
    use crate::continuum::grid::{Grid, semicircle_mound};
    use crate::continuum::params::ContinuumParams;

    #[test]
    fn bins_cover_walls_and_csv_is_written() {
        let params = ContinuumParams { nx: 60, ny: 24, ..ContinuumParams::default() };
        let grid = Grid::from_params(&params);
        let mask = semicircle_mound(grid, 4.0, 25.0);
        let (flow, _) = solve_flow(&params, &mask, None).unwrap();
        let c = vec![0.5; grid.cells()];
        let cb: Vec<f64> = mask.kinds.iter().map(|&k| if k == CellKind::Biofilm { 1.0 } else { 0.0 }).collect();
        let bins = BinGrid { nx: 60, ny: 30, x_lo: 0.0, x_hi: 50.0, y_lo: -2.5, y_hi: 22.5 };
        let rows = bin_fields(&bins, &mask, &flow, &c, &cb).unwrap();
        assert_eq!(rows.len(), 1800);
        for r in &rows {
            let total = r.frac_fluid + r.frac_biofilm + r.frac_wall;
            assert!((total - 1.0).abs() < 1e-12);
            if r.y < 0.0 || r.y > 20.0 {
                assert_eq!((r.frac_wall, r.vx, r.vy, r.c_s), (1.0, 0.0, 0.0, 0.0));
            }
        }
        let biofilm: f64 = rows.iter().map(|r| r.frac_biofilm).sum::<f64>() * (50.0 / 60.0) * (25.0 / 30.0);
        let cells = mask.count(CellKind::Biofilm) as f64 * grid.dx * grid.dy;
        assert!((biofilm - cells).abs() < 1e-9);
        let dir = std::env::temp_dir().join(format!("continuum-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("field.csv");
        write_field_csv(&path, &bins, &mask, &flow, &c, &cb).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().next(), Some(FIELD_CSV_HEADER));
        assert_eq!(text.lines().count(), 1801);
        assert!(!text.contains("NaN"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
