//! The hot paths of scanning: integrating one frame into the map, the whole 3P (render and integrate), and
//! counting a 3P map's unknown cells (twice per environment step).

use criterion::{criterion_group, criterion_main, Criterion};
use vpush_env::scan_views;
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, Scene, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};

fn scene() -> Scene {
    sample_scene(
        7,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("the benchmark scene samples")
}

fn integrate(c: &mut Criterion) {
    let scene = scene();
    let mut group = c.benchmark_group("integrate");
    for (w, h) in [(320, 240), (640, 480)] {
        let renderer = Renderer::new(&scene, &CameraConfig::sized(w, h)).expect("renderer");
        let pose = renderer
            .camera()
            .world_from_camera(&THREE_P_VIEWS[1])
            .expect("pose");
        let image = renderer.render(&pose).expect("renders");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        group.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| {
                map.clear();
                map.integrate(&image, renderer.intrinsics(), &pose)
                    .expect("integrates")
            })
        });
    }
    group.finish();
}

fn three_p(c: &mut Criterion) {
    let scene = scene();
    let mut group = c.benchmark_group("three_p");
    for (w, h) in [(320, 240), (640, 480)] {
        let renderer = Renderer::new(&scene, &CameraConfig::sized(w, h)).expect("renderer");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        group.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| {
                map.clear();
                scan_views(&renderer, &mut map, &THREE_P_VIEWS, 7).expect("scans")
            })
        });
    }
    group.finish();
}

/// The unknown cells of a 3P map (`unknown`), and the count by state that it was before (`by_state`).
fn unknown_count(c: &mut Criterion) {
    let scene = scene();
    let renderer = Renderer::new(&scene, &CameraConfig::sized(320, 240)).expect("renderer");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    scan_views(&renderer, &mut map, &THREE_P_VIEWS, 7).expect("scans");
    let mut group = c.benchmark_group("unknown_cells");
    group.bench_function("unknown", |b| b.iter(|| map.unknown_cell_count()));
    group.bench_function("by_state", |b| b.iter(|| map.state_counts().unknown));
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = integrate, three_p, unknown_count
}
criterion_main!(benches);
