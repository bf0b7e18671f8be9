//! PNG snapshots of a simulation state in the style of Xu et al. (PRE 83, 066702, 2011).
//!
//! * [`render_frame`] draws the picture of Figs. 2-4 and 6: every particle as a disc
//!   (wall dark red, fluid light blue, biofilm light green; dark, mid and light grey when
//!   printed in greyscale), black velocity arrows from a binned velocity field and white
//!   iso-concentration contours of the substrate concentration `c_s`.
//! * [`render_biomass`] draws the picture of Fig. 5: only the biofilm particles, coloured by
//!   their biomass density `c_b`, with a colour bar.
//!
//! All positions are in units of the DPD cut-off radius `r_c`; velocities are in DPD units
//! (only their ratios matter here). Concentrations `c_s` are dimensionless, normalised by the
//! inlet concentration, so the contour levels 0.0, 0.1, ..., 1.0 of the paper apply.
//!
//! This module does not depend on the rest of the crate: callers convert their state into a
//! [`Frame`]. Files are written atomically (render to a temporary file in the same directory,
//! then rename), so a reader never sees a half-written PNG.

use std::fmt;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

pub use crate::particles::ParticleKind as Kind;

/// One particle as drawn: position in `r_c`, phase and biomass density `c_b` (any
/// non-negative unit; [`render_biomass`] scales colours to the frame's maximum).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleView {
    /// Horizontal position (flow direction) in `r_c`.
    pub x: f64,
    /// Vertical position in `r_c`.
    pub y: f64,
    /// Phase.
    pub kind: Kind,
    /// Biomass density (only read for biofilm particles).
    pub c_b: f64,
}

/// Binned field on an nx x ny grid of bins covering [x0, x0+lx] x [y0, y0+ly]; row-major with ix fastest: index = iy*nx + ix.
///
/// Lengths are in `r_c`. The extents also define the drawn domain (walls included).
/// Each of `vx`, `vy`, `c_s`, `frac_wall` holds `nx * ny` values, one per bin, taken to sit at
/// the bin centre `(x0 + (ix + 0.5) lx / nx, y0 + (iy + 0.5) ly / ny)`. `frac_wall` is the
/// fraction of the bin's particles that are wall particles (0 to 1).
#[derive(Debug, Clone, PartialEq)]
pub struct BinnedField {
    /// Number of bins along x.
    pub nx: usize,
    /// Number of bins along y.
    pub ny: usize,
    /// Left edge of the domain in `r_c`.
    pub x0: f64,
    /// Bottom edge of the domain in `r_c`.
    pub y0: f64,
    /// Domain length in `r_c`.
    pub lx: f64,
    /// Domain height in `r_c`.
    pub ly: f64,
    /// Mean x velocity per bin.
    pub vx: Vec<f64>,
    /// Mean y velocity per bin.
    pub vy: Vec<f64>,
    /// Mean substrate concentration per bin (dimensionless, 0 to 1).
    pub c_s: Vec<f64>,
    /// Fraction of wall particles per bin (0 to 1).
    pub frac_wall: Vec<f64>,
}

/// Everything drawn in one picture.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Particles to draw as discs.
    pub particles: Vec<ParticleView>,
    /// Binned velocity and concentration field; its extents define the drawn domain.
    pub field: BinnedField,
    /// Caption (e.g. "t = 120, k4 = 2.0, g = 0.02"), drawn in the top-left corner when a
    /// system sans-serif font is available; may be empty.
    pub label: String,
}

/// Why a picture could not be written.
#[derive(Debug)]
pub enum RenderError {
    /// The frame or the requested size cannot be drawn.
    InvalidFrame {
        /// Requested output file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The plotting backend failed while drawing or encoding.
    Draw {
        /// Requested output file.
        path: PathBuf,
        /// Backend message.
        message: String,
    },
    /// Moving the finished temporary file into place failed.
    Io {
        /// Requested output file.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::InvalidFrame { path, reason } => {
                write!(f, "cannot render {}: {reason}", path.display())
            }
            RenderError::Draw { path, message } => {
                write!(f, "drawing {} failed: {message}", path.display())
            }
            RenderError::Io { path, source } => {
                write!(f, "writing {} failed: {source}", path.display())
            }
        }
    }
}

impl std::error::Error for RenderError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            RenderError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Disc radius of a particle in `r_c`.
pub const PARTICLE_RADIUS: f64 = 0.25;

/// Length of the longest velocity arrow, in bin widths (`lx / nx`).
pub const ARROW_MAX_BINS: f64 = 1.5;

/// Largest arrow head length in `r_c`.
pub const ARROW_HEAD_RC: f64 = 0.4;

/// Bins with a larger wall fraction get no arrow and are left out of the contours.
pub const WALL_BIN_THRESHOLD: f64 = 0.5;

/// Iso-concentration levels of `c_s` drawn by [`render_frame`]: the paper's 0.0, 0.1, ..., 1.0,
/// except that 0.0 is drawn at 0.01 and 1.0 at 0.99. A field that is exactly zero inside the
/// biofilm (or exactly one near the inlet) has no crossing at 0.0 (1.0) itself, and contouring
/// the plateau's edge would give a staircase through grid nodes; the levels just inside the
/// range trace the edge of the depleted (saturated) region as a smooth line.
pub const CONTOUR_LEVELS: [f64; 11] = [0.01, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.99];

/// Wall colour: dark red, dark grey in greyscale.
pub const WALL_COLOR: RGBColor = RGBColor(140, 20, 20);
/// Fluid colour: light blue, mid grey in greyscale.
pub const FLUID_COLOR: RGBColor = RGBColor(110, 160, 230);
/// Biofilm colour: light green, the lightest grey in greyscale.
pub const BIOFILM_COLOR: RGBColor = RGBColor(170, 255, 140);
/// Colour of the gaps between particles in [`render_frame`].
const GAP_COLOR: RGBColor = RGBColor(80, 120, 185);

/// Stops of the biomass colour map, low to high: dark blue, violet, red, light salmon.
/// Their luminance increases, so the map reads dark to light in greyscale.
const BIOMASS_STOPS: [RGBColor; 4] =
    [RGBColor(20, 30, 140), RGBColor(110, 80, 200), RGBColor(230, 80, 90), RGBColor(255, 190, 160)];

/// Smallest accepted picture width in pixels.
const MIN_WIDTH_PX: u32 = 16;

/// Draws the paper-style snapshot (Figs. 2-4, 6) of `frame` to the PNG file `path`.
///
/// The picture is `width_px` wide and as high as the field's aspect ratio `ly / lx` asks.
/// Particles are discs of radius [`PARTICLE_RADIUS`]; arrows show the binned velocity (bins
/// with `frac_wall` above [`WALL_BIN_THRESHOLD`] skipped), the longest being
/// [`ARROW_MAX_BINS`] bin widths; white lines are the `c_s` contours at [`CONTOUR_LEVELS`].
/// The file is PNG whatever the extension of `path`, and appears atomically.
pub fn render_frame(frame: &Frame, path: &Path, width_px: u32) -> Result<(), RenderError> {
    validate(frame, path, width_px)?;
    let f = &frame.field;
    let map = PixelMap::new(f, width_px);
    write_png_atomic(path, (width_px, map.height_px), |area| {
        area.fill(&GAP_COLOR)?;
        let r_px = map.radius_px(PARTICLE_RADIUS);
        for kind in [Kind::Wall, Kind::Fluid, Kind::Biofilm] {
            let style = kind_color(kind).filled();
            for p in frame.particles.iter().filter(|p| p.kind == kind) {
                area.draw(&Circle::new(map.px(p.x, p.y), r_px, style))?;
            }
        }
        let dx = f.lx / f.nx as f64;
        let dy = f.ly / f.ny as f64;
        let masked = masked_concentration(f);
        let contour_style = WHITE.stroke_width(contour_width_px(&map));
        for level in CONTOUR_LEVELS {
            let segments = contour_segments(&masked, f.nx, f.ny, f.x0 + 0.5 * dx, f.y0 + 0.5 * dy, dx, dy, level);
            for [a, b] in segments {
                let pts = vec![map.px(a.0, a.1), map.px(b.0, b.1)];
                area.draw(&PathElement::new(pts, contour_style))?;
            }
        }
        for arrow in velocity_arrows(f, ARROW_MAX_BINS * dx) {
            let tail = map.px_f(arrow[0].0, arrow[0].1);
            let tip = map.px_f(arrow[1].0, arrow[1].1);
            if let Some(shape) = arrow_shape(tail, tip, ARROW_HEAD_RC * map.px_per_rc) {
                let shaft = vec![round_px(shape.tail), round_px(shape.tip)];
                area.draw(&PathElement::new(shaft, BLACK.stroke_width(1)))?;
                let head = shape.head.iter().map(|&p| round_px(p)).collect::<Vec<_>>();
                area.draw(&Polygon::new(head, BLACK.filled()))?;
            }
        }
        draw_label(area, &frame.label, &map, &WHITE);
        Ok(())
    })
}

/// Draws the biomass picture (Fig. 5) of `frame` to the PNG file `path`.
///
/// Only biofilm particles are drawn, as discs of radius [`PARTICLE_RADIUS`] on white, coloured
/// by `c_b / max c_b` (maximum over the frame's biofilm particles) with [`biomass_color`];
/// a colour bar (low at the bottom) sits to the right of the domain, whose outline is drawn
/// in grey. The picture is `width_px` wide, the domain taking [`biomass_domain_width`] of it.
pub fn render_biomass(frame: &Frame, path: &Path, width_px: u32) -> Result<(), RenderError> {
    validate(frame, path, width_px)?;
    let domain_w = biomass_domain_width(width_px);
    let map = PixelMap::new(&frame.field, domain_w);
    let c_max = frame
        .particles
        .iter()
        .filter(|p| p.kind == Kind::Biofilm && p.c_b.is_finite())
        .fold(0.0_f64, |m, p| m.max(p.c_b));
    write_png_atomic(path, (width_px, map.height_px), |area| {
        area.fill(&WHITE)?;
        let r_px = map.radius_px(PARTICLE_RADIUS);
        for p in frame.particles.iter().filter(|p| p.kind == Kind::Biofilm) {
            let t = if c_max > 0.0 { p.c_b / c_max } else { 0.0 };
            let style = biomass_color(t).filled();
            area.draw(&Circle::new(map.px(p.x, p.y), r_px, style))?;
        }
        let outline = [(0, 0), (domain_w as i32 - 1, map.height_px as i32 - 1)];
        area.draw(&Rectangle::new(outline, RGBColor(150, 150, 150).stroke_width(1)))?;
        draw_colour_bar(area, domain_w, width_px, map.height_px)?;
        draw_label(area, &frame.label, &map, &BLACK);
        Ok(())
    })
}

/// Width in pixels of the domain part of a [`render_biomass`] picture `width_px` wide; the
/// rest holds the colour bar.
pub fn biomass_domain_width(width_px: u32) -> u32 {
    width_px - (width_px / 12).max(8)
}

/// Colour of the particle phase `kind` in [`render_frame`].
pub fn kind_color(kind: Kind) -> RGBColor {
    match kind {
        Kind::Wall => WALL_COLOR,
        Kind::Fluid => FLUID_COLOR,
        Kind::Biofilm => BIOFILM_COLOR,
    }
}

/// Biomass colour map: `t` in [0, 1] (clamped; NaN counts as 0) goes from dark blue through
/// violet and red to light salmon, with increasing greyscale luminance.
pub fn biomass_color(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let n = BIOMASS_STOPS.len() - 1;
    let s = t * n as f64;
    let i = (s.floor() as usize).min(n - 1);
    let u = s - i as f64;
    let (a, b) = (BIOMASS_STOPS[i], BIOMASS_STOPS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + u * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Greyscale luminance (ITU-R BT.601 weights, 0 to 255) of a colour.
pub fn luminance(c: RGBColor) -> f64 {
    0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64
}

/// Marching-squares iso-lines of `values` at `level`.
///
/// `values` holds `nx * ny` samples, row-major with ix fastest, sample `(ix, iy)` sitting at
/// `(x0 + ix * dx, y0 + iy * dy)` (lengths in `r_c`). A sample counts as inside when it is
/// `>= level`. Crossing points are placed by linear interpolation along cell edges, always
/// from the lower-index to the higher-index sample, so neighbouring cells share endpoints
/// exactly and the segments join into continuous lines. Saddle cells (diagonal corners
/// inside) are resolved with the mean of the four corners: if it is inside, the two inside
/// corners are joined through the cell centre. Cells with a non-finite corner (NaN marks
/// missing data) produce no segment. Returns one `[start, end]` pair per segment.
#[allow(clippy::too_many_arguments)]
pub fn contour_segments(
    values: &[f64],
    nx: usize,
    ny: usize,
    x0: f64,
    y0: f64,
    dx: f64,
    dy: f64,
    level: f64,
) -> Vec<[(f64, f64); 2]> {
    assert_eq!(values.len(), nx * ny, "contour_segments: values.len() != nx * ny");
    let node = |ix: usize, iy: usize| (x0 + ix as f64 * dx, y0 + iy as f64 * dy);
    let cross = |(ia, ja): (usize, usize), (ib, jb): (usize, usize)| {
        let (va, vb) = (values[ja * nx + ia], values[jb * nx + ib]);
        let t = (level - va) / (vb - va);
        let (pa, pb) = (node(ia, ja), node(ib, jb));
        (pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1))
    };
    let mut out = Vec::new();
    for iy in 0..ny.saturating_sub(1) {
        for ix in 0..nx.saturating_sub(1) {
            // Corners counter-clockwise from bottom-left; edge k joins corner k and k + 1.
            let corners = [(ix, iy), (ix + 1, iy), (ix + 1, iy + 1), (ix, iy + 1)];
            let v = corners.map(|(i, j)| values[j * nx + i]);
            if v.iter().any(|x| !x.is_finite()) {
                continue;
            }
            let inside = v.map(|x| x >= level);
            // Edge k's crossing (interpolated low index -> high index), if any.
            let edge = |k: usize| {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                (inside[k] != inside[(k + 1) % 4])
                    .then(|| if a.0 + a.1 <= b.0 + b.1 { cross(a, b) } else { cross(b, a) })
            };
            let hits: Vec<(usize, (f64, f64))> = (0..4).filter_map(|k| edge(k).map(|p| (k, p))).collect();
            match hits.as_slice() {
                [(_, p), (_, q)] => out.push([*p, *q]),
                [_, _, _, _] => {
                    let centre_inside = v.iter().sum::<f64>() / 4.0 >= level;
                    // Pairs of edges around the corners cut off by the two segments:
                    // the corners whose state differs from the centre's.
                    let cut = if centre_inside == inside[0] { [1, 3] } else { [0, 2] };
                    for c in cut {
                        let before = (c + 3) % 4;
                        out.push([hits[before].1, hits[c].1]);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// Bin-centre `c_s` values with wall bins (`frac_wall` above [`WALL_BIN_THRESHOLD`]) set to
/// NaN, so contours stop at the channel walls instead of tracing them.
fn masked_concentration(f: &BinnedField) -> Vec<f64> {
    f.c_s.iter().zip(&f.frac_wall).map(|(&c, &w)| if w > WALL_BIN_THRESHOLD { f64::NAN } else { c }).collect()
}

/// Velocity arrows as `[tail, tip]` in `r_c`, centred on the bin centres, skipping wall bins
/// and bins with non-finite velocity; the fastest bin's arrow is `max_len` long (`r_c`).
fn velocity_arrows(f: &BinnedField, max_len: f64) -> Vec<[(f64, f64); 2]> {
    let dx = f.lx / f.nx as f64;
    let dy = f.ly / f.ny as f64;
    let usable = |i: usize| f.frac_wall[i] <= WALL_BIN_THRESHOLD && f.vx[i].is_finite() && f.vy[i].is_finite();
    let v_max = (0..f.vx.len()).filter(|&i| usable(i)).map(|i| f.vx[i].hypot(f.vy[i])).fold(0.0_f64, f64::max);
    if v_max <= 0.0 {
        return Vec::new();
    }
    let scale = max_len / v_max;
    (0..f.vx.len())
        .filter(|&i| usable(i))
        .map(|i| {
            let xc = f.x0 + ((i % f.nx) as f64 + 0.5) * dx;
            let yc = f.y0 + ((i / f.nx) as f64 + 0.5) * dy;
            let (hx, hy) = (0.5 * scale * f.vx[i], 0.5 * scale * f.vy[i]);
            [(xc - hx, yc - hy), (xc + hx, yc + hy)]
        })
        .collect()
}

/// An arrow in pixel coordinates: shaft from `tail` to `tip` and a triangular head.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ArrowShape {
    tail: (f64, f64),
    tip: (f64, f64),
    head: [(f64, f64); 3],
}

/// Arrow from `tail` to `tip` (pixels) with a head of 30% of its length, but at most
/// `max_head` and at least 3 px (never longer than the arrow), and a half-angle of 25
/// degrees; `None` below 1 px.
fn arrow_shape(tail: (f64, f64), tip: (f64, f64), max_head: f64) -> Option<ArrowShape> {
    let (ux, uy) = (tip.0 - tail.0, tip.1 - tail.1);
    let len = ux.hypot(uy);
    if len.is_nan() || len < 1.0 {
        return None;
    }
    let head_len = (0.3 * len).min(max_head).max(3.0).min(len);
    let (ux, uy) = (ux / len, uy / len);
    let (s, c) = 25f64.to_radians().sin_cos();
    let back = |sign: f64| {
        let (rx, ry) = (ux * c - sign * uy * s, sign * ux * s + uy * c);
        (tip.0 - head_len * rx, tip.1 - head_len * ry)
    };
    Some(ArrowShape { tail, tip, head: [tip, back(1.0), back(-1.0)] })
}

/// Contour line width in pixels: about 0.08 `r_c`, at least 1 px.
fn contour_width_px(map: &PixelMap) -> u32 {
    (0.08 * map.px_per_rc).round().max(1.0) as u32
}

/// Nearest pixel of a point given in (fractional) pixel coordinates.
fn round_px(p: (f64, f64)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// Maps positions in `r_c` to pixels, y pointing up in the domain and down in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelMap {
    x0: f64,
    y0: f64,
    px_per_rc: f64,
    height_px: u32,
}

impl PixelMap {
    /// Map for the domain of `f` drawn `width_px` wide, keeping its aspect ratio.
    fn new(f: &BinnedField, width_px: u32) -> Self {
        let px_per_rc = width_px as f64 / f.lx;
        let height_px = (f.ly * px_per_rc).round().max(1.0) as u32;
        PixelMap { x0: f.x0, y0: f.y0, px_per_rc, height_px }
    }

    /// Fractional pixel coordinates of `(x, y)` in `r_c`.
    fn px_f(&self, x: f64, y: f64) -> (f64, f64) {
        let px = (x - self.x0) * self.px_per_rc;
        let py = self.height_px as f64 - (y - self.y0) * self.px_per_rc;
        (px, py)
    }

    /// Nearest pixel of `(x, y)` in `r_c`.
    fn px(&self, x: f64, y: f64) -> (i32, i32) {
        round_px(self.px_f(x, y))
    }

    /// A length `r` in `r_c` as a whole number of pixels, at least 1.
    fn radius_px(&self, r: f64) -> u32 {
        (r * self.px_per_rc).round().max(1.0) as u32
    }
}

/// Checks that `frame` can be drawn `width_px` wide.
fn validate(frame: &Frame, path: &Path, width_px: u32) -> Result<(), RenderError> {
    let f = &frame.field;
    let n = f.nx * f.ny;
    let reason = if width_px < MIN_WIDTH_PX {
        Some(format!("width {width_px} px is below {MIN_WIDTH_PX} px"))
    } else if f.nx == 0 || f.ny == 0 {
        Some(format!("empty field grid {} x {}", f.nx, f.ny))
    } else if !(f.lx > 0.0 && f.ly > 0.0 && f.lx.is_finite() && f.ly.is_finite()) {
        Some(format!("field extents {} x {} are not positive", f.lx, f.ly))
    } else if !(f.x0.is_finite() && f.y0.is_finite()) {
        Some(format!("field origin ({}, {}) is not finite", f.x0, f.y0))
    } else if [f.vx.len(), f.vy.len(), f.c_s.len(), f.frac_wall.len()] != [n; 4] {
        Some(format!(
            "field arrays have lengths vx {}, vy {}, c_s {}, frac_wall {}; expected nx * ny = {n}",
            f.vx.len(),
            f.vy.len(),
            f.c_s.len(),
            f.frac_wall.len()
        ))
    } else if f.ly / f.lx * width_px as f64 > 100_000.0 {
        Some(format!("picture height {} px is too large", f.ly / f.lx * width_px as f64))
    } else {
        None
    };
    match reason {
        Some(reason) => Err(RenderError::InvalidFrame { path: path.to_path_buf(), reason }),
        None => Ok(()),
    }
}

/// Temporary file next to `path` that the picture is rendered to before the rename; it ends
/// in `.png` because the encoder picks the format from the extension.
fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp.png", std::process::id()))
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult = Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

/// Renders `size` pixels with `draw` into a temporary PNG next to `path`, then renames it to
/// `path`. On failure the temporary file is removed.
fn write_png_atomic(path: &Path, size: (u32, u32), draw: impl FnOnce(&Area) -> DrawResult) -> Result<(), RenderError> {
    let tmp = temp_path(path);
    let drawn = {
        let area = BitMapBackend::new(&tmp, size).into_drawing_area();
        draw(&area).and_then(|()| area.present())
    };
    let result = match drawn {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|source| RenderError::Io { path: path.to_path_buf(), source }),
        Err(e) => Err(RenderError::Draw { path: path.to_path_buf(), message: e.to_string() }),
    };
    if result.is_err() {
        // The backend saves on drop even after a failed draw; leave nothing behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Colour bar for [`render_biomass`]: a vertical [`biomass_color`] gradient (low at the
/// bottom) with a black outline, centred in the strip right of `domain_w`.
fn draw_colour_bar(area: &Area, domain_w: u32, width_px: u32, height_px: u32) -> DrawResult {
    let strip = (width_px - domain_w) as i32;
    let (left, right) = (domain_w as i32 + strip / 3, width_px as i32 - strip / 3);
    let (top, bottom) = (height_px as i32 / 10, height_px as i32 * 9 / 10);
    let span = (bottom - top).max(1) as f64;
    for row in top..=bottom {
        let t = (bottom - row) as f64 / span;
        let rect = [(left, row), (right, row + 1)];
        area.draw(&Rectangle::new(rect, biomass_color(t).filled()))?;
    }
    area.draw(&Rectangle::new([(left, top), (right, bottom + 1)], BLACK.stroke_width(1)))
}

/// Writes `label` in the top-left corner, about 0.9 `r_c` high. Text needs a system
/// sans-serif font; where none is found the picture is kept without its caption, so a
/// missing font never makes a run fail.
fn draw_label(area: &Area, label: &str, map: &PixelMap, color: &RGBColor) {
    if label.is_empty() {
        return;
    }
    let size = (0.9 * map.px_per_rc).max(8.0);
    let style = ("sans-serif", size).into_font().color(color);
    let margin = (0.2 * map.px_per_rc).round() as i32;
    let _ = area.draw(&Text::new(label.to_string(), (margin, margin), style));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fresh empty directory under the system temp dir, unique per test and process.
    fn temp_dir(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("biofilm-dpd-render-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Width and height from a PNG's IHDR chunk, after checking the signature.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert!(bytes.len() > 24, "{} too short", path.display());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        (w, h)
    }

    /// Names of the files in `dir`.
    fn file_names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        names
    }

    /// Samples `f` on an nx x ny node grid with spacing (dx, dy) from the origin.
    fn sample(nx: usize, ny: usize, dx: f64, dy: f64, f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
        (0..nx * ny).map(|i| f((i % nx) as f64 * dx, (i / nx) as f64 * dy)).collect()
    }

    /// Synthetic channel: walls 1 r_c thick below y = 0 and above y = 20 in a 50 x 22
    /// domain, a half-disc biofilm mound of radius 5 centred at (15, 0), particles on a
    /// square lattice of the given spacing, parabolic flow and a `c_s` that is zero in the
    /// mound and rises to 1 over 8 r_c away from it. Bins are `bin` r_c wide.
    fn synthetic_frame(spacing: f64, bin: f64) -> Frame {
        let (lx, ly, x0, y0) = (50.0, 22.0, 0.0, -1.0);
        let mound = |x: f64, y: f64| (x - 15.0).hypot(y) - 5.0;
        let mut particles = Vec::new();
        let (mx, my) = ((lx / spacing) as usize, (ly / spacing) as usize);
        for j in 0..my {
            for i in 0..mx {
                let x = x0 + (i as f64 + 0.5) * spacing;
                let y = y0 + (j as f64 + 0.5) * spacing;
                let kind = if !(0.0..=20.0).contains(&y) {
                    Kind::Wall
                } else if mound(x, y) < 0.0 {
                    Kind::Biofilm
                } else {
                    Kind::Fluid
                };
                let c_b = (1.0 + mound(x, y) / 2.0).max(0.0);
                particles.push(ParticleView { x, y, kind, c_b });
            }
        }
        let (nx, ny) = ((lx / bin) as usize, (ly / bin) as usize);
        let (mut vx, mut vy, mut c_s, mut frac_wall) = (vec![], vec![], vec![], vec![]);
        for iy in 0..ny {
            for ix in 0..nx {
                let x = x0 + (ix as f64 + 0.5) * bin;
                let y = y0 + (iy as f64 + 0.5) * bin;
                let inside = (y + 0.5 * bin).min(20.0) - (y - 0.5 * bin).max(0.0);
                let wall = 1.0 - inside.max(0.0) / bin;
                let d = mound(x, y);
                let u = if wall > 0.5 || d < 0.0 { 0.0 } else { y * (20.0 - y) / 100.0 };
                vx.push(u);
                vy.push(if d < 2.0 && d > 0.0 { 0.2 * u } else { 0.0 });
                c_s.push((d / 8.0).clamp(0.0, 1.0));
                frac_wall.push(wall);
            }
        }
        Frame {
            particles,
            field: BinnedField { nx, ny, x0, y0, lx, ly, vx, vy, c_s, frac_wall },
            label: "t = 120, k4 = 2.0, g = 0.02".to_string(),
        }
    }

    #[test]
    fn linear_field_segments_lie_on_iso_line() {
        let (nx, ny, dx, dy) = (23, 17, 0.7, 0.45);
        let f = |x: f64, y: f64| 0.3 * x - 0.8 * y + 0.1;
        let values = sample(nx, ny, dx, dy, f);
        for level in [-5.0, -2.34, 0.0, 1.0, 3.3] {
            let segs = contour_segments(&values, nx, ny, 0.0, 0.0, dx, dy, level);
            assert!(!segs.is_empty(), "level {level}");
            for p in segs.iter().flatten() {
                assert!((f(p.0, p.1) - level).abs() < 1e-12, "{p:?} off level {level}");
            }
        }
        let none = contour_segments(&values, nx, ny, 0.0, 0.0, dx, dy, 100.0);
        assert!(none.is_empty());
    }

    #[test]
    fn vertical_iso_line_has_full_length() {
        let (nx, ny, dx, dy) = (10, 8, 1.0, 0.5);
        let values = sample(nx, ny, dx, dy, |x, _| x);
        let segs = contour_segments(&values, nx, ny, 2.0, 1.0, dx, dy, 4.3);
        let len: f64 = segs.iter().map(|[a, b]| (b.0 - a.0).hypot(b.1 - a.1)).sum();
        assert_eq!(segs.len(), ny - 1);
        assert!((len - (ny - 1) as f64 * dy).abs() < 1e-12);
        assert!(segs.iter().flatten().all(|p| (p.0 - 6.3).abs() < 1e-12));
    }

    #[test]
    fn radial_field_gives_closed_circle() {
        let (n, h, r) = (41, 0.1, 1.27); // 1.3 would hit nodes: 5-12-13 triangle
        let centre = (2.0, 2.0);
        let dist = |x: f64, y: f64| (x - centre.0).hypot(y - centre.1);
        let values = sample(n, n, h, h, dist);
        let segs = contour_segments(&values, n, n, 0.0, 0.0, h, h, r);
        assert!(segs.len() > 40);
        // Chord interpolation of r along an edge errs by at most about h^2 / (2 r).
        for p in segs.iter().flatten() {
            assert!((dist(p.0, p.1) - r).abs() < h * h / r, "{p:?}");
        }
        // Closed and continuous: every endpoint is shared by exactly two segments.
        let ends: Vec<(f64, f64)> = segs.iter().flatten().copied().collect();
        for p in &ends {
            assert_eq!(ends.iter().filter(|q| *q == p).count(), 2, "{p:?}");
        }
        let perimeter: f64 = segs.iter().map(|[a, b]| (b.0 - a.0).hypot(b.1 - a.1)).sum();
        assert!((perimeter / (2.0 * std::f64::consts::PI * r) - 1.0).abs() < 0.01);
    }

    #[test]
    fn saddle_follows_cell_mean() {
        // Corners (0,0) and (1,1) high, (1,0) and (0,1) low.
        let joined = contour_segments(&[1.0, 0.0, 0.0, 1.2], 2, 2, 0.0, 0.0, 1.0, 1.0, 0.5);
        let split = contour_segments(&[1.0, 0.0, 0.0, 0.8], 2, 2, 0.0, 0.0, 1.0, 1.0, 0.55);
        assert_eq!(joined.len(), 2);
        assert_eq!(split.len(), 2);
        // Mean above the level: the low corners (1,0) and (0,1) are cut off, so each
        // segment joins the bottom edge to the right edge or the top edge to the left edge.
        let touches = |s: &[(f64, f64); 2], f: &dyn Fn((f64, f64)) -> bool| f(s[0]) || f(s[1]);
        for s in &joined {
            let bottom_right = touches(s, &|p| p.1 == 0.0) && touches(s, &|p| p.0 == 1.0);
            let top_left = touches(s, &|p| p.1 == 1.0) && touches(s, &|p| p.0 == 0.0);
            assert!(bottom_right || top_left, "{s:?}");
        }
        // Mean below: the high corners (0,0) and (1,1) are cut off.
        for s in &split {
            let bottom_left = touches(s, &|p| p.1 == 0.0) && touches(s, &|p| p.0 == 0.0);
            let top_right = touches(s, &|p| p.1 == 1.0) && touches(s, &|p| p.0 == 1.0);
            assert!(bottom_left || top_right, "{s:?}");
        }
    }

    #[test]
    fn missing_data_cells_are_skipped() {
        let mut values = sample(3, 2, 1.0, 1.0, |x, _| x);
        values[2] = f64::NAN;
        let segs = contour_segments(&values, 3, 2, 0.0, 0.0, 1.0, 1.0, 1.5);
        assert!(segs.is_empty());
        let segs = contour_segments(&values, 3, 2, 0.0, 0.0, 1.0, 1.0, 0.5);
        assert_eq!(segs, vec![[(0.5, 0.0), (0.5, 1.0)]]);
    }

    #[test]
    fn colours_stay_distinct_in_greyscale() {
        let (w, f, b) = (luminance(WALL_COLOR), luminance(FLUID_COLOR), luminance(BIOFILM_COLOR));
        assert!(w + 60.0 < f && f + 40.0 < b, "{w} {f} {b}");
        let lum: Vec<f64> = (0..=100).map(|i| luminance(biomass_color(i as f64 / 100.0))).collect();
        assert!(lum.windows(2).all(|p| p[1] > p[0]), "{lum:?}");
        assert!(lum[100] - lum[0] > 120.0);
        assert_eq!(biomass_color(f64::NAN), biomass_color(0.0));
        assert_eq!(biomass_color(2.0), BIOMASS_STOPS[3]);
    }

    #[test]
    fn arrows_scale_to_longest() {
        let frame = synthetic_frame(1.0, 1.0);
        let arrows = velocity_arrows(&frame.field, 3.0);
        let longest = arrows.iter().map(|[a, b]| (b.0 - a.0).hypot(b.1 - a.1)).fold(0.0, f64::max);
        assert!((longest - 3.0).abs() < 1e-12);
        // Wall bins (the bottom and top rows of 22) carry no arrows.
        assert_eq!(arrows.len(), 50 * 20);
        let shape = arrow_shape((0.0, 0.0), (10.0, 0.0), 5.0).unwrap();
        assert!(shape.head.iter().all(|p| p.0 <= 10.0 && p.0 >= 6.9));
        let long = arrow_shape((0.0, 0.0), (100.0, 0.0), 5.0).unwrap();
        assert!(long.head.iter().all(|p| p.0 <= 100.0 && p.0 >= 95.0));
        assert!(arrow_shape((0.0, 0.0), (0.5, 0.0), 5.0).is_none());
    }

    #[test]
    fn renders_png_of_expected_size_atomically() {
        let dir = temp_dir("frame");
        let frame = synthetic_frame(1.0, 2.0);
        assert!(frame.particles.len() > 500);
        let path = dir.join("frame.png");
        render_frame(&frame, &path, 400).unwrap();
        assert_eq!(png_size(&path), (400, 176));
        let bio = dir.join("biomass.png");
        render_biomass(&frame, &bio, 400).unwrap();
        let domain_w = biomass_domain_width(400);
        let h = (22.0 * domain_w as f64 / 50.0).round() as u32;
        assert_eq!(png_size(&bio), (400, h));
        assert_eq!(file_names(&dir), vec!["biomass.png", "frame.png"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_input_is_reported_with_path() {
        let dir = temp_dir("bad");
        let mut frame = synthetic_frame(2.0, 2.0);
        frame.field.c_s.pop();
        let path = dir.join("bad.png");
        let err = render_frame(&frame, &path, 200).unwrap_err();
        assert!(matches!(err, RenderError::InvalidFrame { .. }));
        assert!(err.to_string().contains("bad.png"), "{err}");
        let missing = dir.join("no-such-dir").join("x.png");
        let err = render_frame(&synthetic_frame(2.0, 2.0), &missing, 200).unwrap_err();
        assert!(err.to_string().contains("x.png"), "{err}");
        assert!(file_names(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Writes `sample.png` and `sample_biomass.png` (density 4 per r_c^2, 2 r_c bins) to the
    /// directory in `RENDER_SAMPLE_DIR`, for looking at: run with `--ignored`.
    #[test]
    #[ignore]
    fn write_sample_pngs() {
        let dir = PathBuf::from(std::env::var("RENDER_SAMPLE_DIR").unwrap());
        let frame = synthetic_frame(0.5, 2.0);
        render_frame(&frame, &dir.join("sample.png"), 1200).unwrap();
        render_biomass(&frame, &dir.join("sample_biomass.png"), 1200).unwrap();
    }
}
