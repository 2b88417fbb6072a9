//! The renderers and the map against geometry whose answer is known.

use glam::{Affine3A, Mat3, Vec3};
use vpush_map::{CellState, MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, RenderBackend, Renderer, Scene, SceneSamplerConfig,
    ShelfGeometry, ToolTipPose, FIRST_OBJECT_LABEL, LABEL_BOARD, THREE_P_VIEWS,
};

/// A camera at `position` looking straight down, image x along world +x.
fn looking_down(position: Vec3) -> Affine3A {
    Affine3A::from_mat3_translation(Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z), position)
}

fn one_box(yaw_deg: f32) -> Scene {
    Scene::from_json(&format!(
        r#"{{"objects": [{{"name": "cracker_box", "position_m": [0.0, 0.9], "yaw_deg": {yaw_deg}}}]}}"#
    ))
    .expect("valid scene")
}

fn centre_depth(renderer: &Renderer, world_from_camera: &Affine3A) -> (f32, u16) {
    let image = renderer.render(world_from_camera).expect("renders");
    let (w, h) = (image.width() as usize, image.height() as usize);
    let i = (h / 2) * w + w / 2;
    (
        image.depth_m()[i],
        image.labels().expect("rendered images carry labels")[i],
    )
}

#[test]
fn centre_depth_of_one_box_matches_the_analytic_distance_within_a_millimetre() {
    let scene = one_box(0.0);
    for backend in [RenderBackend::Raster, RenderBackend::Raycast] {
        let renderer = Renderer::new(&scene, &CameraConfig::sized(640, 480).with_backend(backend))
            .expect("renderer");
        // The home view looks along +y; the box's front face is the plane y = 0.9 - 0.03, facing the camera, so
        // the depth along the optical axis is the same for every pixel on it.
        let world_from_camera = renderer
            .camera()
            .world_from_camera(&THREE_P_VIEWS[0])
            .expect("pose");
        let expected = 0.87 - world_from_camera.translation.y;
        let (depth, label) = centre_depth(&renderer, &world_from_camera);
        assert_eq!(label, FIRST_OBJECT_LABEL, "{backend:?}");
        assert!(
            (depth - expected).abs() < 1e-3,
            "{backend:?}: {depth} vs {expected}"
        );
        // From above (under the board above): the top face at z = 0.915 + 0.21.
        let above = looking_down(Vec3::new(0.0, 0.9, 1.28));
        let (depth, _) = centre_depth(&renderer, &above);
        assert!(
            (depth - (1.28 - 1.125)).abs() < 1e-3,
            "{backend:?}: {depth}"
        );
    }
}

#[test]
fn centre_depth_of_one_can_matches_the_analytic_distance_within_a_millimetre() {
    let scene =
        Scene::from_json(r#"{"objects": [{"name": "master_chef_can", "position_m": [0.0, 0.9]}]}"#)
            .expect("valid scene");
    for backend in [RenderBackend::Raster, RenderBackend::Raycast] {
        let renderer = Renderer::new(&scene, &CameraConfig::sized(640, 480).with_backend(backend))
            .expect("renderer");
        let world_from_camera = renderer
            .camera()
            .world_from_camera(&THREE_P_VIEWS[0])
            .expect("pose");
        let (depth, _) = centre_depth(&renderer, &world_from_camera);
        let expected = 0.9 - 0.051 - world_from_camera.translation.y;
        assert!(
            (depth - expected).abs() < 1e-3,
            "{backend:?}: {depth} vs {expected}"
        );
    }
}

#[test]
fn the_map_marks_exactly_the_footprint_of_one_box_occupied_within_one_cell() {
    let yaw = 30f32.to_radians();
    let scene = one_box(30.0);
    let renderer = Renderer::new(
        &scene,
        &CameraConfig::sized(640, 480).with_backend(RenderBackend::Raster),
    )
    .expect("renderer");
    let world_from_camera = looking_down(Vec3::new(0.0, 0.9, 1.28));
    let image = renderer.render(&world_from_camera).expect("renders");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    map.integrate(&image, renderer.intrinsics(), &world_from_camera)
        .expect("integrates");
    let grid = *map.grid();
    let cell = grid.cell_size_m;
    // Signed distance of a cell centre outside the box footprint (negative inside).
    let outside_by = |x: f32, y: f32| {
        let (c, s) = (yaw.cos(), yaw.sin());
        let (dx, dy) = (x, y - 0.9);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        (lx.abs() - 0.08).max(ly.abs() - 0.03)
    };
    let (mut inside, mut inside_occupied) = (0, 0);
    // Inside the evaluation region: the walls around it are occupied too, and are not part of it.
    let region = map.evaluation_region();
    for row in region.row_begin..region.row_end {
        for col in region.col_begin..region.col_end {
            let [x, y] = grid.cell_centre(row, col);
            let d = outside_by(x, y);
            let occupied = map.state(row, col) == CellState::Occupied;
            if occupied {
                assert!(
                    d <= cell * 1.5,
                    "cell ({row}, {col}) at ({x:.4}, {y:.4}) is occupied {d:.4} m outside the box"
                );
            }
            if d < -cell * 1.5 {
                inside += 1;
                inside_occupied += usize::from(occupied);
                let top = map.height_m()[grid.index(row, col)];
                assert!((top - 0.21).abs() < 1e-3, "height {top} at ({row}, {col})");
                assert_eq!(map.labels()[grid.index(row, col)], FIRST_OBJECT_LABEL);
            }
        }
    }
    assert_eq!(
        inside, inside_occupied,
        "every cell more than a cell inside the footprint is occupied"
    );
    assert!(inside > 2000, "{inside}");
}

#[test]
fn rasteriser_and_ray_caster_agree_on_a_sampled_scene() {
    let scene = sample_scene(
        11,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("scene");
    let raster = Renderer::new(
        &scene,
        &CameraConfig::sized(160, 120).with_backend(RenderBackend::Raster),
    )
    .expect("renderer");
    let raycast = Renderer::new(
        &scene,
        &CameraConfig::sized(160, 120).with_backend(RenderBackend::Raycast),
    )
    .expect("renderer");
    for view in THREE_P_VIEWS {
        let pose = raster.camera().world_from_camera(&view).expect("pose");
        let a = raster.render(&pose).expect("renders");
        let b = raycast.render(&pose).expect("renders");
        let n = a.depth_m().len();
        let depth_off = a
            .depth_m()
            .iter()
            .zip(b.depth_m())
            .filter(|(x, y)| (*x - *y).abs() > 2e-3)
            .count();
        let labels = a.labels().zip(b.labels()).expect("labels");
        let label_off = labels
            .0
            .iter()
            .zip(labels.1)
            .filter(|(x, y)| x != y)
            .count();
        // Only silhouette pixels may differ (tessellated cans, edges sampled a hair apart): under 1 %.
        assert!(
            depth_off * 100 < n,
            "{view:?}: {depth_off} of {n} pixels differ in depth"
        );
        assert!(
            label_off * 100 < n,
            "{view:?}: {label_off} of {n} pixels differ in label"
        );
        assert!(labels.0.contains(&LABEL_BOARD));
    }
}

#[test]
fn a_camera_looking_away_from_the_shelf_observes_nothing_and_breaks_nothing() {
    let scene = one_box(0.0);
    let renderer = Renderer::new(
        &scene,
        &CameraConfig::sized(320, 240).with_backend(RenderBackend::Raster),
    )
    .expect("renderer");
    let away = ToolTipPose {
        yaw_deg: 180.0,
        ..THREE_P_VIEWS[0]
    };
    let pose = renderer.camera().world_from_camera(&away).expect("pose");
    let image = renderer.render(&pose).expect("renders");
    assert_eq!(image.valid_pixel_count(), 0);
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    let stats = map
        .integrate(&image, renderer.intrinsics(), &pose)
        .expect("integrates");
    assert_eq!(stats.observed_cells, 0);
    assert_eq!(map.entropy(), 1.0);
}

#[test]
fn a_camera_inside_an_object_renders_without_panicking() {
    let scene = one_box(0.0);
    for backend in [RenderBackend::Raster, RenderBackend::Raycast] {
        let renderer = Renderer::new(&scene, &CameraConfig::sized(160, 120).with_backend(backend))
            .expect("renderer");
        let pose = looking_down(Vec3::new(0.0, 0.9, 1.0));
        let image = renderer.render(&pose).expect("renders");
        assert!(image.depth_m().iter().all(|d| d.is_finite()));
        let mut bad = pose;
        bad.translation.z = f32::NAN;
        assert!(renderer.render(&bad).is_err());
    }
}

#[test]
fn depth_noise_is_off_by_default_and_reproducible_per_seed_when_on() {
    let scene = one_box(0.0);
    let exact = Renderer::new(
        &scene,
        &CameraConfig::sized(160, 120).with_backend(RenderBackend::Raster),
    )
    .expect("renderer");
    let pose = exact
        .camera()
        .world_from_camera(&THREE_P_VIEWS[0])
        .expect("pose");
    assert_eq!(
        exact.capture(&pose, 1).expect("renders"),
        exact.render(&pose).expect("renders")
    );
    let mut noisy_camera = CameraConfig::sized(160, 120).with_backend(RenderBackend::Raster);
    noisy_camera.noise.enabled = true;
    let noisy = Renderer::new(&scene, &noisy_camera).expect("renderer");
    let (a, b, c) = (
        noisy.capture(&pose, 1).expect("a"),
        noisy.capture(&pose, 1).expect("b"),
        noisy.capture(&pose, 2).expect("c"),
    );
    assert_eq!(a, b);
    assert_ne!(a, c);
    let reference = exact.render(&pose).expect("renders");
    let errors: Vec<f32> = a
        .depth_m()
        .iter()
        .zip(reference.depth_m())
        .filter(|(n, r)| **n > 0.0 && **r > 0.0)
        .map(|(n, r)| n - r)
        .collect();
    let rms = (errors.iter().map(|e| e * e).sum::<f32>() / errors.len() as f32).sqrt();
    // sigma = 0.5 mm + 2.5 mm/m^2 d^2 over depths of 0.4 to 0.8 m: about 1 to 2 mm.
    assert!(rms > 0.0008 && rms < 0.003, "{rms}");
}

#[test]
fn the_arm_in_front_of_the_camera_is_masked_not_mapped() {
    let scene = one_box(0.0);
    for backend in [RenderBackend::Raster, RenderBackend::Raycast] {
        let renderer = Renderer::new(&scene, &CameraConfig::sized(160, 120).with_backend(backend))
            .expect("renderer");
        let pose = renderer
            .camera()
            .world_from_camera(&THREE_P_VIEWS[0])
            .expect("pose");
        // A 4 cm link 20 cm in front of the camera, across the image centre.
        let ahead = glam::Vec3::from(pose.translation) + 0.2 * glam::Vec3::Y;
        let link = vpush_sim::RobotCapsule {
            a_m: ahead - 0.05 * glam::Vec3::X,
            b_m: ahead + 0.05 * glam::Vec3::X,
            radius_m: 0.02,
        };
        let clear = renderer.render(&pose).expect("renders");
        let masked = renderer.render_with_robot(&pose, &[link]).expect("renders");
        let centre = 60 * 160 + 80;
        assert_eq!(
            masked.labels().expect("labels")[centre],
            vpush_sim::LABEL_ROBOT,
            "{backend:?}"
        );
        assert_eq!(
            masked.depth_m()[centre],
            0.0,
            "{backend:?}: masked pixels carry no depth"
        );
        assert!(clear.depth_m()[centre] > 0.0);
        let hidden = masked
            .labels()
            .expect("labels")
            .iter()
            .filter(|l| **l == vpush_sim::LABEL_ROBOT)
            .count();
        let gripper_only = clear
            .labels()
            .expect("labels")
            .iter()
            .filter(|l| **l == vpush_sim::LABEL_ROBOT)
            .count();
        assert!(
            hidden > gripper_only + 100,
            "{backend:?}: {hidden} vs {gripper_only}"
        );
    }
}
