//! What the explicit SIMD loops share: run-time detection of AVX-512 (and of PREFETCHW, for
//! `state::claim_for_writing`), the [`Instructions`] that a kernel compiled several times runs
//! in, and the minimum image in AVX-512 vectors. Every SIMD loop has a
//! scalar twin with the same IEEE arithmetic, used where the CPU lacks the instructions, and a
//! test that both give the same bits.

/// Whether the CPU has AVX-512F and AVX-512VL (checked once).
#[cfg(target_arch = "x86_64")]
pub fn avx512_available() -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVAILABLE.get_or_init(|| std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl"))
}

/// An instruction set that a kernel compiled several times runs in. Each is the same IEEE
/// arithmetic in registers of another width (Rust never fuses multiply-adds), so each gives the
/// same bits; a run's pair pass runs in [`Self::widest`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Instructions {
    /// What every CPU of the target has (SSE2 on x86-64).
    Portable,
    /// AVX2: 256-bit registers.
    Avx2,
    /// AVX-512 F, DQ, VL and BW: 512-bit registers, mask registers and compress.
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
                    sets.push(Self::Avx512);
                }
            }
            sets
        })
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
/// = -l / 2 (precomputed). The arithmetic of [`crate::engine::domain::Domain::image_x`]: d - l where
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
