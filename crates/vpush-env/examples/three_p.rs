//! Sample a scene, map it from the three initial views at 320 x 240, and print what each view added.
//!
//! ```text
//! cargo run --release -p vpush-env --example three_p -- 7
//! ```

use vpush_env::scan_views;
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seed = std::env::args().nth(1).map_or(Ok(7), |s| s.parse())?;
    let scene = sample_scene(
        seed,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )?;
    println!("seed {seed}: {} objects", scene.objects.len());
    for object in &scene.objects {
        let [x, y, _] = object.position_m;
        println!("  {:<16} at ({x:+.3}, {y:.3}) m", object.name);
    }
    let camera = CameraConfig {
        width: 320,
        height: 240,
        ..CameraConfig::default()
    };
    let renderer = Renderer::new(&scene, &camera)?;
    let mut map = OccupancyHeightMap::new(MapConfig::default())?;
    let (views, _images) = scan_views(&renderer, &mut map, &THREE_P_VIEWS, seed)?;
    for (i, view) in views.iter().enumerate() {
        println!(
            "view {i}: coverage {:5.1} %, IG {:.3}",
            100.0 * view.coverage,
            view.ig
        );
    }
    let [x, y] = map.unknown_target_m();
    println!("largest unknown region around ({x:+.3}, {y:.3}) m");
    Ok(())
}
