//! Hot paths of the learned planner: one TQC update, the actor's action, the VAE's encoding of a map.
//!
//! `cargo bench -p vpush-learn --bench learn` (set RAYON_NUM_THREADS=1 to measure the MLP update single-threaded,
//! as training runs it).

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_env::scan_views;
use vpush_learn::{ReplayBuffer, Tqc, TqcConfig};
use vpush_push::{propose_pushes, push_map, PushMapConfig, PushProposalConfig, PushScorer};

const OBS: usize = 43;
const ACT: usize = 5;

fn filled_buffer() -> ReplayBuffer {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut buffer = ReplayBuffer::new(10_000, OBS, ACT).expect("buffer");
    for _ in 0..10_000 {
        let o: Vec<f32> = (0..OBS).map(|_| rng.random_range(-1.0..1.0)).collect();
        let n: Vec<f32> = (0..OBS).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..ACT).map(|_| rng.random_range(-1.0..1.0)).collect();
        buffer
            .push(
                &o,
                &a,
                rng.random_range(-1.0..1.0),
                &n,
                rng.random_bool(0.1),
            )
            .expect("push");
    }
    buffer
}

fn tqc(c: &mut Criterion) {
    let buffer = filled_buffer();
    let mut agent = Tqc::new(TqcConfig::default(), OBS, ACT, 1).expect("agent");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batch = buffer.sample(256, &mut rng).expect("batch");
    let mut group = c.benchmark_group("tqc");
    group.sample_size(20);
    group.bench_function("update_batch256_2x25", |b| {
        b.iter(|| agent.update(&batch).expect("update"))
    });
    let obs: Vec<f32> = batch.obs[..OBS].to_vec();
    group.bench_function("actor_deterministic_batch1", |b| {
        b.iter(|| agent.actor().act_deterministic(&obs).expect("act"))
    });
    let frozen = agent.actor().frozen().expect("frozen");
    group.bench_function("actor_frozen_plain_batch1", |b| {
        b.iter(|| frozen.act(&obs).expect("act"))
    });
    group.finish();
}

/// The scene of seed 1 and its map after 3P at 640 x 480.
fn scene_after_3p() -> (vpush_sim::Scene, vpush_map::OccupancyHeightMap) {
    use vpush_sim::{
        sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
        THREE_P_VIEWS,
    };
    let scene = sample_scene(
        1,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("scene");
    let renderer = Renderer::new(&scene, &CameraConfig::default()).expect("renderer");
    let mut map = vpush_map::OccupancyHeightMap::new(vpush_map::MapConfig::default()).expect("map");
    scan_views(&renderer, &mut map, &THREE_P_VIEWS, 1).expect("3P");
    (scene, map)
}

fn learned_planner(c: &mut Criterion) {
    use std::sync::Arc;
    use vpush_learn::{
        map_input::input_from_map, Actor, Learned, Vae, VaeConfig, VaeEncoderWeights,
    };
    let (_, map) = scene_after_3p();
    let vae = Arc::new(Vae::new(VaeConfig::default(), 1).expect("vae"));
    let actor = Actor::new(
        OBS,
        ACT,
        &[256, 256, 256],
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .expect("actor");
    let learned =
        Learned::new(actor, vae.clone(), vpush_env::ActionSpace::default()).expect("planner");
    let obs = [0.0f32; OBS];
    let mut group = c.benchmark_group("learned");
    group.bench_function("observation_unknown_target", |b| {
        b.iter(|| map.unknown_target_m())
    });
    group.bench_function("map_input", |b| b.iter(|| input_from_map(&map)));
    let input = input_from_map(&map);
    group.bench_function("vae_encode_one_map_candle", |b| {
        b.iter(|| vae.encode_mean(&input).expect("encode"))
    });
    let plain = VaeEncoderWeights::of(&vae).expect("weights");
    group.bench_function("vae_encode_one_map_plain", |b| {
        b.iter(|| plain.mean(&input).expect("encode"))
    });
    group.bench_function("plan_step_encode_and_act", |b| {
        b.iter(|| learned.action(&map, &obs).expect("act"))
    });
    group.finish();
}

/// One planning step of the view-gain planner over 128 candidates: the map input, the feature tables and every
/// candidate's rays.
fn view_gain_planner(c: &mut Criterion) {
    use vpush_learn::{ViewGainConfig, ViewGainNet, ViewGainPlanner};
    use vpush_sim::{CameraConfig, THREE_P_VIEWS};
    use vpush_views::{Candidate, GainConfig, PlanContext, ViewRays, ViewpointPlanner};
    let (_, map) = scene_after_3p();
    let camera = CameraConfig::default();
    let candidates: Vec<Candidate> = (0..128)
        .map(|k| {
            let p = THREE_P_VIEWS[k % 3];
            let pose = vpush_sim::ToolTipPose {
                x_m: p.x_m + 0.002 * k as f32,
                pitch_deg: p.pitch_deg + 0.2 * k as f32,
                ..p
            };
            Candidate {
                rays: ViewRays::new(&camera, &pose, &GainConfig::default()).expect("rays"),
                pose,
            }
        })
        .collect();
    let visited = vec![false; candidates.len()];
    let net = ViewGainNet::new(ViewGainConfig::default(), 1).expect("net");
    let mut planner = ViewGainPlanner::new(&net).expect("planner");
    let current = THREE_P_VIEWS[0];
    let context = PlanContext {
        map: &map,
        current: &current,
        camera: &camera,
        candidates: &candidates,
        visited: &visited,
        step: 0,
        observation: None,
        world: None,
    };
    let ranker_with_walk = |walk_rays| {
        ViewGainPlanner::new(&net).expect("planner").with_ranker(
            vpush_learn::Ranker::new(&vpush_learn::RankerConfig::default()).expect("ranker"),
            &GainConfig::default(),
            walk_rays,
        )
    };
    let mut ranked = ranker_with_walk(vpush_learn::RankerConfig::default().walk_rays);
    let mut ranked_on_candidate_rays = ranker_with_walk([24, 18]);
    let mut group = c.benchmark_group("learned");
    group.bench_function("view_gain_plan_step_128_candidates", |b| {
        b.iter(|| planner.plan(&context).expect("plan"))
    });
    // The ranker's step: the network's predictions, one ray walk at three hidden-surface rates and GMC's
    // coverage, the ranker's scores; with the default 96 x 72 walk and with the candidates' own 24 x 18 rays.
    group.bench_function("ranker_plan_step_128_candidates", |b| {
        b.iter(|| ranked.plan(&context).expect("plan"))
    });
    group.bench_function("ranker_plan_step_128_candidates_24x18_walk", |b| {
        b.iter(|| ranked_on_candidate_rays.plan(&context).expect("plan"))
    });
    group.finish();
}

/// The push decision of the pipeline on a 3P map: proposals, their push maps, the network's logits, argmax.
fn push_decision(c: &mut Criterion) {
    use vpush_learn::{LearnedPushScorer, PushNet, PushNetConfig};
    let (scene, map) = scene_after_3p();
    let proposal_config = PushProposalConfig::default();
    let proposals = propose_pushes(
        &map,
        &proposal_config,
        vpush_push::PushConfig::default().approach_m,
    )
    .expect("proposals");
    let push_maps = PushMapConfig::default();
    let net = PushNet::new(PushNetConfig::default(), push_maps.size, 1).expect("net");
    let mut scorer = LearnedPushScorer::new(net.clone(), push_maps.clone()).expect("scorer");
    let inputs: Vec<f32> = proposals
        .iter()
        .flat_map(|p| push_map(&map, p, &push_maps).expect("push map").values)
        .collect();
    let mut group = c.benchmark_group(format!("push_{}_proposals", proposals.len()));
    group.sample_size(20);
    group.bench_function("propose", |b| {
        b.iter(|| {
            propose_pushes(
                &map,
                &proposal_config,
                vpush_push::PushConfig::default().approach_m,
            )
            .expect("proposals")
        })
    });
    group.bench_function("push_maps", |b| {
        b.iter(|| {
            proposals
                .iter()
                .map(|p| push_map(&map, p, &push_maps).expect("push map"))
                .collect::<Vec<_>>()
        })
    });
    group.bench_function("network_logits_candle", |b| {
        b.iter(|| net.logits(&inputs).expect("logits"))
    });
    let plain = vpush_learn::PushNetWeights::of(&net).expect("weights");
    group.bench_function("network_logits_plain", |b| {
        b.iter(|| plain.logits(&inputs).expect("logits"))
    });
    // As the pipeline decides: proposals, the arm check (from home), push maps and logits of the executable.
    let arm = vpush_env::ArmInScene::new(
        &scene,
        &vpush_sim::CameraConfig::default(),
        vpush_arm::MotionConfig::default(),
    );
    let (push, arm_config) = (
        vpush_push::PushConfig::default(),
        vpush_push::PushArmConfig::default(),
    );
    group.bench_function("decision_propose_check_maps_score", |b| {
        b.iter(|| {
            let proposals = propose_pushes(
                &map,
                &proposal_config,
                vpush_push::PushConfig::default().approach_m,
            )
            .expect("proposals");
            let executable = vpush_push::executable_pushes(
                &arm,
                &vpush_arm::HOME_JOINTS,
                proposals,
                &push,
                &arm_config,
                map.config().board_top_z_m,
            )
            .expect("arm check");
            let context = vpush_push::PushContext {
                map: &map,
                proposals: &executable,
                views: &[],
            };
            scorer.choose(&context).expect("choice")
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    tqc,
    learned_planner,
    view_gain_planner,
    push_decision
);
criterion_main!(benches);
