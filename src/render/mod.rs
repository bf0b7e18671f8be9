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
use plotters::style::text_anchor::{HPos, Pos, VPos};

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
/// a colour bar (low at the bottom, ticked in c_b from 0 to that maximum, labelled `c_b`) sits
/// to the right of the domain, whose outline is drawn in grey. The picture is `width_px` wide,
/// the domain taking [`biomass_domain_width`] of it.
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
        draw_colour_bar(area, domain_w, width_px, map.height_px, c_max, &map)?;
        draw_label(area, &frame.label, &map, &BLACK);
        Ok(())
    })
}

/// Width in pixels of the domain part of a [`render_biomass`] picture `width_px` wide; the
/// rest holds the colour bar.
pub fn biomass_domain_width(width_px: u32) -> u32 {
    width_px - (width_px / 8).max(24)
}

/// Tick values of the biomass colour bar for a frame whose largest c_b is `c_max`: the multiples
/// of a 1-2-5 step from 0 up to `c_max`, 3 to 6 of them; just 0 when `c_max` is not positive.
pub fn colour_bar_ticks(c_max: f64) -> Vec<f64> {
    if !(c_max > 0.0 && c_max.is_finite()) {
        return vec![0.0];
    }
    let magnitude = 10f64.powf((c_max / 4.0).log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| c_max / s <= 5.0 + 1e-9)
        .expect("10 x magnitude > c_max / 4 always fits");
    (0..).map(|k| k as f64 * step).take_while(|t| *t <= c_max * (1.0 + 1e-9)).collect()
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
/// bottom) with a black outline in the strip right of `domain_w`, ticks at
/// [`colour_bar_ticks`] of `c_max` with their values, and the label `c_b` above it. Text needs
/// a font as in [`draw_label`]; without one the bar keeps its ticks.
fn draw_colour_bar(
    area: &Area,
    domain_w: u32,
    width_px: u32,
    height_px: u32,
    c_max: f64,
    map: &PixelMap,
) -> DrawResult {
    let strip = (width_px - domain_w) as i32;
    let (left, right) = (domain_w as i32 + strip / 6, domain_w as i32 + strip / 6 + (strip / 5).max(4));
    let (top, bottom) = (height_px as i32 / 10, height_px as i32 * 9 / 10);
    let span = (bottom - top).max(1) as f64;
    for row in top..=bottom {
        let t = (bottom - row) as f64 / span;
        let rect = [(left, row), (right, row + 1)];
        area.draw(&Rectangle::new(rect, biomass_color(t).filled()))?;
    }
    area.draw(&Rectangle::new([(left, top), (right, bottom + 1)], BLACK.stroke_width(1)))?;
    let size = (0.7 * map.px_per_rc).clamp(8.0, 0.08 * height_px as f64 + 8.0);
    let tick = (strip / 20).max(3);
    let scale = if c_max > 0.0 && c_max.is_finite() { c_max } else { 1.0 };
    let ticks = colour_bar_ticks(c_max);
    let step = ticks.get(1).copied().unwrap_or(1.0);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    for value in ticks {
        let row = bottom - (value / scale * span).round() as i32;
        area.draw(&PathElement::new([(right, row), (right + tick, row)], BLACK.stroke_width(1)))?;
        let style = ("sans-serif", size).into_font().color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
        let _ = area.draw(&Text::new(format!("{value:.decimals$}"), (right + tick + 3, row), style));
    }
    let style = ("sans-serif", size).into_font().color(&BLACK).pos(Pos::new(HPos::Center, VPos::Bottom));
    let _ = area.draw(&Text::new("c_b".to_string(), ((left + right) / 2, top - 4), style));
    Ok(())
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
mod tests;
