//! The simulation box and the geometry every pair loop shares: the cut-off r_c, the dimension,
//! and the minimum image along each periodic axis.

/// Dimensions of space: the box, the cells and the pair geometry are written per axis, for
/// `Domain<D>`; the particle store and the pass are instantiated for 2.
pub const DIM: usize = 2;

/// The cut-off radius r_c of every pair interaction, the unit of length (reduced DPD units).
pub const R_C: f64 = 1.0;

/// The simulation box: along each axis a the coordinates lie in `[origin[a], origin[a] +
/// length[a])`, periodic or bounded (in the channel: x periodic, the inlet/outlet plane; y bounded
/// by the frozen walls, whose layers lie inside the box).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain<const D: usize = DIM> {
    /// Lowest coordinate along each axis [r_c] (in a channel, y0 is the bottom of the lower wall
    /// layer).
    pub origin: [f64; D],
    /// Box length along each axis [r_c].
    pub length: [f64; D],
    /// Whether each axis is periodic.
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    /// The box of `origin`, `length` and `periodic` per axis.
    pub fn new(origin: [f64; D], length: [f64; D], periodic: [bool; D]) -> Domain<D> {
        Domain { origin, length, periodic }
    }

    /// Minimum-image separation `d` along `axis` [r_c] (the plain difference along a bounded one).
    #[inline]
    pub fn image(&self, axis: usize, d: f64) -> f64 {
        let l = self.length[axis];
        if self.periodic[axis] { min_image(d, l, 0.5 * l) } else { d }
    }

    /// Minimum-image separation along x [r_c].
    #[inline]
    pub fn image_x(&self, dx: f64) -> f64 {
        self.image(0, dx)
    }

    /// Minimum-image separation along y [r_c].
    #[inline]
    pub fn image_y(&self, dy: f64) -> f64 {
        self.image(1, dy)
    }
}

/// Minimum image of a separation `d` in a period `l` with `half` = l / 2 [r_c]: d - l where
/// d > l / 2, d + l where d < -l / 2, else d. Written as two selects, so that it compiles without
/// branches; every pair loop uses this arithmetic (and the SIMD loops its lane-wise copy,
/// [`crate::engine::simd::image_avx512`]).
#[inline(always)]
pub fn min_image(d: f64, l: f64, half: f64) -> f64 {
    let r = if d > half { d - l } else { d };
    if d < -half { d + l } else { r }
}
