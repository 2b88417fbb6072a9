//! The camera never measures the scene through its own gripper, whatever its minimum range, with either
//! renderer: which pixels the gripper hides is decided by the gripper's boxes, checked here against an
//! independent ray-box test.

use glam::Vec3;
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, RenderBackend, Renderer, SceneSamplerConfig,
    ShelfGeometry, LABEL_ROBOT, THREE_P_VIEWS,
};

/// Whether the ray from the origin along `dir` (camera frame) hits the axis-aligned box at `centre` with
/// half extents `half`, in front of the camera: the slab test.
fn ray_hits_box(dir: Vec3, centre: Vec3, half: Vec3) -> bool {
    let (lo, hi) = (centre - half, centre + half);
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        if dir[k].abs() < 1e-12 {
            if 0.0 < lo[k] || 0.0 > hi[k] {
                return false;
            }
            continue;
        }
        let (a, b) = (lo[k] / dir[k], hi[k] / dir[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

/// Pixels whose ray passes through a gripper box.
fn gripper_pixels(camera: &CameraConfig) -> Vec<bool> {
    let k = camera.intrinsics().expect("valid camera");
    let camera_from_tool = camera.tool_from_camera().inverse();
    // The tool and camera frames differ by a half turn about z: the boxes stay axis-aligned.
    let boxes: Vec<(Vec3, Vec3)> = camera
        .gripper
        .parts
        .iter()
        .map(|p| {
            (
                camera_from_tool.transform_point3(Vec3::from(p.centre_m)),
                0.5 * Vec3::from(p.size_m),
            )
        })
        .collect();
    let mut out = Vec::with_capacity(k.pixel_count());
    for v in 0..k.height {
        for u in 0..k.width {
            let dir = k.ray_through_pixel(u, v);
            out.push(boxes.iter().any(|(c, h)| ray_hits_box(dir, *c, *h)));
        }
    }
    out
}

#[test]
fn no_pixel_is_measured_through_the_gripper_at_any_minimum_range() {
    let scene = sample_scene(
        1,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("scene");
    for backend in [RenderBackend::Raster, RenderBackend::Raycast] {
        let mut masked_counts = Vec::new();
        for near_m in [0.02, 0.05, 0.07, 0.0701, 0.075, 0.1, 0.14, 0.2] {
            let camera = CameraConfig {
                width: 160,
                height: 120,
                near_m,
                backend,
                ..CameraConfig::default()
            };
            let hidden = gripper_pixels(&camera);
            assert!(
                hidden.iter().filter(|h| **h).count() > 100,
                "the gripper is in view"
            );
            let renderer = Renderer::new(&scene, &camera).expect("renderer");
            for view in &THREE_P_VIEWS {
                let world_from_camera = camera.world_from_camera(view).expect("pose");
                let image = renderer.render(&world_from_camera).expect("renders");
                let labels = image.labels().expect("labels");
                let mut through = 0;
                for (i, hidden) in hidden.iter().enumerate() {
                    // Nothing of the scene is nearer than the fingertips in these views: every pixel behind
                    // the gripper must read as the robot, with no depth.
                    if *hidden && (labels[i] != LABEL_ROBOT || image.depth_m()[i] != 0.0) {
                        through += 1;
                    }
                }
                assert_eq!(
                    through, 0,
                    "{backend:?}, near_m = {near_m}: {through} pixels measured through the gripper"
                );
            }
            masked_counts.push(image_mask_count(&renderer, &camera));
        }
        // What the gripper hides does not depend on the minimum range (a pixel or two of edge rounding aside).
        let (lo, hi) = (
            masked_counts.iter().min().copied().unwrap_or(0),
            masked_counts.iter().max().copied().unwrap_or(0),
        );
        assert!(hi - lo <= 2, "{backend:?}: masked pixels {masked_counts:?}");
    }
}

fn image_mask_count(renderer: &Renderer, camera: &CameraConfig) -> usize {
    let world_from_camera = camera.world_from_camera(&THREE_P_VIEWS[1]).expect("pose");
    let image = renderer.render(&world_from_camera).expect("renders");
    image
        .labels()
        .expect("labels")
        .iter()
        .filter(|l| **l == LABEL_ROBOT)
        .count()
}
