//! Morphology of the biofilm at one output: size, shape, roughness, live layer and the substrate
//! boundary layer, the quantities with which the paper describes Figs. 2-6.
//!
//! Columns: the box is cut into unit-wide columns along x; the biofilm height h(x) of a column is
//! the largest y of its biofilm particles plus half the mean spacing 1/(2 sqrt(rho)) (the particle's
//! own extent), 0 where it has none. Definitions (lengths in r_c):
//! - area: biofilm particles / rho (each particle stands for 1/rho of area);
//! - compactness: area / sum_x h(x) dx, the filled fraction of the region under the height
//!   profile (1 for a compact film, small for sprawling fingers). The convex-hull ratio is not used
//!   because the biofilm wraps around the periodic x boundary;
//! - roughness: standard deviation of h(x) over its mean (Picioreanu et al. 1998);
//! - interface length: biofilm particles with a fluid particle within r_c, times the mean
//!   particle spacing 1/sqrt(rho);
//! - live-layer thickness: twice the c_b-weighted mean depth h(x) - y of biofilm particles (the
//!   thickness of a uniform live layer with the same mean depth);
//! - boundary-layer thickness delta: in each column with biofilm, the distance from the biofilm
//!   surface up to where the binned c_s first reaches 0.1, as the paper measures it; mean over
//!   those columns (their number is reported); NaN when no column reaches 0.1 above its biofilm (a
//!   starved channel);
//! - live depth 90: the depth below the interface (distance to the nearest fluid particle) within
//!   which 90% of the live biomass c_b lies, the thickness of the layer that holds it;
//! - blocked: some column's height is within half a particle spacing of the upper wall, so the
//!   biofilm spans the channel and stops the flow;
//! - the COMSTAT metrics (biovolume, thickness, R_a*, surface to biovolume, fractal dimension) of
//!   the channel's image, `comstat.rs`.

use crate::analysis::comstat::{Comstat, Raster};
use crate::analysis::fields::Bin;
use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::particles::{ParticleKind, Particles};

/// Header of morphology.csv.
pub const HEADER: &str = "time,biofilm_count,biomass,area,max_height,mean_height,interface_length,compactness,roughness,live_layer,boundary_layer,boundary_layer_columns,biovolume,mean_thickness,max_thickness,roughness_ra,surface_to_biovolume,interface_per_length,fractal_dimension,live_depth_90,blocked";

/// Morphology at one time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Morphology {
    /// Time from inoculation [time].
    pub time: f64,
    /// Number of biofilm particles.
    pub biofilm_count: usize,
    /// Live biomass, sum of c_b.
    pub biomass: f64,
    /// Biofilm area [r_c^2].
    pub area: f64,
    /// Largest column height [r_c].
    pub max_height: f64,
    /// Mean column height over all columns [r_c].
    pub mean_height: f64,
    /// Biofilm-fluid interface length [r_c].
    pub interface_length: f64,
    /// Filled fraction under the height profile.
    pub compactness: f64,
    /// std(h) / mean(h).
    pub roughness: f64,
    /// Live-layer thickness [r_c].
    pub live_layer: f64,
    /// Concentration boundary-layer thickness delta [r_c]; NaN when undefined.
    pub boundary_layer: f64,
    /// Columns over which delta is defined (of one per r_c of length).
    pub boundary_layer_columns: usize,
    /// COMSTAT metrics of the image (`comstat.rs`).
    pub comstat: Comstat,
    /// Depth below the biofilm-liquid interface within which 90% of the live biomass lies [r_c].
    pub live_depth_90: f64,
    /// Whether the biofilm spans the channel in some column (its thickness within half a particle
    /// spacing of the upper wall): the flow is blocked from then on.
    pub blocked: bool,
}

/// Channel width between the wall surfaces [r_c] (the whole box when it is periodic in y).
pub fn channel_width(domain: &Domain) -> f64 {
    if domain.periodic[1] { domain.length[1] } else { domain.length[1] + 2.0 * domain.origin[1] }
}

/// The column of a particle at `x` among `columns` unit-wide columns.
fn column(x: f64, domain: &Domain, columns: usize) -> usize {
    ((x / domain.length[0] * columns as f64) as usize).min(columns - 1)
}

/// The biofilm height h(x) of every unit-wide column [r_c] (see the module header); `rho` is the
/// number density [r_c^-2].
pub fn column_heights(p: &Particles, domain: &Domain, rho: f64) -> Vec<f64> {
    let columns = domain.length[0].round().max(1.0) as usize;
    let mut height = vec![0.0f64; columns];
    let half_spacing = 0.5 / rho.sqrt();
    for k in 0..p.len() {
        if p.kind[k] == ParticleKind::Biofilm {
            let c = column(p.x[k], domain, columns);
            height[c] = height[c].max(p.y[k].max(0.0) + half_spacing);
        }
    }
    height
}

impl Morphology {
    /// Measures the biofilm in `p` (with `cells` built for it) and the averaged field `bins`
    /// (row-major, `nx` columns) at `time`; `rho` is the number density [r_c^-2], `pixel` the
    /// side of the image's pixels [r_c].
    #[allow(clippy::too_many_arguments)]
    pub fn measure(
        time: f64,
        p: &Particles,
        cells: &CellList,
        domain: &Domain,
        bins: &[Bin],
        nx: usize,
        rho: f64,
        pixel: f64,
    ) -> Morphology {
        let height = column_heights(p, domain, rho);
        let columns = height.len();
        let column_of = |x: f64| column(x, domain, columns);
        let (mut count, mut biomass) = (0usize, 0.0);
        for k in 0..p.len() {
            if p.kind[k] == ParticleKind::Biofilm {
                count += 1;
                biomass += p.c_b[k];
            }
        }
        let mut m = Morphology { time, biofilm_count: count, biomass, ..Default::default() };
        if count == 0 {
            return m;
        }
        m.area = count as f64 / rho;
        m.max_height = height.iter().cloned().fold(0.0, f64::max);
        m.mean_height = height.iter().sum::<f64>() / columns as f64;
        let under: f64 = height.iter().sum::<f64>() * domain.length[0] / columns as f64;
        m.compactness = if under > 0.0 { (m.area / under).min(1.0) } else { 0.0 };
        let var = height.iter().map(|h| (h - m.mean_height).powi(2)).sum::<f64>() / columns as f64;
        m.roughness = if m.mean_height > 0.0 { var.sqrt() / m.mean_height } else { 0.0 };
        let mut on_surface = vec![false; p.len()];
        cells.for_each_pair_in_rows(0..cells.rows(), &p.x, &p.y, &p.id, domain, |q| match (p.kind[q.a], p.kind[q.b]) {
            (ParticleKind::Biofilm, ParticleKind::Fluid) => on_surface[q.a] = true,
            (ParticleKind::Fluid, ParticleKind::Biofilm) => on_surface[q.b] = true,
            _ => {}
        });
        m.interface_length = on_surface.iter().filter(|&&s| s).count() as f64 / rho.sqrt();
        let (mut weighted, mut weight) = (0.0, 0.0);
        for k in 0..p.len() {
            if p.kind[k] == ParticleKind::Biofilm {
                weighted += p.c_b[k] * (height[column_of(p.x[k])] - p.y[k]).max(0.0);
                weight += p.c_b[k];
            }
        }
        m.live_layer = if weight > 0.0 { 2.0 * weighted / weight } else { 0.0 };
        (m.boundary_layer, m.boundary_layer_columns) = boundary_layer(&height, bins, nx, domain);
        let width = channel_width(domain);
        m.comstat = Raster::of_particles(p, cells, domain, width, pixel).comstat();
        m.live_depth_90 = live_depth(p, domain, 0.9);
        m.blocked = m.max_height >= width - 0.5 / rho.sqrt();
        m
    }

    /// The row as CSV.
    pub fn csv_row(&self) -> String {
        let c = &self.comstat;
        format!(
            "{:.3},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{}",
            self.time,
            self.biofilm_count,
            self.biomass,
            self.area,
            self.max_height,
            self.mean_height,
            self.interface_length,
            self.compactness,
            self.roughness,
            self.live_layer,
            self.boundary_layer,
            self.boundary_layer_columns,
            c.biovolume,
            c.mean_thickness,
            c.max_thickness,
            c.roughness_ra,
            c.surface_to_biovolume,
            c.interface_per_length,
            c.fractal_dimension,
            self.live_depth_90,
            u8::from(self.blocked)
        )
    }
}

/// The depth below the interface within which the fraction `q` of the live biomass lies [r_c]:
/// each biofilm particle's depth is its distance to the nearest fluid particle (by minimum image,
/// searched in rings of unit buckets); the c_b-weighted quantile of those depths. 0 without
/// biofilm or fluid.
pub fn live_depth(p: &Particles, domain: &Domain, q: f64) -> f64 {
    let (lx, ly, y0) = (domain.length[0], domain.length[1], domain.origin[1]);
    let (bx, by) = ((lx.floor() as usize).max(1), (ly.ceil() as usize).max(1));
    let bucket = |x: f64, y: f64| {
        (((x / lx * bx as f64) as usize).min(bx - 1), (((y - y0) / ly * by as f64).max(0.0) as usize).min(by - 1))
    };
    let mut fluid: Vec<Vec<usize>> = vec![Vec::new(); bx * by];
    let mut any = false;
    for k in (0..p.len()).filter(|&k| p.kind[k] == ParticleKind::Fluid) {
        let (ix, iy) = bucket(p.x[k], p.y[k]);
        fluid[iy * bx + ix].push(k);
        any = true;
    }
    let (sx, sy) = (lx / bx as f64, ly / by as f64);
    let mut depths: Vec<(f64, f64)> = Vec::new();
    for k in (0..p.len()).filter(|&k| p.kind[k] == ParticleKind::Biofilm && any) {
        let (cx, cy) = bucket(p.x[k], p.y[k]);
        let mut best = f64::INFINITY;
        // Ring r holds buckets at Chebyshev distance r (wrapped in x; a bucket seen twice does
        // no harm); a particle in it is at least (r - 1) bucket sides away.
        for r in 0..bx.max(by) as isize {
            if best.sqrt() <= (r - 1).max(0) as f64 * sx.min(sy) {
                break;
            }
            for dy in -r..=r {
                let iy = cy as isize + dy;
                if iy < 0 || iy >= by as isize {
                    continue;
                }
                for dx in -r..=r {
                    if dx.abs() != r && dy.abs() != r {
                        continue;
                    }
                    let ix = (cx as isize + dx).rem_euclid(bx as isize) as usize;
                    for &f in &fluid[iy as usize * bx + ix] {
                        let d2 = domain.image_x(p.x[f] - p.x[k]).powi(2) + (p.y[f] - p.y[k]).powi(2);
                        best = best.min(d2);
                    }
                }
            }
        }
        depths.push((best.sqrt(), p.c_b[k]));
    }
    let total: f64 = depths.iter().map(|d| d.1).sum();
    if total <= 0.0 {
        return 0.0;
    }
    depths.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut held = 0.0;
    for (depth, c_b) in depths {
        held += c_b;
        if held >= q * total {
            return depth;
        }
    }
    0.0
}

/// Mean over columns with biofilm of the distance from the surface height up to the first y where
/// the binned c_s reaches 0.1, interpolating linearly between bin centres [r_c], and the number of
/// columns where it is defined.
fn boundary_layer(height: &[f64], bins: &[Bin], nx: usize, domain: &Domain) -> (f64, usize) {
    let ny = bins.len() / nx;
    let (mut sum, mut n) = (0.0, 0usize);
    for (c, &h) in height.iter().enumerate() {
        if h <= 0.0 {
            continue;
        }
        let x = (c as f64 + 0.5) * domain.length[0] / height.len() as f64;
        let ix = ((x / domain.length[0] * nx as f64) as usize).min(nx - 1);
        let column: Vec<&Bin> =
            (0..ny).map(|iy| &bins[iy * nx + ix]).filter(|b| b.y > h && b.frac_fluid > 0.5).collect();
        let mut previous: Option<&Bin> = None;
        for b in column {
            if b.c_s >= 0.1 {
                let y = match previous {
                    Some(a) if a.c_s < 0.1 => a.y + (0.1 - a.c_s) / (b.c_s - a.c_s) * (b.y - a.y),
                    _ => b.y,
                };
                sum += (y - h).max(0.0);
                n += 1;
                break;
            }
            previous = Some(b);
        }
    }
    (if n > 0 { sum / n as f64 } else { f64::NAN }, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_film_is_compact_and_smooth() {
        let domain = Domain::new([0.0, -1.0], [10.0, 8.0], [true, false]);
        let mut p = Particles::default();
        for i in 0..20 {
            for j in 0..4 {
                p.push(ParticleKind::Biofilm, (i as f64 + 0.5) * 0.5, j as f64 * 0.5 + 0.25);
                let k = p.len() - 1;
                p.c_b[k] = 1.0;
            }
            p.push(ParticleKind::Fluid, (i as f64 + 0.5) * 0.5, 2.25);
        }
        let mut cells = CellList::new(&domain);
        cells.build(&p.x, &p.y);
        let m = Morphology::measure(0.0, &p, &cells, &domain, &[], 1, 4.0, 0.25);
        assert_eq!(m.biofilm_count, 80);
        assert!((m.mean_height - 2.0).abs() < 1e-12 && m.roughness < 1e-12, "{m:?}");
        assert!((m.compactness - 1.0).abs() < 1e-12, "{m:?}");
        assert!((m.live_layer - 2.0).abs() < 1e-12, "{m:?}");
        assert!((m.interface_length - 20.0 * 0.5).abs() < 1e-12, "{m:?}");
        // Depths to the fluid row: 0.5, 1, 1.5, 2 in equal shares; 90% is reached in the last.
        assert_eq!(m.live_depth_90, 2.0);
        assert!((m.comstat.biovolume - 2.0).abs() < 1e-12 && (m.comstat.mean_thickness - 2.0).abs() < 1e-12, "{m:?}");
        assert!(!m.blocked);
    }

    #[test]
    fn live_depth_searched_in_rings_is_the_all_pairs_minimum() {
        use rand::{RngExt, SeedableRng};
        let domain = Domain::new([0.0, -1.0], [7.0, 6.0], [true, false]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut p = Particles::default();
        for _ in 0..120 {
            let kind = if rng.random::<f64>() < 0.9 { ParticleKind::Biofilm } else { ParticleKind::Fluid };
            p.push(kind, 7.0 * rng.random::<f64>(), -1.0 + 6.0 * rng.random::<f64>());
            let k = p.len() - 1;
            p.c_b[k] = rng.random::<f64>();
        }
        let brute = |k: usize| {
            (0..p.len())
                .filter(|&f| p.kind[f] == ParticleKind::Fluid)
                .map(|f| (domain.image_x(p.x[f] - p.x[k]).powi(2) + (p.y[f] - p.y[k]).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min)
        };
        let mut depths: Vec<(f64, f64)> =
            (0..p.len()).filter(|&k| p.kind[k] == ParticleKind::Biofilm).map(|k| (brute(k), p.c_b[k])).collect();
        depths.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = depths.iter().map(|d| d.1).sum();
        for q in [0.1, 0.5, 0.9, 1.0] {
            let mut held = 0.0;
            let expected = depths.iter().find(|d| {
                held += d.1;
                held >= q * total
            });
            assert_eq!(live_depth(&p, &domain, q), expected.map_or(0.0, |d| d.0), "q = {q}");
        }
    }
}
