//! What the CPU running vpush can do, asked once in one place by every module that picks vector code at run time
//! (`vpush-learn`'s inference loops, `vpush-views`' ray lanes, `vpush-map`'s pixel lanes), and the small pieces
//! of vector code those modules share.

/// Whether the CPU has AVX2 (always false off x86-64). The standard library caches the answer, so this is one
/// load after the first call.
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// AVX2 pieces shared by the crates' lanes; callable only from code compiled for AVX2.
#[cfg(target_arch = "x86_64")]
pub mod avx2 {
    use std::arch::x86_64::*;

    /// Eight lanes' masks of 32 bits (each all ones or all zeros) as eight of 16, in order: what selects
    /// eight `u16` (labels, counts) by a comparison of eight `f32`.
    ///
    /// # Safety
    ///
    /// Only for a CPU with AVX2: called from a function compiled for AVX2 (as the lanes' are) it is safe.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn narrow_mask(mask: __m256) -> __m128i {
        let mask = _mm256_castps_si256(mask);
        _mm_packs_epi32(
            _mm256_castsi256_si128(mask),
            _mm256_extracti128_si256::<1>(mask),
        )
    }
}
