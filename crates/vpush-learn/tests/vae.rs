//! The VAE on a real map: it learns to reconstruct it (unknown space included), and a saved model encodes
//! identically.

use vpush_env::{scan_views, MapEncoder};
use vpush_learn::map_input::{input_from_map, INPUT_LEN};
use vpush_learn::{Adam, Vae, VaeConfig, VaeEncoder};
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};

fn three_p_map() -> OccupancyHeightMap {
    let scene = sample_scene(
        4,
        &ShelfGeometry::default(),
        &SceneSamplerConfig::default(),
        &PhysicsConfig::default(),
    )
    .expect("scene");
    let camera = CameraConfig {
        width: 160,
        height: 120,
        ..CameraConfig::default()
    };
    let renderer = Renderer::new(&scene, &camera).expect("renderer");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    scan_views(&renderer, &mut map, &THREE_P_VIEWS, 4).expect("3P");
    map
}

#[test]
fn a_live_map_gives_the_input_of_its_stored_snapshot_bit_for_bit() {
    let map = three_p_map();
    let region = map.evaluation_region();
    let snapshot = vpush_formats::MapSnapshot::of_region(&map, 4, 0);
    let mut stored = vec![0.0; INPUT_LEN];
    vpush_learn::map_input::input_from_snapshot(
        &snapshot,
        region.row_end - region.row_begin,
        region.col_end - region.col_begin,
        &mut stored,
    );
    let live = input_from_map(&map);
    assert!(live
        .iter()
        .zip(&stored)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(live.iter().any(|v| *v != 0.5), "3P observed something");
}

#[test]
fn the_vae_round_trip_keeps_the_unknown_space_of_a_map() {
    let map = three_p_map();
    let input = input_from_map(&map);
    let unknown: Vec<usize> = (0..INPUT_LEN).filter(|&i| input[i] == 0.5).collect();
    assert!(unknown.len() > 200, "a 3P map has unknown space");
    let vae = Vae::new(
        VaeConfig {
            beta: 0.01,
            ..VaeConfig::default()
        },
        2,
    )
    .expect("vae");
    let mut adam = Adam::new(vae.params(), 2e-3).expect("adam");
    let error = |vae: &Vae| {
        let r = vae.reconstruct(&input).expect("reconstruct");
        let all = r
            .iter()
            .zip(&input)
            .map(|(a, b)| (a - b).abs())
            .sum::<f32>()
            / INPUT_LEN as f32;
        let hidden =
            unknown.iter().map(|&i| (r[i] - 0.5).abs()).sum::<f32>() / unknown.len() as f32;
        (all, hidden)
    };
    let before = error(&vae);
    for _ in 0..150 {
        let (loss, _) = vae.loss(&input, &[0.0; 32]).expect("loss");
        adam.step(&loss.backward().expect("backward"))
            .expect("step");
    }
    let after = error(&vae);
    assert!(
        after.0 < 0.08 && after.1 < 0.12 && after.0 < before.0,
        "mean error (all, unknown) {before:?} before, {after:?} after"
    );

    let dir = std::env::temp_dir().join(format!("vpush-vae-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("vae.safetensors");
    vae.save(&path).expect("save");
    let loaded = Vae::new(
        VaeConfig {
            beta: 0.01,
            ..VaeConfig::default()
        },
        99,
    )
    .expect("vae");
    loaded.load_weights(&path).expect("load");
    let (a, b) = (
        VaeEncoder::new(std::sync::Arc::new(vae)).expect("encoder"),
        VaeEncoder::new(std::sync::Arc::new(loaded)).expect("encoder"),
    );
    let (mut la, mut lb) = ([0.0f32; 32], [0.0f32; 32]);
    a.encode(&map, &mut la);
    b.encode(&map, &mut lb);
    assert_eq!(la, lb);
    assert!(la.iter().all(|v| (-1.0..=1.0).contains(v)));
    let _ = std::fs::remove_dir_all(&dir);
}
