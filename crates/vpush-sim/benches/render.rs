//! The renderers: depth and labels of a sampled shelf at three resolutions, rasterised and ray cast.

use criterion::{criterion_group, criterion_main, Criterion};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, RenderBackend, Renderer, Scene, SceneSamplerConfig,
    ShelfGeometry, THREE_P_VIEWS,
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

fn render(c: &mut Criterion) {
    let scene = scene();
    let mut group = c.benchmark_group("render");
    for (backend, sizes) in [
        (
            RenderBackend::Raster,
            &[(160, 120), (320, 240), (640, 480)][..],
        ),
        (RenderBackend::Raycast, &[(160, 120), (320, 240)][..]),
    ] {
        for &(w, h) in sizes {
            let renderer = Renderer::new(&scene, &CameraConfig::sized(w, h).with_backend(backend))
                .expect("renderer");
            let pose = renderer
                .camera()
                .world_from_camera(&THREE_P_VIEWS[1])
                .expect("pose");
            group.bench_function(format!("{backend:?}/{w}x{h}").to_lowercase(), |b| {
                b.iter(|| renderer.render(&pose).expect("renders"))
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = render
}
criterion_main!(benches);
