//! One planning step of each baseline on a 3P map, and the predicted-gain engine.

use vpush_env::{scan_views, ActionSpace, HOME_POSE};

use criterion::{criterion_group, criterion_main, Criterion};
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};
use vpush_views::{
    sample_candidates, score_views, Gmc, Oracle, PlanContext, RandomPlanner, Rse, ViewpointPlanner,
};

fn planners(c: &mut Criterion) {
    let scene = sample_scene(
        7,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("scene");
    let camera = CameraConfig::default();
    let renderer = Renderer::new(&scene, &camera).expect("renderer");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    scan_views(&renderer, &mut map, &THREE_P_VIEWS, 7).expect("3P");
    let (candidates, gain) = (128, vpush_views::GainConfig::default());
    let arm = vpush_env::ArmInScene::new(&scene, &camera, Default::default());
    let candidates =
        sample_candidates(candidates, 7, &ActionSpace::default(), &camera, &gain, &arm)
            .expect("candidates");
    let visited = vec![false; candidates.len()];
    let context = PlanContext {
        map: &map,
        current: &HOME_POSE,
        camera: &camera,
        candidates: &candidates,
        visited: &visited,
        step: 0,
        observation: None,
        world: None,
    };
    let mut group = c.benchmark_group("plan_step");
    let mut boxed: Vec<Box<dyn ViewpointPlanner>> = vec![
        Box::new(RandomPlanner::new(1)),
        Box::new(Rse::new(gain.clone())),
        Box::new(Gmc::new(gain.clone())),
    ];
    for planner in &mut boxed {
        let name = planner.name().to_string();
        group.bench_function(name, |b| b.iter(|| planner.plan(&context).expect("plans")));
    }
    group.finish();
    oracle(c, &scene, &candidates);
    let rays: Vec<_> = candidates.iter().map(|c| &c.rays).collect();
    c.bench_function("predicted_gain/128_views", |b| {
        b.iter(|| score_views(&map, &rays, &gain, false))
    });
}

/// The oracle's step over the 128 candidates (each rendered with the arm and counted against the 3P map), at
/// the camera's two usual resolutions.
fn oracle(c: &mut Criterion, scene: &vpush_sim::Scene, candidates: &[vpush_views::Candidate]) {
    let mut group = c.benchmark_group("plan_step");
    for (w, h) in [(320, 240), (640, 480)] {
        let camera = CameraConfig::sized(w, h);
        let renderer = Renderer::new(scene, &camera).expect("renderer");
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        scan_views(&renderer, &mut map, &THREE_P_VIEWS, 7).expect("3P");
        let arm = vpush_env::ArmInScene::new(scene, &camera, Default::default());
        let visited = vec![false; candidates.len()];
        let context = PlanContext {
            map: &map,
            current: &HOME_POSE,
            camera: &camera,
            candidates,
            visited: &visited,
            step: 0,
            observation: None,
            world: Some(vpush_env::World {
                renderer: &renderer,
                arm: &arm,
                joints: vpush_arm::HOME_JOINTS,
            }),
        };
        let mut oracle = Oracle;
        group.bench_function(format!("oracle_{w}x{h}"), |b| {
            b.iter(|| oracle.plan(&context).expect("plans"))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = planners
}
criterion_main!(benches);
