//! Integration of one depth frame into the map.
//!
//! Each valid pixel is a world point and a small patch of surface: its footprint, the quadrilateral spanned by
//! half the distance to its neighbours on the same surface (or, at an occlusion edge or the image border, half
//! a pixel's spread at its own depth). A frame observes every cell that holds a point or whose centre lies under
//! a footprint, once, at the highest height it measured there: more than `occupied_height_m` above the board is
//! a hit (an object), lower is a miss (the board).
//!
//! The footprints make the observed set independent of the image resolution. With points alone, grazing views
//! of the far board leave holes between rows of points whose size grows as the image shrinks (the reference
//! code's map has them; at 320 x 240 it loses half its coverage), and a fill from pixel centre to pixel centre
//! still loses a half-pixel band along every occlusion edge.
//!
//! The board's interior (the evaluation region) is bounded by walls whose faces lie on its edges. A point on
//! a wall's face lies on the boundary of the interior's first column, so rounding alone would put it inside,
//! and a footprint linked across the crease between board and wall would carry the wall's height onto the
//! board. So every pixel has a side: inside the interior or not, decided for its point moved a tenth of a
//! cell further along its ray (a surface seen from inside the interior at its very edge is the wall behind
//! the edge). A pixel observes only cells on its own side, and two pixels on different sides are never one
//! surface. The walls stay out of the interior's border.
//!
//! Nothing here knows about the simulator: a real camera's frame, intrinsics and `world_from_camera` go through
//! the same code.

use glam::{Affine3A, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_core::filled;

mod footprint;
mod in_bands;
mod lanes;
mod reveal;
mod side;
#[cfg(test)]
mod tests;

use footprint::{
    CellTouch, Footprints, LinkTables, PixelLinks, PointsByCoordinate, SurfaceTest,
    FOOTPRINT_BAND_ROWS,
};
use reveal::CountScratch;
pub use reveal::RevealCounter;
use side::InteriorSide;

use crate::{DepthImage, MapError, OccupancyHeightMap, PinholeIntrinsics, LABEL_NONE};

/// Per-frame working memory, kept in the map so that integration allocates nothing after the first frame; and
/// one per thread for [`OccupancyHeightMap::unknown_revealed_by`], which counts many frames against one map.
#[derive(Debug, Default)]
pub struct FrameScratch {
    cells: CellTops,
    pixels: PixelBuffers,
    /// The touches of each band of rows, collected in parallel on the main thread; kept, not reallocated.
    band_touches: Vec<Vec<CellTouch>>,
    /// A counted frame's cells still to count and its row's pixels to cover (`reveal`).
    count: CountScratch,
}

/// Where a frame's touches go: the cells, the bands' lists where they are collected in parallel, and the
/// frame's statistics.
struct TouchSinks<'s> {
    cells: &'s mut CellTops,
    band_touches: &'s mut Vec<Vec<CellTouch>>,
    stats: &'s mut FrameIntegration,
}

/// What a frame measured per cell.
#[derive(Debug, Default)]
struct CellTops {
    /// Highest world z seen in each cell during this frame; `-inf` where untouched.
    top_z: Vec<f32>,
    /// Label of that highest point.
    top_label: Vec<u16>,
    /// A bit per cell (`index / 64`, bit `index % 64`): touched during this frame. A bit, not a list in touch
    /// order, so that a touch marks its cell without a branch and the drain visits the cells in index order,
    /// along the map's arrays, eight at a time where it can (`lanes::observe_touched`).
    touched: Vec<u64>,
    /// Whether a cell's highest z came from a footprint: in the frame's fixed order every point's touch comes
    /// before every footprint's, and a frame covered band by band on one thread ([`in_bands`]) applies a
    /// band's footprints before the next band's points, so a point's touch that ties a footprint's must still
    /// win. False where untouched.
    by_footprint: Vec<bool>,
}

/// Per pixel of a frame.
#[derive(Debug, Default)]
struct PixelBuffers {
    /// The optical-frame rays of the pixels (z = 1), by column (their x) and by row (their y), and the
    /// intrinsics they are for: the two divisions per pixel are paid once per camera, not once per frame, and
    /// the frame reads `w + h` floats for its rays, not a vector per pixel.
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    rays_for: Option<PinholeIntrinsics>,
    /// World point of each pixel by coordinate, as the lanes load them (`lanes`); NaN where the pixel is
    /// invalid or outside the z band.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    /// Whether pixel `i`'s point is on the interior's side of the evaluation region's boundary.
    inside: Vec<bool>,
    /// Whether pixel `i` and its right neighbour lie on one surface.
    linked_right: Vec<bool>,
    /// Whether pixel `i` and the pixel below it lie on one surface.
    linked_down: Vec<bool>,
}

impl PixelBuffers {
    /// Sized for frames of `intrinsics`, with their rays: allocates only when the camera changes.
    fn fit(&mut self, intrinsics: &PinholeIntrinsics) {
        let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
        if self.rays_for != Some(*intrinsics) || self.ray_x.len() != w || self.ray_y.len() != h {
            // `ray_through_pixel`'s x depends on the column alone and its y on the row alone.
            self.ray_x = (0..w as u32)
                .map(|u| intrinsics.ray_through_pixel(u, 0).x)
                .collect();
            self.ray_y = (0..h as u32)
                .map(|v| intrinsics.ray_through_pixel(0, v).y)
                .collect();
            self.rays_for = Some(*intrinsics);
        }
        for buffer in [&mut self.xs, &mut self.ys, &mut self.zs] {
            buffer.resize(w * h, f32::NAN);
        }
        self.inside.resize(w * h, false);
    }

    /// The frame's points as [`PointsByCoordinate`].
    fn points(&self) -> PointsByCoordinate<'_> {
        PointsByCoordinate {
            x: &self.xs,
            y: &self.ys,
            z: &self.zs,
        }
    }
}

/// What step 1 makes a frame's rows from: each row's world points by coordinate and, with `side`, each pixel's
/// side of the interior's boundary.
struct PointRows<'a> {
    depth: &'a [f32],
    width: usize,
    ray_x: &'a [f32],
    ray_y: &'a [f32],
    world_from_camera: &'a Affine3A,
    z_band: [f32; 2],
    /// None for a count (`reveal`), which decides the sides only around the pixels it covers.
    side: Option<InteriorSide>,
    camera_origin: Vec3,
    lanes: bool,
}

impl PointRows<'_> {
    /// Row `v`'s points and sides into its slices of the frame's buffers; returns its valid pixels.
    fn row(&self, v: usize, [x, y, z]: [&mut [f32]; 3], inside: &mut [bool]) -> usize {
        let w = self.width;
        let frame = lanes::RowFrame {
            depth: &self.depth[v * w..(v + 1) * w],
            ray_x: self.ray_x,
            ray_y: self.ray_y[v],
            world_from_camera: self.world_from_camera,
            z_band: self.z_band,
        };
        let valid = frame.points(&mut lanes::PointRow { x, y, z }, self.lanes);
        if let Some(side) = &self.side {
            // A point is kept (not NaN) exactly where it lies in the z band.
            lanes::row_sides(side, self.camera_origin, [x, y, z], inside, self.lanes);
        }
        valid
    }
}

/// What step 3a reads to link a frame's rows: the points by coordinate and their sides, of a frame of `size`
/// (width, height).
struct LinkRows<'a> {
    points: [&'a [f32]; 3],
    inside: &'a [bool],
    size: (usize, usize),
    test: SurfaceTest,
    lanes: bool,
}

impl PixelBuffers {
    /// What step 3a reads to link the rows of a frame of `size` (width, height) by `test` ([`LinkRows`]), and
    /// the link tables it writes, right and down.
    fn link_rows(
        &mut self,
        size: (usize, usize),
        test: SurfaceTest,
    ) -> (LinkRows<'_>, [&mut [bool]; 2]) {
        let step = LinkRows {
            points: [&self.xs, &self.ys, &self.zs],
            inside: &self.inside,
            size,
            test,
            lanes: lanes::has_avx2(),
        };
        (step, [&mut self.linked_right, &mut self.linked_down])
    }
}

impl LinkRows<'_> {
    /// Row `v`'s links, right and down, into its slices of the link tables; the row below must have its
    /// points and sides.
    fn row(&self, v: usize, links: (&mut [bool], &mut [bool])) {
        let (w, h) = self.size;
        let [x, y, z] = self.points;
        let row = |v: usize| lanes::LinkRow {
            x: &x[v * w..(v + 1) * w],
            y: &y[v * w..(v + 1) * w],
            z: &z[v * w..(v + 1) * w],
            inside: &self.inside[v * w..(v + 1) * w],
        };
        let next = (v + 1 < h).then(|| row(v + 1));
        lanes::link_row(&self.test, row(v), next, links, self.lanes);
    }
}

/// A copy of a map gets no working memory, not the last frame's pixel buffers: between frames they hold
/// nothing a later frame reads (it overwrites them), and copying them cost megabytes per copy where maps are
/// copied per candidate view or per measured push. A copy's first frame makes its own; copies that are never
/// integrated into (the push lookahead's scratch maps, one per forecast chunk) hold none.
impl Clone for FrameScratch {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl FrameScratch {
    /// Working memory for frames against `map` (or any map of its grid).
    pub fn for_map(map: &OccupancyHeightMap) -> Self {
        Self::new(map.grid.cell_count())
    }

    /// Made anew for `map` unless it is already for a map of its grid: a copied map's memory is made on its
    /// first frame, and a caller's scratch may be for another grid.
    fn fit(&mut self, map: &OccupancyHeightMap) {
        if self.cells.top_z.len() != map.grid.cell_count() {
            *self = Self::for_map(map);
        }
    }

    pub(crate) fn new(cells: usize) -> Self {
        Self {
            cells: CellTops {
                // Written here, so that the first frame pays no page faults (`filled`).
                top_z: filled(f32::NEG_INFINITY, cells),
                top_label: filled(LABEL_NONE, cells),
                touched: filled(0, cells.div_ceil(64)),
                by_footprint: filled(false, cells),
            },
            pixels: PixelBuffers::default(),
            band_touches: Vec::new(),
            count: CountScratch::default(),
        }
    }
}

impl CellTops {
    /// A point's touch: the highest z of a cell wins, the first in the frame's order on a tie, so it also wins
    /// a tie with a footprint's applied before it (see [`Self::by_footprint`]).
    #[inline]
    fn apply_point(&mut self, touch: CellTouch) {
        self.apply(touch, false);
    }

    /// A footprint's touch, after every point's touch of its cell that comes before it in the frame's order:
    /// the highest z wins, the first on a tie.
    #[inline]
    fn apply_footprint(&mut self, touch: CellTouch) {
        self.apply(touch, true);
    }

    #[inline(always)]
    fn apply(&mut self, touch: CellTouch, by_footprint: bool) {
        let index = touch.index as usize;
        self.touched[index / 64] |= 1 << (index % 64);
        let top = &mut self.top_z[index];
        let point_ties_footprint = !by_footprint && touch.z == *top && self.by_footprint[index];
        // An untouched cell's -inf loses to every height.
        if touch.z > *top || point_ties_footprint {
            *top = touch.z;
            self.top_label[index] = touch.label;
            self.by_footprint[index] = by_footprint;
        }
    }

    /// The number of cells touched during this frame.
    fn touched_count(&self) -> usize {
        self.touched.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Each touched cell with its highest z and that point's label, in index order; leaves every cell
    /// untouched for the next frame.
    fn drain(&mut self, mut f: impl FnMut(usize, f32, u16)) {
        for (word, bits) in self.touched.iter_mut().enumerate() {
            let mut bits = std::mem::take(bits);
            while bits != 0 {
                let index = word * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                f(index, self.top_z[index], self.top_label[index]);
                self.top_z[index] = f32::NEG_INFINITY;
                self.by_footprint[index] = false;
            }
        }
    }

    /// Applies lists of touches in order: the two halves of the grid in parallel, each scanning every list.
    fn apply_lists(&mut self, lists: &[Vec<CellTouch>]) {
        // The halves split at a word of the touched bits.
        let mid_word = self.touched.len() / 2;
        let mid = (mid_word * 64).min(self.top_z.len());
        let (z_lo, z_hi) = self.top_z.split_at_mut(mid);
        let (l_lo, l_hi) = self.top_label.split_at_mut(mid);
        let (t_lo, t_hi) = self.touched.split_at_mut(mid_word);
        let apply =
            |top_z: &mut [f32], top_label: &mut [u16], touched: &mut [u64], begin: usize| {
                let end = begin + top_z.len();
                for touch in lists.iter().flatten() {
                    let index = touch.index as usize;
                    if index < begin || index >= end {
                        continue;
                    }
                    let local = index - begin;
                    touched[local / 64] |= 1 << (local % 64);
                    let top = &mut top_z[local];
                    if touch.z > *top {
                        *top = touch.z;
                        top_label[local] = touch.label;
                    }
                }
            };
        rayon::join(
            || apply(z_lo, l_lo, t_lo, 0),
            || apply(z_hi, l_hi, t_hi, mid),
        );
    }
}

/// A frame that integration can take: the image of the intrinsics' size, a finite pose.
fn check_frame(
    image: &DepthImage,
    intrinsics: &PinholeIntrinsics,
    world_from_camera: &Affine3A,
) -> Result<(), MapError> {
    intrinsics.validate()?;
    if image.width() != intrinsics.width || image.height() != intrinsics.height {
        return Err(MapError::InvalidDepthImage(format!(
            "the image is {} x {} but the intrinsics are for {} x {}",
            image.width(),
            image.height(),
            intrinsics.width,
            intrinsics.height
        )));
    }
    if !world_from_camera.is_finite() {
        return Err(MapError::InvalidPose(
            "world_from_camera has non-finite entries".into(),
        ));
    }
    Ok(())
}

/// Half a pixel along the image's columns and rows at unit depth, in the world frame: a footprint's half steps
/// on the sides with no neighbour on the same surface, scaled by the pixel's own depth.
fn half_pixel_steps(intrinsics: &PinholeIntrinsics, world_from_camera: &Affine3A) -> (Vec3, Vec3) {
    (
        world_from_camera.transform_vector3(Vec3::new(0.5 / intrinsics.fx, 0.0, 0.0)),
        world_from_camera.transform_vector3(Vec3::new(0.0, 0.5 / intrinsics.fy, 0.0)),
    )
}

/// What one frame did to the map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameIntegration {
    /// Pixels with a valid depth.
    pub valid_pixels: usize,
    /// Pixels skipped: no hit, NaN, infinite or non-positive depth.
    pub invalid_pixels: usize,
    /// Valid points that fell inside the grid and its z band.
    pub points_in_map: usize,
    /// Cells observed by this frame (each updated once).
    pub observed_cells: usize,
    /// Of those, cells updated as hits.
    pub hit_cells: usize,
}

impl OccupancyHeightMap {
    /// Integrates one depth frame taken from `world_from_camera` (optical frame: x right, y down, z forward).
    ///
    /// Invalid pixels (NaN, infinite, zero or negative depth) are skipped. A frame that sees nothing of the map
    /// (a camera looking away from the shelf) changes nothing and reports zero observed cells.
    pub fn integrate(
        &mut self,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
    ) -> Result<FrameIntegration, MapError> {
        check_frame(image, intrinsics, world_from_camera)?;
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.fit(self);
        let mut stats =
            self.touch_frame(&mut scratch, image, intrinsics, world_from_camera, |_| true);
        self.observe_touched(&mut scratch, &mut stats);
        self.scratch = scratch;
        Ok(stats)
    }

    /// Makes the working memory for frames of `intrinsics` now, so that the first frame integrated allocates
    /// nothing, as every later one does not (a loop of views, such as 3P, calls it once before its first view).
    /// Integration works the same without it.
    pub fn prepare_frames(&mut self, intrinsics: &PinholeIntrinsics) {
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.fit(self);
        let pixels = &mut scratch.pixels;
        pixels.fit(intrinsics);
        let n = pixels.xs.len();
        pixels.linked_right.resize(n, false);
        pixels.linked_down.resize(n, false);
        self.scratch = scratch;
    }

    /// Steps 1 to 3 and the merge: every cell the frame touches and `wanted` accepts, with the highest z it
    /// measured there, in `scratch`; the frame's statistics but for the observed cells. `wanted` is asked before
    /// any per-cell work, so a caller that needs only some cells pays only for those.
    ///
    /// The highest z of a cell wins, and on a tie the first in one fixed order (points, then footprints, band
    /// by band of image rows), however it runs. Called from the main thread of a pool of several, each step
    /// runs over the whole frame in parallel, and the bands' touches are collected in parallel and merged by
    /// two threads. With one thread to run on (inside a parallel loop: the scenes of an evaluation, the
    /// candidates of the oracle; or a pool of one), the frame goes band by band, every step of a band while its
    /// pixels are in cache, and the touches go straight into the cells ([`in_bands`]).
    fn touch_frame(
        &self,
        scratch: &mut FrameScratch,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
        wanted: impl Fn(u32) -> bool + Sync,
    ) -> FrameIntegration {
        let frame = (image, intrinsics, world_from_camera);
        if rayon::current_thread_index().is_some() || rayon::current_num_threads() == 1 {
            return self.touch_frame_in_bands(scratch, frame, &wanted);
        }
        self.touch_frame_in_parallel(scratch, frame, wanted)
    }

    /// [`Self::touch_frame`] on the threads of the pool, step by step over the whole frame.
    fn touch_frame_in_parallel(
        &self,
        scratch: &mut FrameScratch,
        (image, intrinsics, world_from_camera): (&DepthImage, &PinholeIntrinsics, &Affine3A),
        wanted: impl Fn(u32) -> bool + Sync,
    ) -> FrameIntegration {
        let mut stats = FrameIntegration::default();
        stats.valid_pixels =
            self.world_points(&mut scratch.pixels, image, intrinsics, world_from_camera);
        stats.invalid_pixels = image.depth_m().len() - stats.valid_pixels;
        let FrameScratch {
            cells,
            pixels,
            band_touches,
            ..
        } = scratch;
        let mut sinks = TouchSinks {
            cells,
            band_touches,
            stats: &mut stats,
        };
        if !self.config.surface_fill {
            let none: Option<&Footprints<'_, LinkTables<'_>>> = None;
            self.touch_bands(&mut sinks, pixels, image, none, &wanted);
            return stats;
        }
        let test = self.surface_test(world_from_camera);
        self.link_pixels(pixels, image, test);
        let links = LinkTables {
            right: &pixels.linked_right,
            down: &pixels.linked_down,
        };
        let mut footprints = self.footprints(pixels, image, intrinsics, world_from_camera, links);
        let tables = [&pixels.linked_right[..], &pixels.linked_down[..]];
        footprints.lanes = self
            .footprint_lanes(pixels, &footprints, Some(tables))
            .where_supported();
        self.touch_bands(&mut sinks, pixels, image, Some(&footprints), &wanted);
        stats
    }

    /// Step 2 and the footprints' cover, band by band in parallel, into the frame's cells (see
    /// [`Self::touch_frame`]).
    fn touch_bands<L: PixelLinks + Sync>(
        &self,
        sinks: &mut TouchSinks<'_>,
        pixels: &PixelBuffers,
        image: &DepthImage,
        footprints: Option<&Footprints<'_, L>>,
        wanted: &(impl Fn(u32) -> bool + Sync),
    ) {
        let TouchSinks {
            cells,
            band_touches,
            stats,
        } = sinks;
        let bands = (image.height() as usize).div_ceil(FOOTPRINT_BAND_ROWS);
        let lists = if footprints.is_some() {
            2 * bands
        } else {
            bands
        };
        band_touches.resize_with(lists, Vec::new);
        let (point_lists, footprint_lists) = band_touches.split_at_mut(bands);
        point_lists
            .par_iter_mut()
            .enumerate()
            .for_each(|(band, out)| {
                out.clear();
                self.band_points(pixels, image, band, wanted, |t| out.push(t));
            });
        stats.points_in_map = point_lists.iter().map(Vec::len).sum();
        if let Some(footprints) = footprints {
            footprint_lists
                .par_iter_mut()
                .enumerate()
                .for_each(|(band, out)| {
                    out.clear();
                    footprints.cover_band(band, wanted, |t| out.push(t));
                });
        }
        cells.apply_lists(&band_touches[..lists]);
    }

    /// Step 1: world points, row by row in parallel; NaN where invalid or outside the z band. And each point's
    /// side of the interior's boundary (see the module documentation). Returns the number of valid pixels.
    fn world_points(
        &self,
        pixels: &mut PixelBuffers,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
    ) -> usize {
        self.world_points_as(pixels, image, intrinsics, world_from_camera, true)
    }

    /// Step 1 by coordinate (`xs`, `ys`, `zs`); with `sides`, also every pixel's side. Without, the sides
    /// are sized but hold whatever they held: a count (`reveal`) fills them only around the pixels it covers.
    /// Returns the number of valid pixels.
    fn world_points_as(
        &self,
        pixels: &mut PixelBuffers,
        image: &DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
        sides: bool,
    ) -> usize {
        let w = image.width() as usize;
        pixels.fit(intrinsics);
        let (step, [xs, ys, zs], inside) = self.point_rows(pixels, image, world_from_camera, sides);
        let rows = (xs.par_chunks_mut(w).zip(ys.par_chunks_mut(w)))
            .zip(zs.par_chunks_mut(w))
            .zip(inside.par_chunks_mut(w));
        rows.enumerate()
            .map(|(v, (((x, y), z), inside))| step.row(v, [x, y, z], inside))
            .sum()
    }

    /// What step 1 makes each row of a frame from ([`PointRows`]), with the rays of `pixels`, and the buffers
    /// it makes them into: the points by coordinate and the sides.
    fn point_rows<'a>(
        &self,
        pixels: &'a mut PixelBuffers,
        image: &'a DepthImage,
        world_from_camera: &'a Affine3A,
        sides: bool,
    ) -> (PointRows<'a>, [&'a mut [f32]; 3], &'a mut [bool]) {
        let PixelBuffers {
            ray_x,
            ray_y,
            xs,
            ys,
            zs,
            inside,
            ..
        } = pixels;
        let step = PointRows {
            depth: image.depth_m(),
            width: image.width() as usize,
            ray_x,
            ray_y,
            world_from_camera,
            z_band: self.config.z_range_m,
            side: sides.then(|| InteriorSide::new(&self.grid, self.evaluation_region())),
            camera_origin: world_from_camera.translation.into(),
            lanes: lanes::has_avx2(),
        };
        (step, [xs, ys, zs], inside)
    }

    /// Step 2: each point of band `band` (of [`FOOTPRINT_BAND_ROWS`] image rows) touches the cell it falls in
    /// (this is what marks vertical faces, whose footprints have no area seen from above).
    fn band_points(
        &self,
        pixels: &PixelBuffers,
        image: &DepthImage,
        band: usize,
        wanted: &impl Fn(u32) -> bool,
        mut sink: impl FnMut(CellTouch),
    ) {
        let w = image.width() as usize;
        let labels = image.labels();
        let (grid, region) = (self.grid, self.evaluation_region());
        let first = band * FOOTPRINT_BAND_ROWS * w;
        let last = (first + FOOTPRINT_BAND_ROWS * w).min(pixels.xs.len());
        let touch = |i: usize, index: u32| CellTouch {
            index,
            z: pixels.zs[i],
            label: labels.map_or(LABEL_NONE, |l| l[i]),
        };
        let cells = lanes::PointCells {
            x: &pixels.xs,
            y: &pixels.ys,
            inside: &pixels.inside,
            grid,
            region,
        };
        let points = pixels.points();
        let mut i = first;
        if let Some(cells) = cells.where_supported() {
            // The lanes' cells and sides are the scalar test's; the touches come in the pixels' order.
            while i + lanes::PointCells::LANES <= last {
                let (indices, mut observed) = cells.observed(i);
                while observed != 0 {
                    let k = observed.trailing_zeros() as usize;
                    observed &= observed - 1;
                    let index = indices[k] as u32;
                    if wanted(index) {
                        sink(touch(i + k, index));
                    }
                }
                i += lanes::PointCells::LANES;
            }
        }
        for i in i..last {
            let p = points.at(i);
            let Some((row, col)) = grid.cell_of(p.x, p.y) else {
                continue;
            };
            let index = grid.index(row, col) as u32;
            if region.contains(row, col) == pixels.inside[i] && wanted(index) {
                sink(touch(i, index));
            }
        }
    }

    /// The largest |x| or |y| of a half step to a linked neighbour (`FootprintLanes::max_linked_step_m`): half
    /// the largest link, and a thousandth more for the rounding of the gap's test and of the step (a few
    /// ulps).
    fn max_linked_step_m(&self) -> f32 {
        0.5 * self.config.max_neighbour_gap_m * 1.001
    }

    /// Which pixels lie on one surface, by [`SurfaceTest`] (the camera's origin and the map's thresholds).
    fn surface_test(&self, world_from_camera: &Affine3A) -> SurfaceTest {
        SurfaceTest {
            camera_origin: world_from_camera.translation.into(),
            max_cos_to_ray: self.config.max_incidence_deg.to_radians().sin(),
            max_gap_sq: self.config.max_neighbour_gap_m * self.config.max_neighbour_gap_m,
        }
    }

    /// Step 3a: which neighbouring pixels lie on one surface, row by row in parallel.
    fn link_pixels(&self, pixels: &mut PixelBuffers, image: &DepthImage, test: SurfaceTest) {
        let (w, h) = (image.width() as usize, image.height() as usize);
        pixels.linked_right.resize(w * h, false);
        pixels.linked_down.resize(w * h, false);
        let (step, [linked_right, linked_down]) = pixels.link_rows((w, h), test);
        linked_right
            .par_chunks_mut(w)
            .zip(linked_down.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, links)| step.row(v, links));
    }

    /// Step 3b: the pixel footprints of a frame, with its links, covering every cell (a count makes its own,
    /// with its table of wanted cells: `reveal`).
    fn footprints<'a, L: PixelLinks>(
        &self,
        pixels: &'a PixelBuffers,
        image: &'a DepthImage,
        intrinsics: &PinholeIntrinsics,
        world_from_camera: &Affine3A,
        links: L,
    ) -> Footprints<'a, L> {
        let (half_u, half_v) = half_pixel_steps(intrinsics, world_from_camera);
        Footprints {
            grid: self.grid,
            region: self.evaluation_region(),
            inside: &pixels.inside,
            points: pixels.points(),
            depth: image.depth_m(),
            links,
            labels: image.labels(),
            width: image.width() as usize,
            height: image.height() as usize,
            half_u,
            half_v,
            reach: None,
            lanes: None,
        }
    }

    /// The lanes of a frame's footprints: with its link tables, they drop the pixels whose footprint holds no
    /// cell centre; without, they give the pixels' boxes for a count (`reveal`).
    fn footprint_lanes<'a, L>(
        &self,
        pixels: &'a PixelBuffers,
        footprints: &Footprints<'a, L>,
        links: Option<[&'a [bool]; 2]>,
    ) -> lanes::FootprintLanes<'a> {
        let coordinates = [
            &pixels.xs[..],
            &pixels.ys[..],
            &pixels.zs[..],
            footprints.depth,
        ];
        let half_steps = (footprints.half_u, footprints.half_v);
        self.lanes_of(coordinates, footprints.width, half_steps, links)
    }

    /// The lanes of a frame of `width` columns from its points' x, y and z and its depths, its half pixel steps
    /// and its link tables, if any.
    fn lanes_of<'a>(
        &self,
        [x, y, z, depth]: [&'a [f32]; 4],
        width: usize,
        (half_u, half_v): (Vec3, Vec3),
        links: Option<[&'a [bool]; 2]>,
    ) -> lanes::FootprintLanes<'a> {
        lanes::FootprintLanes {
            x,
            y,
            z,
            depth,
            links,
            width,
            half_u,
            half_v,
            grid: self.grid,
            inv_cell: 1.0 / self.grid.cell_size_m,
            max_linked_step_m: self.max_linked_step_m(),
        }
    }

    /// Step 4: one update per observed cell, at the highest height the frame measured there.
    fn observe_touched(&mut self, scratch: &mut FrameScratch, stats: &mut FrameIntegration) {
        let (board, occupied) = (self.config.board_top_z_m, self.config.occupied_height_m);
        stats.observed_cells = scratch.cells.touched_count();
        let c = &self.config;
        let rule = lanes::ObserveRule {
            board_top_z_m: board,
            occupied_height_m: occupied,
            log_odds_hit: c.log_odds_hit,
            log_odds_miss: c.log_odds_miss,
            log_odds_min: c.log_odds_min,
            log_odds_max: c.log_odds_max,
            keep_highest: match c.height_update {
                crate::HeightUpdate::Max => true,
                crate::HeightUpdate::Latest => false,
            },
        };
        let mut layers = lanes::MapLayers {
            log_odds: &mut self.log_odds,
            observations: &mut self.observations,
            height_m: &mut self.height_m,
            labels: &mut self.labels,
        };
        stats.hit_cells = lanes::observe_touched(&mut scratch.cells, &mut layers, &rule);
        // What the lanes leave, cell by cell.
        scratch.cells.drain(|index, top_z, label| {
            let top_height = top_z - board;
            if top_height > occupied {
                stats.hit_cells += 1;
            }
            self.observe_cell(index, top_height, label);
        });
    }
}
