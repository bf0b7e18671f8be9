//! The biofilm researcher's standard morphology metrics on a binary image of the channel, as
//! COMSTAT computes them from confocal stacks (Heydorn et al., Microbiology 146, 2395, 2000), in
//! two dimensions (a "volume" is an area per unit depth, a "surface" a length):
//!
//! - the image: the channel between the wall surfaces (0 <= y <= W) cut into square pixels of side
//!   `pixel` [r_c]; a pixel is biomass, liquid or substratum as the particle nearest to its centre
//!   is biofilm, fluid or wall (the Voronoi cells of the particles, rasterised; converges as the
//!   pixel shrinks). Outside 0 <= y <= W is substratum;
//! - biovolume: biomass pixels times the pixel area over the substratum length [r_c^2 / r_c];
//! - thickness at a column: the height of its highest biomass pixel above the substratum, 0 without
//!   biomass (COMSTAT ignores voids below it); mean and maximum over all columns; the distribution
//!   is the list itself (a run's `thickness/<step>.csv` at every output);
//! - roughness coefficient R_a* = (1/N) sum |L_i - L_mean| / L_mean over the N columns (COMSTAT);
//! - surface to biovolume: biomass pixel faces that touch liquid, times the pixel side, over the
//!   biomass area [1/r_c] (faces on the substratum are not surface); the same faces over the
//!   substratum length are the interface length per substratum length;
//! - fractal dimension of the interface by box counting (Mandelbrot; used for biofilms since
//!   Picioreanu et al. 1998): interface pixels (biomass with a liquid neighbour) counted in square
//!   boxes of side s = 2^k pixels from the particle spacing (0.5 r_c) up to W/4; D is minus the
//!   least-squares slope of ln N(s) on ln s (1 for a flat film).
//!
//! The x direction is periodic; pixels at both ends are neighbours.

use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::particles::{ParticleKind, Particles};

/// What a pixel holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pixel {
    /// Liquid (fluid particles).
    Liquid,
    /// Biomass (biofilm particles).
    Biomass,
    /// The substratum (wall particles, and outside the channel).
    Substratum,
}

/// A binary image of the channel, row-major from the substratum up (row 0 at y = 0).
#[derive(Clone, Debug)]
pub struct Raster {
    /// Columns (along x, periodic).
    pub nx: usize,
    /// Rows (along y).
    pub ny: usize,
    /// Pixel side [r_c].
    pub pixel: f64,
    /// The pixels, `iy * nx + ix`.
    pub pixels: Vec<Pixel>,
}

/// The metrics of one image.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Comstat {
    /// Biomass area over substratum length [r_c].
    pub biovolume: f64,
    /// Mean column thickness [r_c].
    pub mean_thickness: f64,
    /// Largest column thickness [r_c].
    pub max_thickness: f64,
    /// R_a*; NaN without biomass.
    pub roughness_ra: f64,
    /// Interface length over biomass area [1/r_c]; NaN without biomass.
    pub surface_to_biovolume: f64,
    /// Interface length over substratum length.
    pub interface_per_length: f64,
    /// Box-counting dimension of the interface; NaN with fewer than two interface boxes at the
    /// largest scale.
    pub fractal_dimension: f64,
}

impl Raster {
    /// The image of the channel 0 <= y <= `width` of `domain` in `p` (with `cells` built for it),
    /// pixels of side about `pixel` (the number of columns and rows rounded so that they tile the
    /// channel exactly). The nearest particle to a pixel centre is sought among the cell list's
    /// neighbourhood of it, which holds every particle within r_c (at the densities DPD runs the
    /// nearest is much closer; a centre with none there is taken as liquid).
    pub fn of_particles(p: &Particles, cells: &CellList, domain: &Domain, width: f64, pixel: f64) -> Raster {
        let lx = domain.length[0];
        let nx = (lx / pixel).round().max(1.0) as usize;
        let ny = (width / pixel).round().max(1.0) as usize;
        let (px, py) = (lx / nx as f64, width / ny as f64);
        let mut pixels = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let (x, y) = ((ix as f64 + 0.5) * px, (iy as f64 + 0.5) * py);
                let mut best: Option<(f64, u32, ParticleKind)> = None;
                for k in cells.neighbourhood(x, y) {
                    let k = k as usize;
                    let ex = domain.image_x(p.x[k] - x);
                    let d2 = ex * ex + (p.y[k] - y).powi(2);
                    if best.is_none_or(|(bd, bid, _)| d2 < bd || (d2 == bd && p.id[k] < bid)) {
                        best = Some((d2, p.id[k], p.kind[k]));
                    }
                }
                pixels.push(match best {
                    Some((_, _, ParticleKind::Biofilm)) => Pixel::Biomass,
                    Some((_, _, ParticleKind::Wall)) => Pixel::Substratum,
                    _ => Pixel::Liquid,
                });
            }
        }
        Raster { nx, ny, pixel: 0.5 * (px + py), pixels }
    }

    /// An image drawn as text, top row first: `#` biomass, `.` liquid, `w` substratum.
    pub fn from_rows(rows: &[&str], pixel: f64) -> Raster {
        let nx = rows[0].len();
        let mut pixels = Vec::with_capacity(nx * rows.len());
        for row in rows.iter().rev() {
            assert_eq!(row.len(), nx, "rows of equal length");
            pixels.extend(row.chars().map(|c| match c {
                '#' => Pixel::Biomass,
                'w' => Pixel::Substratum,
                _ => Pixel::Liquid,
            }));
        }
        Raster { nx, ny: rows.len(), pixel, pixels }
    }

    /// The pixel at column `ix` (periodic) and row `iy` (substratum outside the image).
    pub fn at(&self, ix: isize, iy: isize) -> Pixel {
        if iy < 0 || iy >= self.ny as isize {
            return Pixel::Substratum;
        }
        self.pixels[iy as usize * self.nx + ix.rem_euclid(self.nx as isize) as usize]
    }

    /// Thickness of every column [r_c]: the top of its highest biomass pixel, 0 without biomass.
    pub fn thickness(&self) -> Vec<f64> {
        (0..self.nx)
            .map(|ix| {
                (0..self.ny)
                    .rev()
                    .find(|&iy| self.pixels[iy * self.nx + ix] == Pixel::Biomass)
                    .map_or(0.0, |iy| (iy + 1) as f64 * self.pixel)
            })
            .collect()
    }

    /// Faces between biomass and liquid pixels, and whether each pixel is an interface pixel.
    fn interface(&self) -> (usize, Vec<bool>) {
        let mut faces = 0;
        let mut on = vec![false; self.pixels.len()];
        for iy in 0..self.ny as isize {
            for ix in 0..self.nx as isize {
                if self.at(ix, iy) != Pixel::Biomass {
                    continue;
                }
                let n = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .filter(|(dx, dy)| self.at(ix + dx, iy + dy) == Pixel::Liquid)
                    .count();
                faces += n;
                on[iy as usize * self.nx + ix as usize] = n > 0;
            }
        }
        (faces, on)
    }

    /// Interface boxes at box side `s` pixels (boxes anchored at the origin; the last ones in
    /// each direction may be cut short).
    fn boxes(&self, on: &[bool], s: usize) -> usize {
        let (bx, by) = (self.nx.div_ceil(s), self.ny.div_ceil(s));
        let mut hit = vec![false; bx * by];
        for iy in 0..self.ny {
            for ix in 0..self.nx {
                if on[iy * self.nx + ix] {
                    hit[(iy / s) * bx + ix / s] = true;
                }
            }
        }
        hit.iter().filter(|&&h| h).count()
    }

    /// The box-counting dimension over box sides from `smallest` to `largest` [r_c].
    pub fn fractal_dimension(&self, smallest: f64, largest: f64) -> f64 {
        let (_, on) = self.interface();
        let mut s = ((smallest / self.pixel).round() as usize).max(1);
        let mut points = Vec::new();
        while s as f64 * self.pixel <= largest * (1.0 + 1e-9) {
            let n = self.boxes(&on, s);
            if n > 0 {
                points.push(((s as f64).ln(), (n as f64).ln()));
            }
            s *= 2;
        }
        if points.len() < 2 || points.last().is_some_and(|p| p.1 < 2f64.ln() - 1e-12) {
            return f64::NAN;
        }
        let n = points.len() as f64;
        let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
        let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
        -sxy / sxx
    }

    /// Every metric of the module header; box counting from 0.5 r_c to a quarter of the height.
    pub fn comstat(&self) -> Comstat {
        let length = self.nx as f64 * self.pixel;
        let biomass = self.pixels.iter().filter(|&&p| p == Pixel::Biomass).count();
        let area = biomass as f64 * self.pixel * self.pixel;
        let thickness = self.thickness();
        let mean = thickness.iter().sum::<f64>() / self.nx as f64;
        let (faces, _) = self.interface();
        let surface = faces as f64 * self.pixel;
        Comstat {
            biovolume: area / length,
            mean_thickness: mean,
            max_thickness: thickness.iter().cloned().fold(0.0, f64::max),
            roughness_ra: if mean > 0.0 {
                thickness.iter().map(|l| (l - mean).abs()).sum::<f64>() / (self.nx as f64 * mean)
            } else {
                f64::NAN
            },
            surface_to_biovolume: if area > 0.0 { surface / area } else { f64::NAN },
            interface_per_length: surface / length,
            fractal_dimension: self.fractal_dimension(0.5, 0.25 * self.ny as f64 * self.pixel),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// `rows` rows of `nx` columns, biomass where `filled(ix, iy)` (iy from the substratum).
    fn image(nx: usize, ny: usize, pixel: f64, filled: impl Fn(usize, usize) -> bool) -> Raster {
        let pixels =
            (0..ny * nx).map(|k| if filled(k % nx, k / nx) { Pixel::Biomass } else { Pixel::Liquid }).collect();
        Raster { nx, ny, pixel, pixels }
    }

    #[test]
    fn a_flat_slab_has_its_height_no_roughness_and_dimension_one() {
        // 64 x 32 pixels of 0.25 r_c, the lowest 8 rows filled: a film 2 r_c thick.
        let c = image(64, 32, 0.25, |_, iy| iy < 8).comstat();
        assert_relative_eq!(c.biovolume, 2.0);
        assert_relative_eq!(c.mean_thickness, 2.0);
        assert_relative_eq!(c.max_thickness, 2.0);
        assert_relative_eq!(c.roughness_ra, 0.0);
        // Only the top faces touch liquid: surface = length.
        assert_relative_eq!(c.interface_per_length, 1.0);
        assert_relative_eq!(c.surface_to_biovolume, 0.5);
        assert_relative_eq!(c.fractal_dimension, 1.0, epsilon = 1e-12);
    }

    #[test]
    fn a_single_square_mound() {
        // A 4 x 4 r_c square on a 16 r_c substratum (pixels of 0.5 r_c).
        let c = image(32, 16, 0.5, |ix, iy| (8..16).contains(&ix) && iy < 8).comstat();
        assert_relative_eq!(c.biovolume, 16.0 / 16.0);
        assert_relative_eq!(c.mean_thickness, 4.0 * 4.0 / 16.0);
        assert_relative_eq!(c.max_thickness, 4.0);
        // 8 of 32 columns at 4, 24 at 0, mean 1: (8 * 3 + 24 * 1) / 32 / 1.
        assert_relative_eq!(c.roughness_ra, 1.5);
        // Top and two sides: 12 r_c of surface over 16 r_c^2.
        assert_relative_eq!(c.surface_to_biovolume, 0.75);
        assert_relative_eq!(c.interface_per_length, 12.0 / 16.0);
    }

    #[test]
    fn a_comb_has_more_surface_and_a_larger_dimension_than_a_slab() {
        // Teeth one pixel wide and 24 pixels tall every other column on a 2-pixel base, against
        // the slab of the same biovolume.
        let comb = image(64, 32, 0.25, |ix, iy| iy < 2 || (ix % 2 == 0 && iy < 26)).comstat();
        let slab = image(64, 32, 0.25, |_, iy| iy < 14).comstat();
        assert_relative_eq!(comb.biovolume, slab.biovolume);
        // Each tooth has two sides of 24 pixels and a top; the gaps' floors touch liquid too.
        let faces = 32.0 * (2.0 * 24.0 + 1.0) + 32.0;
        assert_relative_eq!(comb.interface_per_length, faces * 0.25 / 16.0);
        assert_relative_eq!(comb.mean_thickness, 0.5 * (26.0 + 2.0) * 0.25);
        assert_relative_eq!(comb.roughness_ra, 12.0 / 14.0);
        // The teeth fill the plane between them at every scale up to the box: D = 2 there.
        assert!(comb.fractal_dimension > 1.7 && slab.fractal_dimension < 1.0 + 1e-12, "{comb:?}");
    }

    #[test]
    fn text_images_read_top_row_first_and_wrap_in_x() {
        let r = Raster::from_rows(&["....", "#..#", "####"], 1.0);
        assert_eq!(r.at(0, 0), Pixel::Biomass);
        assert_eq!(r.at(1, 1), Pixel::Liquid);
        assert_eq!(r.at(-1, 1), Pixel::Biomass, "column -1 is column 3");
        assert_eq!(r.at(0, 3), Pixel::Substratum);
        assert_eq!(r.thickness(), vec![2.0, 1.0, 1.0, 2.0]);
        // The two end columns form one mound across the periodic boundary: its inner sides and
        // top, and the top of the base between.
        assert_relative_eq!(r.comstat().interface_per_length, (2.0 + 2.0 + 2.0) / 4.0);
    }

    #[test]
    fn particles_are_imaged_by_their_nearest_neighbour() {
        let domain = Domain::new([0.0, -1.0], [4.0, 6.0], [true, false]);
        let mut p = Particles::default();
        for i in 0..8 {
            let x = 0.25 + 0.5 * i as f64;
            p.push(ParticleKind::Wall, x, -0.25);
            p.push(ParticleKind::Wall, x, 4.25);
            for j in 0..8 {
                let kind = if j < 2 { ParticleKind::Biofilm } else { ParticleKind::Fluid };
                p.push(kind, x, 0.25 + 0.5 * j as f64);
            }
        }
        let mut cells = CellList::new(&domain);
        cells.build(&p.x, &p.y);
        let r = Raster::of_particles(&p, &cells, &domain, 4.0, 0.125);
        let c = r.comstat();
        assert_relative_eq!(c.biovolume, 1.0);
        assert_relative_eq!(c.mean_thickness, 1.0);
        assert_relative_eq!(c.interface_per_length, 1.0);
    }
}
