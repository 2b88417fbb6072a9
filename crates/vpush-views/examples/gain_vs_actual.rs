//! How well does each predicted gain rank candidate views? For a few scenes: every candidate view's RSE score
//! and predicted revealed cells against the information gain it really has (rendered and integrated into a
//! copy of the 3P map), as Spearman rank correlations.
//!
//! ```text
//! cargo run --release -p vpush-views --example gain_vs_actual -- 5
//! ```

use vpush_env::{scan_view, scan_views, ActionSpace};

use vpush_map::{information_gain, MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};
use vpush_views::{sample_candidates, score_views};

use vpush_core::stats::spearman;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenes: u64 = std::env::args().nth(1).map_or(Ok(5), |s| s.parse())?;
    let camera = CameraConfig {
        width: 320,
        height: 240,
        ..CameraConfig::default()
    };
    let (candidates, gain) = (128, vpush_views::GainConfig::default());
    println!("seed  spearman(rse, actual IG)  spearman(revealed, actual IG)  rse-best IG  revealed-best IG  mean IG");
    for seed in 2_000_000..2_000_000 + scenes {
        let scene = sample_scene(
            seed,
            &ShelfGeometry::default(),
            &SceneSamplerConfig::default(),
            &PhysicsConfig::default(),
        )?;
        let renderer = Renderer::new(&scene, &camera)?;
        let mut map = OccupancyHeightMap::new(MapConfig::default())?;
        scan_views(&renderer, &mut map, &THREE_P_VIEWS, seed)?;
        let arm = vpush_env::ArmInScene::new(&scene, &camera, Default::default());
        let candidates = sample_candidates(
            candidates,
            seed,
            &ActionSpace::default(),
            &camera,
            &gain,
            &arm,
        )?;
        let rays: Vec<_> = candidates.iter().map(|c| &c.rays).collect();
        let scores = score_views(&map, &rays, &gain, false);
        let mut actual = Vec::new();
        for c in &candidates {
            let mut trial = map.clone();
            let before = trial.unknown_cell_count();
            scan_view(&renderer, &mut trial, &c.pose, seed)?;
            actual.push(f64::from(information_gain(
                before,
                trial.unknown_cell_count(),
            )));
        }
        let rse: Vec<f64> = scores.iter().map(|s| f64::from(s.rse)).collect();
        let revealed: Vec<f64> = scores.iter().map(|s| f64::from(s.revealed)).collect();
        let argmax = |v: &[f64]| {
            (0..v.len())
                .max_by(|&a, &b| v[a].total_cmp(&v[b]))
                .unwrap_or(0)
        };
        println!(
            "{seed}  {:>24.3}  {:>29.3}  {:>11.4}  {:>16.4}  {:>7.4}",
            spearman(&rse, &actual),
            spearman(&revealed, &actual),
            actual[argmax(&rse)],
            actual[argmax(&revealed)],
            actual.iter().sum::<f64>() / actual.len() as f64
        );
    }
    Ok(())
}
