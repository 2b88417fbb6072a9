//! Z-buffer rasterisation of the scene's triangles into a depth and a label image.
//!
//! Depth is exact for planar triangles: 1/z is affine in screen space, so it is interpolated there and inverted
//! per pixel. Pixels are sampled at their centres. Triangles are clipped against the near plane, so a camera
//! inside or behind geometry is handled. Rows are split into bands rendered in parallel; each band walks the
//! triangle list and fills exact spans per row, so the work is per covered pixel, not per pixel times triangle.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use vpush_map::{PinholeIntrinsics, LABEL_NONE};

use super::lanes::{lanes_supported, Span};

/// A triangle in image space, ready to fill.
struct ScreenTriangle {
    /// Image coordinates of the corners (pixel centres at k + 0.5), counter-clockwise in the edge-function sense.
    xy: [[f32; 2]; 3],
    /// 1 / depth at the corners.
    inv_z: [f32; 3],
    /// Twice the signed area (positive).
    area: f32,
    row_first: usize,
    row_last: usize,
    label: u16,
}

const BAND_ROWS: usize = 8;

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
    let first = (y_min - 0.5).ceil().max(0.0);
    let last = (y_max - 0.5).floor().min(k.height as f32 - 1.0);
    let (x_min, x_max) = (
        xy[0][0].min(xy[1][0]).min(xy[2][0]),
        xy[0][0].max(xy[1][0]).max(xy[2][0]),
    );
    if first > last || x_max < 0.0 || x_min > k.width as f32 {
        return None;
    }
    Some(ScreenTriangle {
        xy,
        inv_z,
        area,
        row_first: first as usize,
        row_last: last as usize,
        label,
    })
}

/// Projects and clips every triangle for one camera pose.
fn screen_triangles(
    triangles: &[([Vec3; 3], u16)],
    k: &PinholeIntrinsics,
    near: f32,
    camera_from_world: &Affine3A,
) -> Vec<ScreenTriangle> {
    let mut out = Vec::with_capacity(triangles.len());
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
    out
}

/// Fills one row of one triangle into a band.
#[inline]
fn fill_row(
    t: &ScreenTriangle,
    py: f32,
    width: usize,
    depth_row: &mut [f32],
    label_row: &mut [u16],
    lanes: bool,
) {
    // Edge k runs between the two corners other than k; its edge function is the barycentric weight of corner k.
    let mut lo = 0.0f32;
    let mut hi = width as f32;
    let (mut a_iz, mut b_iz) = (0.0f32, 0.0f32);
    for k in 0..3 {
        let (a, b) = (t.xy[(k + 1) % 3], t.xy[(k + 2) % 3]);
        // E(px) = (b.x - a.x)(py - a.y) - (b.y - a.y)(px - a.x) = ea * px + eb
        let ea = -(b[1] - a[1]);
        let eb = (b[0] - a[0]) * (py - a[1]) + (b[1] - a[1]) * a[0];
        a_iz += ea * t.inv_z[k];
        b_iz += eb * t.inv_z[k];
        // A hair of slack so that edges shared by two triangles never leave a pixel uncovered.
        if ea > 0.0 {
            lo = lo.max(-eb / ea - 1e-4);
        } else if ea < 0.0 {
            hi = hi.min(-eb / ea + 1e-4);
        } else if eb < 0.0 {
            return;
        }
    }
    let first = (lo - 0.5).ceil().max(0.0) as usize;
    let last = (hi - 0.5).floor();
    if last < 0.0 {
        return;
    }
    let last = (last as usize).min(width - 1);
    if first > last {
        return;
    }
    let span = Span {
        a_iz: a_iz / t.area,
        b_iz: b_iz / t.area,
        first,
        last,
        label: t.label,
    };
    span.fill(depth_row, label_row, lanes);
}

/// Renders triangles into depth and label buffers (row-major, `k.width * k.height`): `triangles[0]` in the
/// world frame, `triangles[1]` in the camera frame (what moves with the camera).
pub(crate) fn rasterise(
    triangles: [&[([Vec3; 3], u16)]; 2],
    k: &PinholeIntrinsics,
    near_m: f32,
    far_m: f32,
    world_from_camera: &Affine3A,
    depth: &mut [f32],
    labels: &mut [u16],
) {
    let camera_from_world = world_from_camera.inverse();
    let mut tris = screen_triangles(triangles[0], k, near_m, &camera_from_world);
    tris.extend(screen_triangles(
        triangles[1],
        k,
        near_m,
        &Affine3A::IDENTITY,
    ));
    let w = k.width as usize;
    let lanes = lanes_supported();
    depth.fill(f32::INFINITY);
    labels.fill(LABEL_NONE);
    depth
        .par_chunks_mut(BAND_ROWS * w)
        .zip(labels.par_chunks_mut(BAND_ROWS * w))
        .enumerate()
        .for_each(|(band, (depth_band, label_band))| {
            let row0 = band * BAND_ROWS;
            let rows = depth_band.len() / w;
            for t in &tris {
                if t.row_last < row0 || t.row_first >= row0 + rows {
                    continue;
                }
                let (r_first, r_last) = (t.row_first.max(row0), t.row_last.min(row0 + rows - 1));
                for v in r_first..=r_last {
                    let offset = (v - row0) * w;
                    fill_row(
                        t,
                        v as f32 + 0.5,
                        w,
                        &mut depth_band[offset..offset + w],
                        &mut label_band[offset..offset + w],
                        lanes,
                    );
                }
            }
            for (d, l) in depth_band.iter_mut().zip(label_band.iter_mut()) {
                if *d > far_m {
                    *d = 0.0;
                    *l = LABEL_NONE;
                }
            }
        });
}
