//! Binned fields averaged over an output interval (the paper's 60 x 30 bins over the whole box,
//! walls included).

use crate::engine::domain::Domain;
use crate::particles::{ParticleKind, Particles};

/// CSV header of a field file.
pub const HEADER: &str = "ix,iy,x,y,count,density,vx,vy,c_s,c_b,frac_fluid,frac_biofilm,frac_wall";

/// Per-bin sums over samples.
#[derive(Clone, Debug, Default)]
struct BinSums {
    count: f64,
    vx: f64,
    vy: f64,
    carriers: f64,
    c_s: f64,
    c_b: f64,
    by_kind: [f64; ParticleKind::COUNT],
}

/// Accumulates bin sums over samples; `mean` gives the averaged field.
#[derive(Clone, Debug)]
pub struct FieldAccumulator {
    /// Bins along x.
    pub nx: usize,
    /// Bins along y.
    pub ny: usize,
    /// Lower-left corner x of the binned region [r_c].
    pub x0: f64,
    /// Lower-left corner y of the binned region [r_c].
    pub y0: f64,
    /// Bin width [r_c].
    pub dx: f64,
    /// Bin height [r_c].
    pub dy: f64,
    samples: usize,
    bins: Vec<BinSums>,
}

/// One averaged bin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bin {
    /// Bin column.
    pub ix: usize,
    /// Bin row.
    pub iy: usize,
    /// Centre x [r_c].
    pub x: f64,
    /// Centre y [r_c].
    pub y: f64,
    /// Mean number of particles in the bin.
    pub count: f64,
    /// Number density [r_c^-2].
    pub density: f64,
    /// Mean velocity x over all particles in the bin (walls and fixed biofilm count with v = 0)
    /// [r_c / time].
    pub vx: f64,
    /// Mean velocity y, likewise [r_c / time].
    pub vy: f64,
    /// Mean c_s over fluid and biofilm particles (0 where there are none).
    pub c_s: f64,
    /// Mean c_b over biofilm particles (0 where there are none).
    pub c_b: f64,
    /// Fraction of the bin's particles that are fluid.
    pub frac_fluid: f64,
    /// Fraction that are biofilm.
    pub frac_biofilm: f64,
    /// Fraction that are wall.
    pub frac_wall: f64,
}

/// One averaged value of a bin.
pub type BinValue = fn(&Bin) -> f64;

/// The averaged values of a bin by their [`HEADER`] names (the columns after ix, iy, x, y), for
/// readers that want them by name.
pub const BIN_VALUES: [(&str, BinValue); 9] = [
    ("count", |b| b.count),
    ("density", |b| b.density),
    ("vx", |b| b.vx),
    ("vy", |b| b.vy),
    ("c_s", |b| b.c_s),
    ("c_b", |b| b.c_b),
    ("frac_fluid", |b| b.frac_fluid),
    ("frac_biofilm", |b| b.frac_biofilm),
    ("frac_wall", |b| b.frac_wall),
];

impl FieldAccumulator {
    /// `nx` x `ny` bins covering the whole `domain`.
    pub fn new(domain: &Domain, nx: usize, ny: usize) -> FieldAccumulator {
        FieldAccumulator {
            nx,
            ny,
            x0: 0.0,
            y0: domain.origin[1],
            dx: domain.length[0] / nx as f64,
            dy: domain.length[1] / ny as f64,
            samples: 0,
            bins: vec![BinSums::default(); nx * ny],
        }
    }

    /// Adds one sample of the particles.
    pub fn sample(&mut self, p: &Particles) {
        for k in 0..p.len() {
            let ix = ((p.x[k] - self.x0) / self.dx) as isize;
            let iy = ((p.y[k] - self.y0) / self.dy) as isize;
            if ix < 0 || iy < 0 || ix >= self.nx as isize || iy >= self.ny as isize {
                continue;
            }
            let b = &mut self.bins[iy as usize * self.nx + ix as usize];
            b.count += 1.0;
            b.vx += p.vx[k];
            b.vy += p.vy[k];
            b.by_kind[p.kind[k] as usize] += 1.0;
            match p.kind[k] {
                ParticleKind::Wall => {}
                ParticleKind::Fluid => {
                    b.carriers += 1.0;
                    b.c_s += p.c_s[k];
                }
                ParticleKind::Biofilm => {
                    b.carriers += 1.0;
                    b.c_s += p.c_s[k];
                    b.c_b += p.c_b[k];
                }
            }
        }
        self.samples += 1;
    }

    /// Number of samples so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Forgets all samples.
    pub fn clear(&mut self) {
        self.samples = 0;
        self.bins.iter_mut().for_each(|b| *b = BinSums::default());
    }

    /// The averaged bins, row-major with ix fastest.
    pub fn mean(&self) -> Vec<Bin> {
        let ns = self.samples.max(1) as f64;
        let area = self.dx * self.dy;
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        self.bins
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let (ix, iy) = (k % self.nx, k / self.nx);
                Bin {
                    ix,
                    iy,
                    x: self.x0 + (ix as f64 + 0.5) * self.dx,
                    y: self.y0 + (iy as f64 + 0.5) * self.dy,
                    count: b.count / ns,
                    density: b.count / ns / area,
                    vx: ratio(b.vx, b.count),
                    vy: ratio(b.vy, b.count),
                    c_s: ratio(b.c_s, b.carriers),
                    c_b: ratio(b.c_b, b.by_kind[ParticleKind::Biofilm as usize]),
                    frac_fluid: ratio(b.by_kind[0], b.count),
                    frac_biofilm: ratio(b.by_kind[1], b.count),
                    frac_wall: ratio(b.by_kind[2], b.count),
                }
            })
            .collect()
    }

    /// The averaged field as CSV with [`HEADER`].
    pub fn to_csv(&self) -> String {
        bins_csv(&self.mean())
    }
}

/// Bins as CSV with [`HEADER`], one row per bin (the format of `fields/<step>.csv`, shared with the
/// continuum solver's output).
pub fn bins_csv(bins: &[Bin]) -> String {
    let mut out = String::with_capacity(bins.len() * 96 + HEADER.len() + 1);
    out.push_str(HEADER);
    out.push('\n');
    for b in bins {
        out.push_str(&format!(
            "{},{},{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4}\n",
            b.ix,
            b.iy,
            b.x,
            b.y,
            b.count,
            b.density,
            b.vx,
            b.vy,
            b.c_s,
            b.c_b,
            b.frac_fluid,
            b.frac_biofilm,
            b.frac_wall
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bin_values_are_the_header_columns_after_the_position() {
        let names: Vec<&str> = BIN_VALUES.iter().map(|(name, _)| *name).collect();
        assert_eq!(names, HEADER.split(',').skip(4).collect::<Vec<_>>());
    }
}
