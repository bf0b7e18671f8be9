//! 64-bit fixed-point sums (resolution 2^-40): integer addition is exact and associative, so
//! sums of per-pair and per-particle terms are the same bits in any order, on any number of
//! threads.

use crate::engine::rng::LANES;

/// Fixed-point scale for per-particle sums: 2^40, exact under multiplication.
pub const FIXED_SCALE: f64 = 1_099_511_627_776.0;

/// `v` in fixed point (truncated towards zero).
#[inline]
pub fn to_fixed(v: f64) -> i64 {
    (v * FIXED_SCALE) as i64
}

/// 1.5 * 2^52: adding it to an integer-valued f64 of magnitude below 2^51 puts the integer in the
/// low mantissa bits exactly.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// [`to_fixed`] of every lane, bit for bit, in arithmetic that SIMD units have (x86 before
/// AVX-512 has no packed f64 -> i64 conversion): truncate, then read the integer from the
/// mantissa after adding [`MAGIC`]. That is exact while |v| 2^40 < 2^51 (|v| < 2048, far beyond
/// any pair force or exchange rate of a healthy run); otherwise, or for NaN, every lane is
/// converted by [`to_fixed`] itself.
#[inline(always)]
pub fn to_fixed_lanes(v: &[f64; LANES]) -> [i64; LANES] {
    let mut out = [0i64; LANES];
    let mut exact = true;
    for l in 0..LANES {
        let t = (v[l] * FIXED_SCALE).trunc();
        exact &= t.abs() < 2_251_799_813_685_248.0;
        out[l] = (t + MAGIC).to_bits() as i64 - MAGIC.to_bits() as i64;
    }
    if !exact {
        for l in 0..LANES {
            out[l] = to_fixed(v[l]);
        }
    }
    out
}

/// Scale of the fine fixed point of budget sums: 2^80 (i128), so that one term of magnitude
/// up to 2^47 is held to 2^-80, far below the rounding of the f64 budget it is added to.
const FINE_SCALE: f64 = 1_208_925_819_614_629_174_706_176.0;

/// `v` in the fine fixed point of budget sums (rounded to nearest): exact sums of budget terms
/// that are the same in any order and chunking.
#[inline]
pub fn to_fine(v: f64) -> i128 {
    (v * FINE_SCALE).round() as i128
}

/// A fine fixed-point sum as f64.
#[inline]
pub fn from_fine(sum: i128) -> f64 {
    sum as f64 / FINE_SCALE
}
