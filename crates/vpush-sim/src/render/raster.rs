//! Z-buffer rasterisation of the scene's triangles into a depth and a label image.
//!
//! Depth is exact for planar triangles: 1/z is affine in screen space, so it is interpolated there and inverted
//! per pixel. Pixels are sampled at their centres. Triangles are clipped against the near plane, so a camera
//! inside or behind geometry is handled. Rows are split into bands rendered in parallel; each band walks the
//! triangle list and fills exact spans per row, so the work is per covered pixel, not per pixel times triangle.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use vpush_map::{PinholeIntrinsics, LABEL_NONE};

use super::lanes::{lanes_supported, RowSpans, Span};
use super::Readout;

/// A triangle in image space, ready to fill.
#[derive(Debug)]
struct ScreenTriangle {
    /// 1 / depth at the corners.
    inv_z: [f32; 3],
    /// Twice the signed area (positive).
    area: f32,
    /// What each row's edge functions need that does not depend on the row.
    edges: [Edge; 3],
    /// d(1/z)/dx over the triangle: the same on every row.
    a_iz: f32,
    row_first: usize,
    row_last: usize,
    label: u16,
}

/// Edge k of a triangle, between the two corners other than k: its edge function (the barycentric weight of
/// corner k) at (px, py) is `ea px + eb` with `eb = dx (py - ay) + c`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Edge {
    pub(super) ea: f32,
    pub(super) dx: f32,
    pub(super) ay: f32,
    pub(super) c: f32,
}

impl ScreenTriangle {
    /// The edges and d(1/z)/dx of corners `xy` (image coordinates, pixel centres at k + 0.5, counter-clockwise
    /// in the edge-function sense) with `inv_z` and twice the area `area`, as each row once
    /// computed them.
    fn edges(xy: &[[f32; 2]; 3], inv_z: &[f32; 3], area: f32) -> ([Edge; 3], f32) {
        let edge = |k: usize| {
            let (a, b) = (xy[(k + 1) % 3], xy[(k + 2) % 3]);
            // E(px) = (b.x - a.x)(py - a.y) - (b.y - a.y)(px - a.x) = ea * px + eb
            Edge {
                ea: -(b[1] - a[1]),
                dx: b[0] - a[0],
                ay: a[1],
                c: (b[1] - a[1]) * a[0],
            }
        };
        let edges = [edge(0), edge(1), edge(2)];
        let mut a_iz = 0.0f32;
        for (e, iz) in edges.iter().zip(inv_z) {
            a_iz += e.ea * iz;
        }
        (edges, a_iz / area)
    }
}

/// `x.ceil()` without the libm call it is on baseline x86-64 (a twentieth of a render), the same value where
/// it matters: exact below 2^23 in magnitude, libm's beyond and for NaN.
#[inline]
fn ceil(x: f32) -> f32 {
    if x.abs() < 8.0e6 {
        let t = x as i32 as f32;
        if t < x {
            t + 1.0
        } else {
            t
        }
    } else {
        x.ceil()
    }
}

/// `x.floor()` as [`ceil`] computes `ceil`.
#[inline]
fn floor(x: f32) -> f32 {
    if x.abs() < 8.0e6 {
        let t = x as i32 as f32;
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x.floor()
    }
}

const BAND_ROWS: usize = 8;
// A triangle's rows in one band are found in one group of lanes (`fill_rows`).
const _: () = assert!(BAND_ROWS <= 8);

/// Clips a camera-frame triangle against `z >= near`, returning up to 4 vertices of the kept polygon.
fn clip_near(p: [Vec3; 3], near: f32) -> ([Vec3; 4], usize) {
    let mut out = [Vec3::ZERO; 4];
    let mut n = 0;
    for i in 0..3 {
        let (a, b) = (p[i], p[(i + 1) % 3]);
        let (ina, inb) = (a.z >= near, b.z >= near);
        if ina {
            out[n] = a;
            n += 1;
        }
        if ina != inb {
            let t = (near - a.z) / (b.z - a.z);
            out[n] = a + (b - a) * t;
            n += 1;
        }
    }
    (out, n)
}

fn screen_triangle(k: &PinholeIntrinsics, p: [Vec3; 3], label: u16) -> Option<ScreenTriangle> {
    let project = |v: Vec3| [k.fx * v.x / v.z + k.cx, k.fy * v.y / v.z + k.cy];
    let mut xy = [project(p[0]), project(p[1]), project(p[2])];
    let mut inv_z = [1.0 / p[0].z, 1.0 / p[1].z, 1.0 / p[2].z];
    let mut area = (xy[1][0] - xy[0][0]) * (xy[2][1] - xy[0][1])
        - (xy[1][1] - xy[0][1]) * (xy[2][0] - xy[0][0]);
    if !area.is_finite() || area.abs() < 1e-9 {
        return None;
    }
    if area < 0.0 {
        xy.swap(1, 2);
        inv_z.swap(1, 2);
        area = -area;
    }
    let y_min = xy[0][1].min(xy[1][1]).min(xy[2][1]);
    let y_max = xy[0][1].max(xy[1][1]).max(xy[2][1]);
    // Rows whose centre v + 0.5 lies in [y_min, y_max].
    let first = ceil(y_min - 0.5).max(0.0);
    let last = floor(y_max - 0.5).min(k.height as f32 - 1.0);
    let (x_min, x_max) = (
        xy[0][0].min(xy[1][0]).min(xy[2][0]),
        xy[0][0].max(xy[1][0]).max(xy[2][0]),
    );
    if first > last || x_max < 0.0 || x_min > k.width as f32 {
        return None;
    }
    let (edges, a_iz) = ScreenTriangle::edges(&xy, &inv_z, area);
    Some(ScreenTriangle {
        inv_z,
        area,
        edges,
        a_iz,
        row_first: first as usize,
        row_last: last as usize,
        label,
    })
}

/// Projects and clips every triangle for one camera pose, onto the end of `out`.
fn screen_triangles(
    triangles: &[([Vec3; 3], u16)],
    k: &PinholeIntrinsics,
    near: f32,
    camera_from_world: &Affine3A,
    out: &mut Vec<ScreenTriangle>,
) {
    for (tri, label) in triangles {
        let p = tri.map(|v| camera_from_world.transform_point3(v));
        if p.iter().all(|v| v.z < near) {
            continue;
        }
        let (poly, n) = clip_near(p, near);
        for i in 1..n.saturating_sub(1) {
            if let Some(s) = screen_triangle(k, [poly[0], poly[i], poly[i + 1]], *label) {
                out.push(s);
            }
        }
    }
}

/// The span of triangle `t` on the row whose pixel centres lie at `py`, if it has one.
#[inline]
fn row_span(t: &ScreenTriangle, py: f32, width: usize) -> Option<Span> {
    // Edge k runs between the two corners other than k; its edge function is the barycentric weight of corner k.
    let mut lo = 0.0f32;
    let mut hi = width as f32;
    let mut b_iz = 0.0f32;
    for (e, iz) in t.edges.iter().zip(&t.inv_z) {
        let (ea, eb) = (e.ea, e.dx * (py - e.ay) + e.c);
        b_iz += eb * iz;
        // A hair of slack so that edges shared by two triangles never leave a pixel uncovered.
        if ea > 0.0 {
            lo = lo.max(-eb / ea - 1e-4);
        } else if ea < 0.0 {
            hi = hi.min(-eb / ea + 1e-4);
        } else if eb < 0.0 {
            return None;
        }
    }
    let first = ceil(lo - 0.5).max(0.0) as usize;
    let last = floor(hi - 0.5);
    if last < 0.0 {
        return None;
    }
    let last = (last as usize).min(width - 1);
    if first > last {
        return None;
    }
    Some(Span {
        a_iz: t.a_iz,
        b_iz: b_iz / t.area,
        first,
        last,
        label: t.label,
    })
}

/// Rows of a triangle in one band from which the rows' spans are found eight at a time ([`RowSpans`]): below,
/// the lanes' setup costs more than the rows it saves.
const ROWS_IN_LANES: usize = 3;

/// Fills rows `r_first..=r_last` of triangle `t` into a band whose first row is `row0`, each row's span found
/// by [`row_span`] or, for several rows where the CPU has AVX2, by [`RowSpans`] (the same spans, bit for bit).
fn fill_rows(
    t: &ScreenTriangle,
    (r_first, r_last): (usize, usize),
    row0: usize,
    (w, depth_band, label_band): (usize, &mut [f32], &mut [u16]),
    lanes: bool,
) {
    if lanes && r_last + 1 >= r_first + ROWS_IN_LANES {
        let spans = RowSpans::of(&t.edges, &t.inv_z, t.area, r_first, w);
        for (j, v) in (r_first..=r_last).enumerate() {
            let Some((first, last, b_iz)) = spans.row(j) else {
                continue;
            };
            let span = Span {
                a_iz: t.a_iz,
                b_iz,
                first,
                last,
                label: t.label,
            };
            let offset = (v - row0) * w;
            let rows = (
                &mut depth_band[offset..offset + w],
                &mut label_band[offset..offset + w],
            );
            span.fill(rows.0, rows.1, lanes);
        }
        return;
    }
    for v in r_first..=r_last {
        let Some(span) = row_span(t, v as f32 + 0.5, w) else {
            continue;
        };
        let offset = (v - row0) * w;
        span.fill(
            &mut depth_band[offset..offset + w],
            &mut label_band[offset..offset + w],
            lanes,
        );
    }
}

/// The triangles of each band of rows, in the list's order (a tie in depth keeps the first triangle drawn):
/// each band then walks only its own, where every band once tested every triangle of the frame.
#[derive(Debug, Default)]
struct BandBins {
    /// Band `b`'s triangles are `indices[starts[b]..starts[b + 1]]`.
    starts: Vec<usize>,
    indices: Vec<u32>,
    /// Where each band's next triangle goes while the bins are filled.
    next: Vec<usize>,
}

impl BandBins {
    /// The bins of `tris` in `bands` bands, in the bins' memory of the frame before.
    fn fill(&mut self, tris: &[ScreenTriangle], bands: usize) {
        let band_range = |t: &ScreenTriangle| {
            (t.row_first / BAND_ROWS).min(bands)..(t.row_last / BAND_ROWS + 1).min(bands)
        };
        self.starts.clear();
        self.starts.resize(bands + 1, 0);
        for t in tris {
            for b in band_range(t) {
                self.starts[b + 1] += 1;
            }
        }
        for b in 0..bands {
            self.starts[b + 1] += self.starts[b];
        }
        self.next.clear();
        self.next.extend_from_slice(&self.starts);
        self.indices.clear();
        self.indices.resize(self.starts[bands], 0);
        for (i, t) in tris.iter().enumerate() {
            for b in band_range(t) {
                self.indices[self.next[b]] = i as u32;
                self.next[b] += 1;
            }
        }
    }

    fn of_band(&self, band: usize) -> &[u32] {
        self.starts
            .get(band..band + 2)
            .map_or(&[], |s| &self.indices[s[0]..s[1]])
    }
}

/// What the rasteriser makes for each frame, kept from frame to frame so that a frame allocates nothing once
/// the first has sized it: the screen triangles and their bands.
#[derive(Debug, Default)]
pub(super) struct RasterScratch {
    tris: Vec<ScreenTriangle>,
    bins: BandBins,
}

/// Renders triangles into depth and label buffers (row-major, `k.width * k.height`): `triangles[0]` in the
/// world frame, `triangles[1]` in the camera frame (what moves with the camera).
/// The frame's working memory is `scratch`'s.
pub(crate) fn rasterise(
    [world, moving]: [&[([Vec3; 3], u16)]; 2],
    (k, near_m, readout): (&PinholeIntrinsics, f32, Readout),
    world_from_camera: &Affine3A,
    (depth, labels): (&mut [f32], &mut [u16]),
    scratch: &mut RasterScratch,
) {
    let camera_from_world = world_from_camera.inverse();
    let RasterScratch { tris, bins } = scratch;
    tris.clear();
    screen_triangles(world, k, near_m, &camera_from_world, tris);
    screen_triangles(moving, k, near_m, &Affine3A::IDENTITY, tris);
    let w = k.width as usize;
    let lanes = lanes_supported();
    bins.fill(tris, (k.height as usize).div_ceil(BAND_ROWS));
    let (tris, bins) = (&*tris, &*bins);
    // Each band is cleared, drawn and read out in turn, so its rows stay in cache; a frame's buffers (1.8 MB at
    // 640 x 480) do not.
    let draw_band = |(band, (depth_band, label_band)): (usize, (&mut [f32], &mut [u16]))| {
        depth_band.fill(f32::INFINITY);
        label_band.fill(LABEL_NONE);
        let row0 = band * BAND_ROWS;
        let rows = depth_band.len() / w;
        for t in bins.of_band(band).iter().map(|&i| &tris[i as usize]) {
            let (r_first, r_last) = (t.row_first.max(row0), t.row_last.min(row0 + rows - 1));
            if r_first <= r_last {
                let band = (w, &mut *depth_band, &mut *label_band);
                fill_rows(t, (r_first, r_last), row0, band, lanes);
            }
        }
        readout.read_band(depth_band, label_band, lanes);
    };
    let band = BAND_ROWS * w;
    // With one thread to run on, the bands are drawn on the caller's: handed to a pool of one, they ran on its
    // worker, which had to wake for each frame (alone, this took a view's render inside `vpush map` from 1.26 to
    // 1.13 ms at 640 x 480).
    if rayon::current_num_threads() == 1 {
        let bands = depth.chunks_mut(band).zip(labels.chunks_mut(band));
        bands.enumerate().for_each(draw_band);
    } else {
        let bands = depth.par_chunks_mut(band).zip(labels.par_chunks_mut(band));
        bands.enumerate().for_each(draw_band);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_spans_in_lanes_are_the_spans_of_each_row_bit_for_bit() {
        if !lanes_supported() {
            return;
        }
        let k = PinholeIntrinsics::from_vertical_fov(97, 64, 58f32.to_radians()).expect("valid");
        let w = k.width as usize;
        let (mut rows, mut spans) = (0, 0);
        for n in 0..3000u32 {
            let h = |i: u32| (n.wrapping_mul(2_654_435_761) ^ i.wrapping_mul(40_503)) % 10_007;
            let coordinate = |i: u32, scale: f32| (h(i) as f32 / 10_007.0 - 0.5) * scale;
            // Triangles of every size and slope, some thin, some with a horizontal edge, some reaching past
            // the image and close to the camera.
            let corner = |i: u32| {
                let z = 0.05 + h(3 * i + 2) as f32 / 2000.0;
                Vec3::new(
                    coordinate(3 * i, 2.0) * z,
                    coordinate(3 * i + 1, 1.5) * z,
                    z,
                )
            };
            let mut p = [corner(0), corner(1), corner(2)];
            if n % 5 == 0 {
                p[1].y = p[0].y * p[1].z / p[0].z;
            }
            if n % 7 == 0 {
                p[2] = p[0] + (p[1] - p[0]) * 1e-3 + Vec3::new(0.0, 1e-4, 0.0);
            }
            let Some(t) = screen_triangle(&k, p, 1) else {
                continue;
            };
            for v0 in (t.row_first..=t.row_last).step_by(8) {
                let lanes = RowSpans::of(&t.edges, &t.inv_z, t.area, v0, w);
                for j in 0..8 {
                    let scalar = row_span(&t, (v0 + j) as f32 + 0.5, w)
                        .map(|s| (s.first, s.last, s.b_iz.to_bits()));
                    let lane = lanes.row(j).map(|(a, b, c)| (a, b, c.to_bits()));
                    assert_eq!(lane, scalar, "triangle {n}, row {}", v0 + j);
                    rows += 1;
                    spans += usize::from(scalar.is_some());
                }
            }
        }
        assert!(spans > 5000 && rows > spans, "{spans} spans of {rows} rows");
    }

    #[test]
    fn ceil_and_floor_are_libms_wherever_a_span_or_a_row_is_taken_from_them() {
        let mut values = vec![
            0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 7.999_999, 8.0, 8.000_001, -3.25, 1e-30,
        ];
        values.extend([
            8.0e6,
            -8.0e6,
            8.4e6,
            3e9,
            -3e9,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ]);
        values.extend((0..20_000).map(|i| (i as f32 - 10_000.0) * 0.137 + 0.5));
        for x in values {
            // -0.0 and 0.0 give the same row and column (both `as usize` and every comparison agree).
            let same = |a: f32, b: f32| a == b || (a.is_nan() && b.is_nan());
            assert!(
                same(ceil(x), x.ceil()),
                "ceil({x}) = {} against {}",
                ceil(x),
                x.ceil()
            );
            assert!(
                same(floor(x), x.floor()),
                "floor({x}) = {} against {}",
                floor(x),
                x.floor()
            );
        }
    }
}
