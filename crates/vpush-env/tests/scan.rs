//! Scanning at the resolution training uses builds the map a full-resolution camera would.

use vpush_env::scan_views;
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, Scene, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};

fn three_p_coverage(scene: &Scene, width: u32, height: u32) -> f32 {
    let renderer = Renderer::new(scene, &CameraConfig::sized(width, height)).expect("renderer");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    scan_views(&renderer, &mut map, &THREE_P_VIEWS, 0).expect("scans");
    map.coverage()
}

#[test]
fn coverage_at_320_by_240_matches_640_by_480_within_two_points() {
    // Training renders small; the map it sees must be the map a full-resolution camera would build.
    for seed in [1, 2] {
        let scene = sample_scene(
            seed,
            &ShelfGeometry::default(),
            &SceneSamplerConfig::default(),
            &PhysicsConfig::default(),
        )
        .expect("scene");
        let (small, full) = (
            three_p_coverage(&scene, 320, 240),
            three_p_coverage(&scene, 640, 480),
        );
        assert!(
            (small - full).abs() < 0.02,
            "seed {seed}: {small} at 320 x 240 against {full} at 640 x 480"
        );
    }
}
