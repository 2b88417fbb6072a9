//! The truth metrics' hot paths: the true map of a sampled scene, and every metric of its 3P map.

use criterion::{criterion_group, criterion_main, Criterion};
use vpush_env::{map_accuracy, run_three_p, Setup, SetupConfig, TrueMap};

fn truth(c: &mut Criterion) {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let scene = setup.sample_scene(1_000_000).expect("scene");
    let run = run_three_p(
        &setup,
        &setup.renderer(&scene).expect("renderer"),
        &setup.arm(&scene),
        1_000_000,
    )
    .expect("3P");
    let mut group = c.benchmark_group("truth");
    group.bench_function("true_map_of_a_scene", |b| {
        b.iter(|| TrueMap::of_scene(&scene, setup.map()).expect("truth"))
    });
    let truth = TrueMap::of_scene(&scene, setup.map()).expect("truth");
    group.bench_function("all_metrics_of_a_3p_map", |b| {
        b.iter(|| map_accuracy(&run.map, &truth))
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = truth
}
criterion_main!(benches);
