//! What the explicit SIMD loops share: run-time detection of AVX-512 (and of PREFETCHW, for
//! `state::claim_for_writing`), the [`Instructions`] that a kernel compiled several times runs
//! in and the choice between those of the pair pass by its time ([`PassInstructions`]), and the
//! minimum image in AVX-512 vectors. Every SIMD loop has a
//! scalar twin with the same IEEE arithmetic, used where the CPU lacks the instructions, and a
//! test that both give the same bits.

use arrayvec::ArrayVec;

/// Whether the CPU has AVX-512F and AVX-512VL (checked once).
#[cfg(target_arch = "x86_64")]
pub fn avx512_available() -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVAILABLE.get_or_init(|| std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl"))
}

/// An instruction set that a kernel compiled several times runs in. Each is the same IEEE
/// arithmetic in registers of another width (Rust never fuses multiply-adds), so each gives the
/// same bits; a run's pair pass takes the faster variant of [`Self::widest`]
/// ([`PassInstructions`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Instructions {
    /// What every CPU of the target has (SSE2 on x86-64).
    Portable,
    /// AVX2: 256-bit registers.
    Avx2,
    /// AVX-512 F, DQ, VL and BW as [`Self::Avx512`], but with the positions at the 8 slots of a
    /// vector that the exchange's test across the periodic x boundary reads read by 8 scalar
    /// loads put together into the vector rather than by one gather: for CPUs whose gathers are
    /// slow. (The rest of the pass reads the particles' records by plain loads in either set.)
    Avx512WithoutGathers,
    /// AVX-512 F, DQ, VL and BW: 512-bit registers, mask registers, compress, and gathers for
    /// the positions of the exchange's test across the periodic x boundary.
    Avx512,
}

impl Instructions {
    /// The widest instruction set the CPU offers.
    pub fn widest() -> Self {
        *Self::available().last().expect("the portable set is always there")
    }

    /// Every instruction set the CPU offers, narrowest first (checked once).
    pub fn available() -> &'static [Self] {
        static AVAILABLE: std::sync::OnceLock<Vec<Instructions>> = std::sync::OnceLock::new();
        AVAILABLE.get_or_init(|| {
            let mut sets = vec![Self::Portable];
            #[cfg(target_arch = "x86_64")]
            {
                if std::is_x86_feature_detected!("avx2") {
                    sets.push(Self::Avx2);
                }
                let dq_bw = std::is_x86_feature_detected!("avx512dq") && std::is_x86_feature_detected!("avx512bw");
                if avx512_available() && dq_bw {
                    sets.push(Self::Avx512WithoutGathers);
                    sets.push(Self::Avx512);
                }
            }
            sets
        })
    }
}

/// The instruction set of the pair pass, chosen by timing the pass itself: where the CPU offers
/// AVX-512, its first passes take turns between [`Instructions::Avx512`] (explicit gathers) and
/// [`Instructions::Avx512WithoutGathers`], and the one whose median time is the smaller is kept.
/// Both give the same bits, so the choice (which may differ from run to run on a noisy machine)
/// changes only the speed.
///
/// Why: the gathers pay where the CPU runs them at their designed speed (a one-thread run 15%
/// faster on the host of session 20, `paper/NOTES.md`), and cost where microcode serialises them, as the
/// mitigation of Gather Data Sampling ("Downfall", 2023) does on Skylake to Ice Lake (a
/// Skylake-SP VM: 17.6-21 ns per gather of 8 doubles; the pass about 16% faster reading one pair
/// at a time, and about 9% faster again with the loads put together into vectors).
/// A micro-benchmark of gathers against scalar loads did not tell the two apart reliably; the
/// pass's own time does. Since session 25 the pass reads positions, velocities, ids, kinds and
/// concentrations from per-worker records by plain loads, so the two sets differ only in the
/// positions that the substrate exchange reads for its test across the periodic x boundary:
/// without substrate they run the same code.
#[derive(Clone, Debug)]
pub struct PassInstructions {
    /// The sets tried in turn (one: nothing to choose).
    candidates: ArrayVec<Instructions, 2>,
    /// Seconds of each timed pass, per candidate.
    seconds: [ArrayVec<f64, TRIAL_PASSES>; 2],
    /// Passes not yet seen of those that run before the timing starts.
    warm_up: usize,
    chosen: Option<Instructions>,
}

/// Timed passes per candidate of [`PassInstructions`].
const TRIAL_PASSES: usize = 16;

/// Passes before [`PassInstructions`] starts timing (the first ones fault in the buffers).
const TRIAL_WARM_UP: usize = 2;

impl PassInstructions {
    /// A trial between the variants of the widest instruction set the CPU offers.
    pub fn new() -> PassInstructions {
        let widest = *Instructions::available().last().expect("the portable set is always there");
        let candidates: ArrayVec<Instructions, 2> = if widest == Instructions::Avx512 {
            [Instructions::Avx512, Instructions::Avx512WithoutGathers].into_iter().collect()
        } else {
            [widest].into_iter().collect()
        };
        Self::among(candidates)
    }

    /// A trial among `candidates` (one or two, each available on the CPU).
    fn among(candidates: ArrayVec<Instructions, 2>) -> PassInstructions {
        let chosen = (candidates.len() == 1).then(|| candidates[0]);
        PassInstructions { candidates, seconds: Default::default(), warm_up: TRIAL_WARM_UP, chosen }
    }

    /// The set for the next pass: the chosen one, or during the trial the candidates in the
    /// order of the Thue-Morse sequence (the parity of the count of timed passes' bits: a, b, b,
    /// a, b, a, a, b, ...), which gives each the same number of passes and, unlike a plain
    /// alternation, no share of the passes that recur with an even period (a rebuild every 4
    /// steps would fall on one set only).
    pub fn next(&self) -> Instructions {
        self.chosen.unwrap_or_else(|| {
            let timed = self.seconds[0].len() + self.seconds[1].len();
            self.candidates[timed.count_ones() as usize % self.candidates.len()]
        })
    }

    /// Records that a pass in `used` (what [`Self::next`] gave) took `seconds`; once every
    /// candidate has [`TRIAL_PASSES`], keeps the one with the smaller median.
    pub fn record(&mut self, used: Instructions, seconds: f64) {
        if self.chosen.is_some() {
            return;
        }
        if self.warm_up > 0 {
            self.warm_up -= 1;
            return;
        }
        let k = self.candidates.iter().position(|&c| c == used).expect("a candidate of the trial");
        if !self.seconds[k].is_full() {
            self.seconds[k].push(seconds);
        }
        if self.seconds.iter().all(|s| s.is_full()) {
            let median = |s: &ArrayVec<f64, TRIAL_PASSES>| {
                let mut s = s.clone();
                s.sort_by(f64::total_cmp);
                0.5 * (s[TRIAL_PASSES / 2 - 1] + s[TRIAL_PASSES / 2])
            };
            let faster = if median(&self.seconds[1]) < median(&self.seconds[0]) { 1 } else { 0 };
            self.chosen = Some(self.candidates[faster]);
        }
    }

    /// The set kept once the trial is over.
    pub fn chosen(&self) -> Option<Instructions> {
        self.chosen
    }
}

impl Default for PassInstructions {
    fn default() -> Self {
        Self::new()
    }
}

/// Whether the CPU has PREFETCHW (CPUID leaf 0x8000_0001, ECX bit 8; checked once).
#[cfg(target_arch = "x86_64")]
pub fn prefetchw_available() -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVAILABLE.get_or_init(|| {
        let (top, features) =
            (std::arch::x86_64::__cpuid(0x8000_0000).eax, std::arch::x86_64::__cpuid(0x8000_0001).ecx);
        top >= 0x8000_0001 && features & (1 << 8) != 0
    })
}

/// Whether the CPU has AVX-512F and AVX-512VL: never off x86-64.
#[cfg(not(target_arch = "x86_64"))]
pub fn avx512_available() -> bool {
    false
}

/// The mask of the first min(`left`, 8) of 8 lanes: those of a group of 8 entries from an index
/// with `left` entries to the end.
#[inline(always)]
pub fn lanes_left(left: usize) -> u8 {
    if left >= 8 { 0xff } else { (1u8 << left) - 1 }
}

/// Calls `body(k, lanes, slots_a, slots_b)` for each group of 8 entries, k = 0, 8, 16, ..., of
/// the slot arrays `a` and `b` (of equal length): `lanes` marks the entries inside the arrays
/// ([`lanes_left`]), and the vectors hold their slots (0 in the lanes past the end).
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512VL.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
#[inline]
pub fn for_each_slot_vector(
    a: &[u32],
    b: &[u32],
    mut body: impl FnMut(usize, std::arch::x86_64::__mmask8, std::arch::x86_64::__m256i, std::arch::x86_64::__m256i),
) {
    use std::arch::x86_64::*;
    assert_eq!(a.len(), b.len(), "two slot arrays of one length");
    let mut k = 0;
    while k < a.len() {
        let lanes = lanes_left(a.len() - k);
        // SAFETY: the masked loads read entries k..len only.
        let (slots_a, slots_b) = unsafe {
            (
                _mm256_maskz_loadu_epi32(lanes, a.as_ptr().add(k) as *const i32),
                _mm256_maskz_loadu_epi32(lanes, b.as_ptr().add(k) as *const i32),
            )
        };
        body(k, lanes, slots_a, slots_b);
        k += 8;
    }
}

/// Minimum image of a separation in a period `l` [r_c], per lane; `half` = l / 2 and `neg_half`
/// = -l / 2 (precomputed). The arithmetic of [`crate::cells::Domain::image_x`]: d - l where
/// d > l / 2, d + l where d < -l / 2, else d.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
pub fn image_avx512(
    d: std::arch::x86_64::__m512d,
    l: std::arch::x86_64::__m512d,
    half: std::arch::x86_64::__m512d,
    neg_half: std::arch::x86_64::__m512d,
) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    let above = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d, half);
    let below = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d, neg_half);
    _mm512_mask_add_pd(_mm512_mask_sub_pd(d, above, d, l), below, d, l)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trial between two sets; which two does not matter to the trial.
    fn trial_of_two() -> (PassInstructions, [Instructions; 2]) {
        let sets = [Instructions::Avx2, Instructions::Portable];
        (PassInstructions::among(sets.into_iter().collect()), sets)
    }

    /// Whichever set is slower, the trial keeps the other, after its warm-up and the timed passes
    /// of both, and passes over one far slower pass of the faster set (a thread descheduled).
    #[test]
    fn the_trial_keeps_the_set_of_the_smaller_median() {
        for slow in 0..2 {
            let (mut trial, sets) = trial_of_two();
            let mut passes = 0;
            while trial.chosen().is_none() {
                let used = trial.next();
                let k = sets.iter().position(|&s| s == used).expect("a candidate");
                let seconds = if k == slow {
                    2.0
                } else if passes == TRIAL_WARM_UP + 3 {
                    100.0
                } else {
                    1.0
                };
                trial.record(used, seconds);
                passes += 1;
                assert!(passes <= TRIAL_WARM_UP + 2 * TRIAL_PASSES, "the trial ends");
            }
            assert_eq!(passes, TRIAL_WARM_UP + 2 * TRIAL_PASSES);
            assert_eq!(trial.chosen(), Some(sets[1 - slow]));
            assert_eq!(trial.next(), sets[1 - slow]);
            trial.record(sets[slow], 0.0);
            assert_eq!(trial.chosen(), Some(sets[1 - slow]), "the choice is kept");
        }
    }

    /// The warm-up passes run in the first set, untimed; then the sets take turns in the
    /// Thue-Morse order, so that passes that recur every 2 or 4 steps fall on both alike. With
    /// one candidate there is nothing to try.
    #[test]
    fn the_trial_warms_up_then_takes_turns_and_one_candidate_needs_none() {
        let (mut trial, [a, b]) = trial_of_two();
        let mut used = Vec::new();
        while trial.chosen().is_none() {
            let set = trial.next();
            trial.record(set, 1.0);
            used.push(set);
        }
        let (warm_up, timed) = used.split_at(TRIAL_WARM_UP);
        assert!(warm_up.iter().all(|&s| s == a));
        assert_eq!(timed[..8], [a, b, b, a, b, a, a, b]);
        for period in [2, 4] {
            for phase in 0..period {
                let on_a = timed.iter().skip(phase).step_by(period).filter(|&&s| s == a).count();
                assert_eq!(2 * on_a, timed.len() / period, "every {period}th pass from {phase} falls on both alike");
            }
        }
        let single = PassInstructions::among([Instructions::Portable].into_iter().collect());
        assert_eq!((single.chosen(), single.next()), (Some(Instructions::Portable), Instructions::Portable));
        let fastest = PassInstructions::new().next();
        assert!(Instructions::available().contains(&fastest));
    }
}
