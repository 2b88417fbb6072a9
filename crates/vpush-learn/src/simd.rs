//! Wide vector instructions for the plain-Rust inference loops, chosen when the program runs.
//!
//! The crate is built for the baseline x86-64 target (SSE2), so the compiler vectorises the inference loops four
//! lanes wide. [`with_wide_vectors`] runs a loop compiled for AVX2 where the CPU has it. Without FMA: the loops
//! vectorise across independent outputs, each output keeps its own order of additions, so every build rounds
//! alike and results are bit-identical on every machine.
//!
//! One of the five modules of vpush with `unsafe` code (the workspace denies it elsewhere; the others are TQC's
//! dense products, `dense`, the planners' ray lanes, `vpush-views`'s `gain::lockstep`, integration's pixel lanes, `vpush-map`'s
//! `integrate::lanes`, and the rasteriser's span lanes, `vpush-sim`'s `render::lanes`): calling a function compiled for a CPU feature is
//! unsafe until the feature has been detected.
#![allow(unsafe_code)]

/// Runs `f`, compiled for AVX2 when the CPU has it (`f` and what it calls must be `#[inline(always)]` to be
/// compiled so).
#[inline(always)]
pub(crate) fn with_wide_vectors<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if vpush_core::cpu::has_avx2() {
        // SAFETY: the CPU has just been checked for AVX2, the only feature the function enables.
        return unsafe { avx2(f) };
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
