//! What the CPU running vpush can do, asked once in one place by every module that picks vector code at run time
//! (`vpush-learn`'s inference loops, `vpush-views`' ray lanes, `vpush-map`'s pixel lanes).

/// Whether the CPU has AVX2 (always false off x86-64). The standard library caches the answer, so this is one
/// load after the first call.
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}
