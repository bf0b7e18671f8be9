//! Counter-based random numbers for pair noise, and seeded stateful streams for set-up.
//!
//! Pair noise must not depend on thread count or storage order, so it is a pure function of
//! (seed, stream, step, min id, max id), evaluated with the Philox4x32-10 block function of
//! Salmon et al. (SC'11) as implemented by `rand_philox`. The same scheme is used by HOOMD-blue
//! for DPD. Set-up randomness (initial positions, velocities, inoculation sites) comes from
//! ChaCha8 seeded from (seed, stream), drawn in a fixed serial order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The registry of random streams: each use of randomness in the code has its own stream so that
/// no two uses are correlated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Stream {
    /// Pair noise: one Philox block per pair and step, whose word 0 is the random force of
    /// Eq. (18) and word 1 the fluctuating substrate exchange of Eq. (19) (independent words of
    /// one block, so one evaluation serves both).
    PairNoise = 1,
    /// Initial particle positions.
    InitPositions = 3,
    /// Initial Maxwell-Boltzmann velocities.
    InitVelocities = 4,
    /// Choice of the inoculation sites on the substratum.
    Inoculation = 5,
    /// Pair noise during the relaxation that builds the frozen wall structure.
    WallPreparation = 6,
}

/// sqrt(3): a uniform variable on [-sqrt(3), sqrt(3)] has unit variance.
const SQRT_3: f64 = 1.732_050_807_568_877_2;

/// Philox key for a run seed: the 64-bit seed split into two 32-bit words.
#[inline]
fn key(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// Four independent uniform 32-bit words for the unordered pair {id_a, id_b} at `step`.
///
/// The counter is (min id, max id, step low word, stream and step high bits), so the words are the
/// same whichever particle of the pair asks and whatever order the particles are stored in.
#[inline]
pub fn pair_words(seed: u64, stream: Stream, step: u64, id_a: u32, id_b: u32) -> [u32; 4] {
    let (lo, hi) = if id_a < id_b { (id_a, id_b) } else { (id_b, id_a) };
    let ctr = [lo, hi, step as u32, ((stream as u32) << 24) | ((step >> 32) as u32 & 0x00ff_ffff)];
    rand_philox::philox4x32_10(ctr, key(seed))
}

/// Pairs whose noise words [`pair_words_lanes`] evaluates together.
pub const LANES: usize = 16;

/// Philox4x32 round multipliers and key increments (Salmon et al. 2011; Random123).
const PHILOX_M: [u32; 2] = [0xD251_1F53, 0xCD9E_8D57];
const PHILOX_W: [u32; 2] = [0x9E37_79B9, 0xBB67_AE85];

/// Words 0 and 1 of [`pair_words`] for `LANES` pairs at once, the pair of lane l being
/// {`lo[l]`, `hi[l]`} with `lo[l] < hi[l]`: the same Philox4x32-10 block function, written over
/// arrays of lanes so that the compiler evaluates the lanes in SIMD registers. `rand_philox`
/// offers only the one-block function for arbitrary counters; the tests check this against it
/// bit for bit.
#[inline(always)]
pub fn pair_words_lanes(
    seed: u64,
    stream: Stream,
    step: u64,
    lo: &[u32; LANES],
    hi: &[u32; LANES],
) -> [[u32; LANES]; 2] {
    let mut key = key(seed);
    let mut c0 = *lo;
    let mut c1 = *hi;
    let mut c2 = [step as u32; LANES];
    let mut c3 = [((stream as u32) << 24) | ((step >> 32) as u32 & 0x00ff_ffff); LANES];
    for round in 0..10 {
        if round > 0 {
            key[0] = key[0].wrapping_add(PHILOX_W[0]);
            key[1] = key[1].wrapping_add(PHILOX_W[1]);
        }
        let mut n = [[0u32; LANES]; 4];
        for l in 0..LANES {
            let p0 = u64::from(c0[l]) * u64::from(PHILOX_M[0]);
            let p1 = u64::from(c2[l]) * u64::from(PHILOX_M[1]);
            n[0][l] = (p1 >> 32) as u32 ^ c1[l] ^ key[0];
            n[1][l] = c2[l].wrapping_mul(PHILOX_M[1]);
            n[2][l] = (p0 >> 32) as u32 ^ c3[l] ^ key[1];
            n[3][l] = c0[l].wrapping_mul(PHILOX_M[0]);
        }
        [c0, c1, c2, c3] = n;
    }
    [c0, c1]
}

/// A zero-mean, unit-variance random number from one 32-bit word: uniform on
/// [-sqrt(3), sqrt(3)].
///
/// The paper (Eq. 18) asks for a Gaussian; Groot & Warren (1997) showed that a uniform variable
/// with the same first two moments gives the same dynamics, since only the variance enters the
/// fluctuation-dissipation theorem over many steps. The uniform is much cheaper than a Gaussian.
#[inline]
pub fn unit_variance(word: u32) -> f64 {
    // (word + 1/2) / 2^32 lies strictly inside (0, 1) and is symmetric about 1/2.
    let u = (word as f64 + 0.5) * (1.0 / 4_294_967_296.0);
    SQRT_3 * (2.0 * u - 1.0)
}

/// A seeded ChaCha8 generator for the serial set-up stream `stream` of run `seed`.
pub fn setup_rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn pair_words_are_symmetric_in_ids() {
        assert_eq!(pair_words(7, Stream::PairNoise, 12, 3, 9), pair_words(7, Stream::PairNoise, 12, 9, 3));
    }

    #[test]
    fn pair_words_change_with_every_key_part() {
        let base = pair_words(7, Stream::PairNoise, 12, 3, 9);
        assert_ne!(base, pair_words(8, Stream::PairNoise, 12, 3, 9));
        assert_ne!(base, pair_words(7, Stream::WallPreparation, 12, 3, 9));
        assert_ne!(base, pair_words(7, Stream::PairNoise, 13, 3, 9));
        assert_ne!(base, pair_words(7, Stream::PairNoise, 12, 4, 9));
        assert_ne!(base, pair_words(7, Stream::PairNoise, 12, 3, 10));
    }

    /// The lane-batched block function gives the bits of the one-block reference of `rand_philox`,
    /// over ids, steps (including the high step bits) and seeds.
    #[test]
    fn lanes_match_the_reference_block_function() {
        let mut rng = setup_rng(11, Stream::InitPositions);
        for _ in 0..500 {
            let seed: u64 = rng.random();
            let step: u64 = rng.random::<u64>() >> rng.random_range(0..40);
            let lo: [u32; LANES] = std::array::from_fn(|_| rng.random::<u32>() >> 1);
            let hi: [u32; LANES] = std::array::from_fn(|l| lo[l] + 1 + (rng.random::<u32>() >> 2));
            let words = pair_words_lanes(seed, Stream::PairNoise, step, &lo, &hi);
            for l in 0..LANES {
                let reference = pair_words(seed, Stream::PairNoise, step, lo[l], hi[l]);
                assert_eq!([words[0][l], words[1][l]], [reference[0], reference[1]]);
            }
        }
    }

    /// Mean 0 and variance 1 within 5 standard errors over 10^6 pairs; the standard error of the
    /// variance of a uniform variable is sqrt((9/5 - 1) / n).
    #[test]
    fn unit_variance_has_zero_mean_and_unit_variance() {
        let n = 1_000_000u32;
        let (mut s1, mut s2) = (0.0, 0.0);
        for k in 0..n {
            let xi = unit_variance(pair_words(42, Stream::PairNoise, 5, k, k + 1)[0]);
            s1 += xi;
            s2 += xi * xi;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        let se_mean = (1.0 / n as f64).sqrt();
        let se_var = (0.8 / n as f64).sqrt();
        assert!(mean.abs() < 5.0 * se_mean, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * se_var, "variance {var}");
    }
}
