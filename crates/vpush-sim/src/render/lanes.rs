//! The rasteriser's spans, eight pixels at a time in AVX2 lanes.
//!
//! A span's pixels each interpolate 1/z, invert it and test the depth buffer: the same few operations for every
//! pixel, and as scalar code a division and a branch each. Here each lane is a pixel and does the scalar loop's
//! arithmetic in its order (a product and a sum, no fused multiply-add; an IEEE division), with the depth test
//! as a mask, so every depth and label written is the scalar loop's, bit for bit; a test holds the two
//! together. Without AVX2, or off x86-64, the scalar loop runs.
//!
//! One of the five modules of vpush with `unsafe` code (with `vpush-learn`'s SIMD dispatch and dense products, `vpush-views`' ray
//! lanes and `vpush-map`'s pixel lanes): a function compiled for AVX2 may be called only once the CPU is known
//! to have it. The vectors are loaded from and stored to slices through `bytemuck`, so no pointer is read.
#![allow(unsafe_code)]

use vpush_core::cpu::has_avx2;

use super::raster::Edge;
use super::Readout;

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

/// The spans of eight consecutive rows of one triangle, found as the rasteriser's `row_span` finds each (its
/// edges' functions at the rows' centres, the bounds of the span, 1/z's offset), a lane per row: a
/// triangle's per-row setup (three divisions and the edges' bounds), the band loop's work, was two thirds of a
/// render in the oracle's step at 320 x 240 (perf), where tall thin triangles (the cylinders' sides) cover a
/// pixel or two per row.
pub(super) struct RowSpans {
    first: [i32; 8],
    last: [i32; 8],
    b_iz: [f32; 8],
    /// A bit per row that has a span.
    kept: u32,
}

impl RowSpans {
    /// Rows `v0..v0 + 8` of the triangle of `edges`, corner depths `inv_z` and twice the area `area`, in an
    /// image `width` pixels wide. Only where the CPU has AVX2 (`lanes_supported`); without, no row has a span.
    #[inline]
    pub(super) fn of(
        edges: &[Edge; 3],
        inv_z: &[f32; 3],
        area: f32,
        v0: usize,
        width: usize,
    ) -> Self {
        #[cfg(target_arch = "x86_64")]
        if lanes_supported() {
            // SAFETY: the CPU has AVX2, the only feature the lanes are compiled for.
            return unsafe { avx2::row_spans(edges, inv_z, area, v0, width) };
        }
        let _ = (edges, inv_z, area, v0, width);
        Self {
            first: [0; 8],
            last: [0; 8],
            b_iz: [0.0; 8],
            kept: 0,
        }
    }

    /// Row `j`'s span: its first and last pixel and 1/z's offset, or None.
    #[inline]
    pub(super) fn row(&self, j: usize) -> Option<(usize, usize, f32)> {
        ((self.kept >> j) & 1 == 1)
            .then(|| (self.first[j] as usize, self.last[j] as usize, self.b_iz[j]))
    }
}

/// The read-out of a drawn band ([`Readout::read_band`]) in groups of eight pixels; returns the pixels done (none
/// without AVX2), the rest left to the scalar loop.
pub(super) fn read_out_in_lanes(readout: &Readout, depth: &mut [f32], labels: &mut [u16]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if lanes_supported() {
        // SAFETY: the CPU has AVX2, the only feature the lanes are compiled for.
        return unsafe { avx2::read_out(readout, depth, labels) };
    }
    let _ = (readout, depth, labels);
    0
}

/// Whether spans fill in lanes on this CPU.
pub(super) fn lanes_supported() -> bool {
    has_avx2()
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use vpush_core::cpu::avx2::narrow_mask as narrow;

    use super::{Edge, Readout, RowSpans, Span};
    use crate::LABEL_ROBOT;
    use vpush_map::LABEL_NONE;

    const LANES: usize = 8;

    /// `x.floor()` of values far below 2^23 in magnitude, exactly (truncation and a correction).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn floor(x: __m256) -> __m256 {
        let t = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(x));
        let above = _mm256_cmp_ps(t, x, _CMP_GT_OQ);
        _mm256_sub_ps(t, _mm256_and_ps(above, _mm256_set1_ps(1.0)))
    }

    /// `x.ceil()` as [`floor`]: `-floor(-x)`, exact (its zero may be -0, which every use takes as 0).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn ceil(x: __m256) -> __m256 {
        let minus = _mm256_set1_ps(-0.0);
        _mm256_xor_ps(floor(_mm256_xor_ps(x, minus)), minus)
    }

    /// [`RowSpans::of`]: `row_span`'s arithmetic in its order, lane by lane. Its `max` and `min` keep the
    /// bound where the candidate is NaN (`max_ps` returns its second operand then, and the bound is never
    /// NaN); the bounds are clamped to `[-1, width + 1]` before their floor and ceil, which keeps every row
    /// that has a span as it is and leaves every other without one.
    #[target_feature(enable = "avx2")]
    pub(super) fn row_spans(
        edges: &[Edge; 3],
        inv_z: &[f32; 3],
        area: f32,
        v0: usize,
        width: usize,
    ) -> RowSpans {
        let set = _mm256_set1_ps;
        let offsets = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        // `v as f32 + 0.5` of each lane's row: exact, rows are far below 2^24.
        let py = _mm256_add_ps(_mm256_add_ps(set(v0 as f32), offsets), set(0.5));
        let zero = _mm256_setzero_ps();
        let (mut lo, mut hi, mut b_iz, mut none) = (zero, set(width as f32), zero, zero);
        for (e, iz) in edges.iter().zip(inv_z) {
            let eb = _mm256_add_ps(
                _mm256_mul_ps(set(e.dx), _mm256_sub_ps(py, set(e.ay))),
                set(e.c),
            );
            b_iz = _mm256_add_ps(b_iz, _mm256_mul_ps(eb, set(*iz)));
            let ratio = || _mm256_div_ps(_mm256_xor_ps(eb, set(-0.0)), set(e.ea));
            if e.ea > 0.0 {
                lo = _mm256_max_ps(_mm256_sub_ps(ratio(), set(1e-4)), lo);
            } else if e.ea < 0.0 {
                hi = _mm256_min_ps(_mm256_add_ps(ratio(), set(1e-4)), hi);
            } else {
                none = _mm256_or_ps(none, _mm256_cmp_ps(eb, zero, _CMP_LT_OQ));
            }
        }
        let w = width as f32;
        let first = _mm256_max_ps(
            ceil(_mm256_sub_ps(_mm256_min_ps(lo, set(w + 1.0)), set(0.5))),
            zero,
        );
        let last = floor(_mm256_sub_ps(_mm256_max_ps(hi, set(-1.0)), set(0.5)));
        none = _mm256_or_ps(none, _mm256_cmp_ps(last, zero, _CMP_LT_OQ));
        let last = _mm256_min_ps(last, set(w - 1.0));
        none = _mm256_or_ps(none, _mm256_cmp_ps(first, last, _CMP_GT_OQ));
        let b_iz = _mm256_div_ps(b_iz, set(area));
        RowSpans {
            first: bytemuck::cast(_mm256_cvttps_epi32(first)),
            last: bytemuck::cast(_mm256_cvttps_epi32(last)),
            b_iz: bytemuck::cast(b_iz),
            kept: !(_mm256_movemask_ps(none) as u32) & 0xff,
        }
    }

    /// [`super::read_out_in_lanes`]: the scalar read-out's tests as masks, in its order (beyond the far plane,
    /// then the robot, then too near), with its comparisons, which are false for NaN as its branches are.
    #[target_feature(enable = "avx2")]
    pub(super) fn read_out(readout: &Readout, depth: &mut [f32], labels: &mut [u16]) -> usize {
        let (far, near) = (
            _mm256_set1_ps(readout.far_m),
            _mm256_set1_ps(readout.min_range_m),
        );
        let zero = _mm256_setzero_ps();
        let (robot, none) = (
            _mm_set1_epi16(LABEL_ROBOT as i16),
            _mm_set1_epi16(LABEL_NONE as i16),
        );
        let n = depth.len().min(labels.len()) / LANES * LANES;
        for u in (0..n).step_by(LANES) {
            let d: __m256 =
                bytemuck::pod_read_unaligned(bytemuck::cast_slice(&depth[u..u + LANES]));
            let l: __m128i =
                bytemuck::pod_read_unaligned(bytemuck::cast_slice(&labels[u..u + LANES]));
            let beyond = _mm256_cmp_ps(d, far, _CMP_GT_OQ);
            let d = _mm256_andnot_ps(beyond, d);
            let l = _mm_blendv_epi8(l, none, narrow(beyond));
            let is_robot = _mm_cmpeq_epi16(l, robot);
            let too_near = _mm256_and_ps(
                _mm256_cmp_ps(d, zero, _CMP_GT_OQ),
                _mm256_cmp_ps(d, near, _CMP_LT_OQ),
            );
            // The robot's pixels read no depth and keep their label; the others too near read none at all.
            let too_near = _mm_andnot_si128(is_robot, narrow(too_near));
            let cleared = _mm_or_si128(is_robot, too_near);
            let d = _mm256_andnot_ps(_mm256_castsi256_ps(_mm256_cvtepi16_epi32(cleared)), d);
            let l = _mm_blendv_epi8(l, none, too_near);
            bytemuck::cast_slice_mut(&mut depth[u..u + LANES])
                .copy_from_slice(bytemuck::bytes_of(&d));
            bytemuck::cast_slice_mut(&mut labels[u..u + LANES])
                .copy_from_slice(bytemuck::bytes_of(&l));
        }
        n
    }

    /// Fills the span in groups of eight pixels from `span.first`, the last group masked where the row holds
    /// eight pixels from it; returns the first pixel not done.
    #[target_feature(enable = "avx2")]
    pub(super) fn fill(span: &Span, depth_row: &mut [f32], label_row: &mut [u16]) -> usize {
        let (a, b) = (_mm256_set1_ps(span.a_iz), _mm256_set1_ps(span.b_iz));
        let offsets = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
        let (zero, one) = (_mm256_setzero_ps(), _mm256_set1_ps(1.0));
        let label = _mm_set1_epi16(span.label as i16);
        let row_len = depth_row.len();
        // The pixels `u..u + 8` of the span, those of `in_span` (a mask).
        let mut group = |u: usize, pixel: __m256, in_span: __m256| {
            // `u as f32 + 0.5` of each lane's pixel: u is far below 2^24, so u + k as a float is exact.
            let centre = _mm256_add_ps(pixel, _mm256_set1_ps(0.5));
            let inv_z = _mm256_add_ps(_mm256_mul_ps(a, centre), b);
            let z = _mm256_div_ps(one, inv_z);
            let depth: __m256 =
                bytemuck::pod_read_unaligned(bytemuck::cast_slice(&depth_row[u..u + LANES]));
            // Both comparisons are false for NaN, as the scalar loop writes nothing for a NaN 1/z.
            let nearer = _mm256_and_ps(
                in_span,
                _mm256_and_ps(
                    _mm256_cmp_ps(inv_z, zero, _CMP_GT_OQ),
                    _mm256_cmp_ps(z, depth, _CMP_LT_OQ),
                ),
            );
            if _mm256_testz_ps(nearer, nearer) == 0 {
                let depth = _mm256_blendv_ps(depth, z, nearer);
                bytemuck::cast_slice_mut(&mut depth_row[u..u + LANES])
                    .copy_from_slice(bytemuck::bytes_of(&depth));
                let mask16 = narrow(nearer);
                let labels: __m128i =
                    bytemuck::pod_read_unaligned(bytemuck::cast_slice(&label_row[u..u + LANES]));
                let labels = _mm_blendv_epi8(labels, label, mask16);
                bytemuck::cast_slice_mut(&mut label_row[u..u + LANES])
                    .copy_from_slice(bytemuck::bytes_of(&labels));
            }
        };
        let all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
        let mut u = span.first;
        while u + LANES <= span.last + 1 {
            let pixel = _mm256_add_ps(_mm256_set1_ps(u as f32), offsets);
            group(u, pixel, all);
            u += LANES;
        }
        // The span's last pixels, fewer than eight, as one group whose lanes past `last` keep what they hold,
        // where the row has eight pixels from `u`.
        if u <= span.last && u + LANES <= row_len {
            let pixel = _mm256_add_ps(_mm256_set1_ps(u as f32), offsets);
            let in_span = _mm256_cmp_ps(pixel, _mm256_set1_ps(span.last as f32), _CMP_LE_OQ);
            group(u, pixel, in_span);
            u = span.last + 1;
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_read_out_in_lanes_is_the_scalar_read_out_bit_for_bit() {
        if !lanes_supported() {
            return;
        }
        let readout = Readout {
            far_m: 2.0,
            min_range_m: 0.1,
        };
        // Depths at and around both limits, none, NaN and infinity, under the robot's label and others.
        let depths = [
            0.0,
            -0.0,
            0.05,
            0.1,
            0.1000001,
            0.5,
            1.9999999,
            2.0,
            2.0000002,
            7.0,
            f32::INFINITY,
            f32::NAN,
        ];
        let labels = [vpush_map::LABEL_NONE, crate::LABEL_ROBOT, 1, 7];
        let n = 8 * 60 + 5;
        let depth: Vec<f32> = (0..n)
            .map(|i| depths[(i * 7 + i / 13) % depths.len()])
            .collect();
        let label: Vec<u16> = (0..n)
            .map(|i| labels[(i * 5 + i / 11) % labels.len()])
            .collect();
        let run = |lanes: bool| {
            let (mut d, mut l) = (depth.clone(), label.clone());
            readout.read_band(&mut d, &mut l, lanes);
            (d.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), l)
        };
        let scalar = run(false);
        assert_eq!(run(true), scalar);
        // Every case was met: each kind of pixel both cleared and kept.
        let robot_cleared = (0..n)
            .filter(|&i| label[i] == crate::LABEL_ROBOT && scalar.0[i] == 0)
            .count();
        let near_cleared = (0..n)
            .filter(|&i| depth[i] == 0.05 && label[i] != crate::LABEL_ROBOT)
            .count();
        assert!(robot_cleared > 10 && near_cleared > 10);
        assert!(scalar
            .1
            .iter()
            .zip(&label)
            .any(|(after, before)| after != before));
    }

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
