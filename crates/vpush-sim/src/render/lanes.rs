//! The rasteriser's spans, eight pixels at a time in AVX2 lanes.
//!
//! A span's pixels each interpolate 1/z, invert it and test the depth buffer: the same few operations for every
//! pixel, and as scalar code a division and a branch each. Here each lane is a pixel and does the scalar loop's
//! arithmetic in its order (a product and a sum, no fused multiply-add; an IEEE division), with the depth test
//! as a mask, so every depth and label written is the scalar loop's, bit for bit; a test holds the two
//! together. Without AVX2, or off x86-64, the scalar loop runs.
//!
//! One of the four modules of vpush with `unsafe` code (with `vpush-learn`'s SIMD dispatch, `vpush-views`' ray
//! lanes and `vpush-map`'s pixel lanes): a function compiled for AVX2 may be called only once the CPU is known
//! to have it. The vectors are loaded from and stored to slices through `bytemuck`, so no pointer is read.
#![allow(unsafe_code)]

use vpush_core::cpu::has_avx2;

/// One triangle's row span: 1/z is `a_iz (u + 0.5) + b_iz` at pixel `u`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Span {
    pub(super) a_iz: f32,
    pub(super) b_iz: f32,
    pub(super) first: usize,
    pub(super) last: usize,
    pub(super) label: u16,
}

impl Span {
    /// Writes the span's depth and label where it is nearer than what the row holds (pixels `first..=last`,
    /// which must lie in the row), eight pixels at a time where the CPU has AVX2 (`lanes`).
    #[inline]
    pub(super) fn fill(&self, depth_row: &mut [f32], label_row: &mut [u16], lanes: bool) {
        let mut u = self.first;
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // SAFETY: `lanes` is true only where `has_avx2` said the CPU has AVX2 (`lanes_supported`).
            u = unsafe { avx2::fill(self, depth_row, label_row) };
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = lanes;
        self.fill_from(u, depth_row, label_row);
    }

    /// The scalar loop from pixel `u` on.
    #[inline]
    fn fill_from(&self, u: usize, depth_row: &mut [f32], label_row: &mut [u16]) {
        for u in u..=self.last {
            let inv_z = self.a_iz * (u as f32 + 0.5) + self.b_iz;
            if inv_z <= 0.0 {
                continue;
            }
            let z = 1.0 / inv_z;
            if z < depth_row[u] {
                depth_row[u] = z;
                label_row[u] = self.label;
            }
        }
    }
}

/// Whether spans fill in lanes on this CPU.
pub(super) fn lanes_supported() -> bool {
    has_avx2()
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::Span;

    const LANES: usize = 8;

    /// Fills whole groups of eight pixels from `span.first`; returns the first pixel not done.
    #[target_feature(enable = "avx2")]
    pub(super) fn fill(span: &Span, depth_row: &mut [f32], label_row: &mut [u16]) -> usize {
        let (a, b) = (_mm256_set1_ps(span.a_iz), _mm256_set1_ps(span.b_iz));
        let offsets = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
        let label = _mm_set1_epi16(span.label as i16);
        let mut u = span.first;
        while u + LANES <= span.last + 1 {
            // `u as f32 + 0.5` of each lane's pixel: u is far below 2^24, so u + k as a float is exact.
            let pixel = _mm256_add_ps(_mm256_set1_ps(u as f32), offsets);
            let centre = _mm256_add_ps(pixel, _mm256_set1_ps(0.5));
            let inv_z = _mm256_add_ps(_mm256_mul_ps(a, centre), b);
            let z = _mm256_div_ps(one, inv_z);
            let depth: __m256 =
                bytemuck::pod_read_unaligned(bytemuck::cast_slice(&depth_row[u..u + LANES]));
            // Both comparisons are false for NaN, as the scalar loop writes nothing for a NaN 1/z.
            let nearer = _mm256_and_ps(
                _mm256_cmp_ps(inv_z, zero, _CMP_GT_OQ),
                _mm256_cmp_ps(z, depth, _CMP_LT_OQ),
            );
            if _mm256_testz_ps(nearer, nearer) == 0 {
                let depth = _mm256_blendv_ps(depth, z, nearer);
                bytemuck::cast_slice_mut(&mut depth_row[u..u + LANES])
                    .copy_from_slice(bytemuck::bytes_of(&depth));
                let mask = _mm256_castps_si256(nearer);
                let mask16 = _mm_packs_epi32(
                    _mm256_castsi256_si128(mask),
                    _mm256_extracti128_si256::<1>(mask),
                );
                let labels: __m128i =
                    bytemuck::pod_read_unaligned(bytemuck::cast_slice(&label_row[u..u + LANES]));
                let labels = _mm_blendv_epi8(labels, label, mask16);
                bytemuck::cast_slice_mut(&mut label_row[u..u + LANES])
                    .copy_from_slice(bytemuck::bytes_of(&labels));
            }
            u += LANES;
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_in_lanes_write_what_the_scalar_loop_writes_bit_for_bit() {
        if !lanes_supported() {
            return;
        }
        let w = 203;
        let mut checked = 0;
        for k in 0..400u32 {
            let h = k.wrapping_mul(2_654_435_761);
            // Slopes of both signs, 1/z crossing zero inside the span, and a row already part drawn.
            let span = Span {
                a_iz: ((h % 2001) as f32 - 1000.0) * 1e-5,
                b_iz: ((h / 2001 % 1000) as f32 - 200.0) * 3e-3,
                first: (h % 97) as usize,
                last: (97 + h / 7 % 106) as usize,
                label: (k % 9) as u16,
            };
            let row: Vec<f32> = (0..w)
                .map(|u| match (u as u32 * 7 + k) % 13 {
                    0 => f32::INFINITY,
                    1 => f32::NAN,
                    _ => 0.2 + (u as u32 * 37 % 101) as f32 * 0.02,
                })
                .collect();
            let labels: Vec<u16> = (0..w).map(|u| (u % 5) as u16 + 20).collect();
            // The span drawn again under another label: its depths tie the row's, and a tie keeps the first.
            let again = Span {
                label: span.label + 100,
                ..span
            };
            let run = |lanes: bool| {
                let (mut d, mut l) = (row.clone(), labels.clone());
                span.fill(&mut d, &mut l, lanes);
                let first = l.clone();
                again.fill(&mut d, &mut l, lanes);
                (d.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), first, l)
            };
            let (scalar, lanes) = (run(false), run(true));
            assert_eq!(lanes, scalar, "span {k}: {span:?}");
            assert_eq!(scalar.1, scalar.2, "span {k}: a tie wrote");
            checked += usize::from(scalar.1 != labels);
        }
        assert!(checked > 300, "{checked} spans wrote something");
    }
}
