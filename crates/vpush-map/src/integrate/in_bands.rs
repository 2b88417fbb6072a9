//! A frame integrated band by band on one thread: each band of image rows goes through every step (its points
//! and sides, its links, its points' cells, its footprints) before the next band starts, so that a step reads
//! the pixels the step before it wrote while they are still in the core's cache. Run step by step over the
//! whole frame instead, each step streamed the frame's 6 MB of pixel buffers (at 640 x 480) through the cache
//! once more.
//!
//! The touches come in another order than the frame's fixed one (every point, then every footprint): a band's
//! footprints now come before the next band's points. The cells keep which touch their highest z came from,
//! so that a point's touch still wins a tie with a footprint's (`CellTops::apply_point`), and every cell ends
//! with the height and label it has in the fixed order, to the bit.

use std::ops::Range;

use glam::Affine3A;

use super::footprint::{LinkTables, SurfaceTest, FOOTPRINT_BAND_ROWS};
use super::{FrameIntegration, FrameScratch, PixelBuffers};
use crate::{DepthImage, OccupancyHeightMap, PinholeIntrinsics};

impl OccupancyHeightMap {
    /// `touch_frame` with one thread to run on: every touch the frame makes and `wanted` accepts, into the
    /// cells of `scratch`, band by band.
    pub(super) fn touch_frame_in_bands(
        &self,
        scratch: &mut FrameScratch,
        (image, intrinsics, world_from_camera): (&DepthImage, &PinholeIntrinsics, &Affine3A),
        wanted: &impl Fn(u32) -> bool,
    ) -> FrameIntegration {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let fill = self.config.surface_fill;
        let FrameScratch { cells, pixels, .. } = scratch;
        pixels.fit(intrinsics);
        if fill {
            pixels.linked_right.resize(w * h, false);
            pixels.linked_down.resize(w * h, false);
        }
        let mut stats = FrameIntegration::default();
        let test = self.surface_test(world_from_camera);
        // Rows `..with_points` have their points and sides.
        let mut with_points = 0;
        for band in 0..h.div_ceil(FOOTPRINT_BAND_ROWS) {
            let rows = band * FOOTPRINT_BAND_ROWS..((band + 1) * FOOTPRINT_BAND_ROWS).min(h);
            // A row's links and footprints read the row below it.
            let ahead = if fill {
                (rows.end + 1).min(h)
            } else {
                rows.end
            };
            let new_rows = with_points..ahead;
            stats.valid_pixels += self.points_of_rows(pixels, image, world_from_camera, new_rows);
            with_points = ahead;
            if fill {
                link_rows(pixels, (w, h), test, rows);
            }
            self.band_points(pixels, image, band, wanted, |t| {
                stats.points_in_map += 1;
                cells.apply_point(t);
            });
            if !fill {
                continue;
            }
            let links = LinkTables {
                right: &pixels.linked_right,
                down: &pixels.linked_down,
            };
            let mut footprints =
                self.footprints(pixels, image, intrinsics, world_from_camera, links);
            let tables = [&pixels.linked_right[..], &pixels.linked_down[..]];
            footprints.lanes = self
                .footprint_lanes(pixels, &footprints, Some(tables))
                .where_supported();
            footprints.cover_band(band, wanted, |t| cells.apply_footprint(t));
        }
        stats.invalid_pixels = image.depth_m().len() - stats.valid_pixels;
        stats
    }

    /// Step 1 for `rows`: their points and sides. Returns their valid pixels.
    fn points_of_rows(
        &self,
        pixels: &mut PixelBuffers,
        image: &DepthImage,
        world_from_camera: &Affine3A,
        rows: Range<usize>,
    ) -> usize {
        let w = image.width() as usize;
        let (step, [xs, ys, zs], inside) = self.point_rows(pixels, image, world_from_camera, true);
        rows.map(|v| {
            let row = v * w..(v + 1) * w;
            let (x, y) = (&mut xs[row.clone()], &mut ys[row.clone()]);
            step.row(v, [x, y, &mut zs[row.clone()]], &mut inside[row])
        })
        .sum()
    }
}

/// Step 3a for `rows` of a frame of `size` (width, height) by `test`, whose rows and the row below them have
/// their points and sides.
fn link_rows(
    pixels: &mut PixelBuffers,
    size: (usize, usize),
    test: SurfaceTest,
    rows: Range<usize>,
) {
    let w = size.0;
    let (step, [linked_right, linked_down]) = pixels.link_rows(size, test);
    for v in rows {
        let row = v * w..(v + 1) * w;
        step.row(v, (&mut linked_right[row.clone()], &mut linked_down[row]));
    }
}
