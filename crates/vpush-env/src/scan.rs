//! Mapping a scene from a list of views: render each, integrate it, record what it did. 3P is this with the
//! three fixed views.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use vpush_map::{information_gain, DepthImage, OccupancyHeightMap};
use vpush_sim::{Renderer, RobotCapsule, ToolTipPose};

use crate::EnvError;

/// What one view did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewRecord {
    /// The tool-tip pose.
    pub pose: ToolTipPose,
    /// World position of the camera, metres.
    pub camera_position_m: [f32; 3],
    /// Rotation of `world_from_camera` (optical frame: x right, y down, z forward) as a quaternion, so that a
    /// record holds the whole camera pose and another renderer can take the same view.
    pub camera_orientation_xyzw: [f32; 4],
    /// h(M) after the view.
    pub entropy: f32,
    /// Coverage after the view.
    pub coverage: f32,
    /// Information gain of the view: relative drop of unknown cells.
    pub ig: f32,
    /// Pixels with a valid depth.
    pub valid_pixels: usize,
    /// Cells the view observed.
    pub observed_cells: usize,
}

/// How long a view took: beside its [`ViewRecord`], not inside it, so records of two runs compare with `==`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViewTimings {
    /// Wall time of rendering, milliseconds.
    pub render_ms: f64,
    /// Wall time of integration, milliseconds.
    pub integrate_ms: f64,
}

/// One scanned view: what it did, how long it took, and the image it integrated.
pub struct ViewScan {
    /// What the view did.
    pub record: ViewRecord,
    /// How long it took.
    pub timings: ViewTimings,
    /// The depth and label image.
    pub image: DepthImage,
}

/// Seed of the sensor noise of view `index` of an episode with seed `seed` (SplitMix64 of both).
pub fn frame_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed
        ^ (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Renders and integrates one view.
pub fn scan_view(
    renderer: &Renderer,
    map: &mut OccupancyHeightMap,
    pose: &ToolTipPose,
    noise_seed: u64,
) -> Result<ViewScan, EnvError> {
    scan_view_with_robot(renderer, map, pose, &[], noise_seed)
}

/// [`scan_view`] with the arm's links in the scene (their pixels masked).
pub fn scan_view_with_robot(
    renderer: &Renderer,
    map: &mut OccupancyHeightMap,
    pose: &ToolTipPose,
    robot: &[RobotCapsule],
    noise_seed: u64,
) -> Result<ViewScan, EnvError> {
    let k = renderer.intrinsics();
    let mut image = DepthImage::blank(k.width, k.height, true)?;
    let (record, timings) = scan_view_into(renderer, map, pose, robot, noise_seed, &mut image)?;
    Ok(ViewScan {
        record,
        timings,
        image,
    })
}

/// [`scan_view_with_robot`] into an image the caller keeps, so that a loop of views allocates no image per
/// view (the environment's steps).
pub fn scan_view_into(
    renderer: &Renderer,
    map: &mut OccupancyHeightMap,
    pose: &ToolTipPose,
    robot: &[RobotCapsule],
    noise_seed: u64,
    image: &mut DepthImage,
) -> Result<(ViewRecord, ViewTimings), EnvError> {
    let unknown_before = map.unknown_cell_count();
    let (record, timings, _) = scan_view_counted(
        renderer,
        map,
        pose,
        robot,
        noise_seed,
        image,
        unknown_before,
    )?;
    Ok((record, timings))
}

/// [`scan_view_into`] for a caller that has counted the map's unknown cells (`unknown_before`) and wants the
/// count after the view too: each count reads every cell of the region, and the environment's step needs them
/// for the IG, h(M) before and after, and the coverage.
pub(crate) fn scan_view_counted(
    renderer: &Renderer,
    map: &mut OccupancyHeightMap,
    pose: &ToolTipPose,
    robot: &[RobotCapsule],
    noise_seed: u64,
    image: &mut DepthImage,
    unknown_before: usize,
) -> Result<(ViewRecord, ViewTimings, usize), EnvError> {
    let world_from_camera = renderer.camera().world_from_camera(pose)?;
    let t0 = Instant::now();
    renderer.capture_into(&world_from_camera, robot, noise_seed, image)?;
    let render_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    let stats = map.integrate(image, renderer.intrinsics(), &world_from_camera)?;
    let integrate_ms = t1.elapsed().as_secs_f64() * 1e3;
    let unknown_after = map.unknown_cell_count();
    let record = ViewRecord {
        pose: *pose,
        camera_position_m: world_from_camera.translation.to_array(),
        camera_orientation_xyzw: glam::Quat::from_mat3a(&world_from_camera.matrix3).to_array(),
        entropy: map.entropy_of(unknown_after),
        coverage: map.coverage_of(unknown_after),
        ig: information_gain(unknown_before, unknown_after),
        valid_pixels: stats.valid_pixels,
        observed_cells: stats.observed_cells,
    };
    let timings = ViewTimings {
        render_ms,
        integrate_ms,
    };
    Ok((record, timings, unknown_after))
}

/// Maps a scene from `views` in order; view `i` uses noise seed `frame_seed(seed, i)`.
pub fn scan_views(
    renderer: &Renderer,
    map: &mut OccupancyHeightMap,
    views: &[ToolTipPose],
    seed: u64,
) -> Result<(Vec<ViewRecord>, Vec<DepthImage>), EnvError> {
    let mut records = Vec::with_capacity(views.len());
    let mut images = Vec::with_capacity(views.len());
    for (i, pose) in views.iter().enumerate() {
        let scan = scan_view(renderer, map, pose, frame_seed(seed, i))?;
        records.push(scan.record);
        images.push(scan.image);
    }
    Ok((records, images))
}
