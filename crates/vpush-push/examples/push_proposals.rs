//! Push proposals on sampled scenes after 3P: how many, how many the arm can execute from home, and how long
//! proposing, checking against the arm and cropping take.
//!
//! `cargo run --release -p vpush-push --example push_proposals -- 20`

use std::time::Instant;
use vpush_env::{scan_views, ArmInScene};
use vpush_push::{
    executable_pushes, propose_pushes, push_map, PushArmConfig, PushConfig, PushMapConfig,
    PushProposalConfig,
};

use vpush_arm::{MotionConfig, HOME_JOINTS};
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
    THREE_P_VIEWS,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenes: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10);
    let (proposal_config, map_config) = (PushProposalConfig::default(), PushMapConfig::default());
    let (mut counts, mut propose_ms, mut crop_ms) = (Vec::new(), Vec::new(), Vec::new());
    let (mut executable, mut arm_ms) = (Vec::new(), Vec::new());
    let camera = CameraConfig::default();
    // Optional: tool-tip height above the board (m) and pitch (deg) of the push.
    let mut arm_config = PushArmConfig::default();
    if let (Some(h), Some(p)) = (std::env::args().nth(2), std::env::args().nth(3)) {
        arm_config.tip_height_m = h.parse()?;
        arm_config.pitch_deg = p.parse()?;
    }
    for seed in 1_000_000..1_000_000 + scenes {
        let scene = sample_scene(
            seed,
            &ShelfGeometry::default(),
            &SceneSamplerConfig::default(),
            &PhysicsConfig::default(),
        )?;
        let renderer = Renderer::new(&scene, &camera)?;
        let mut map = OccupancyHeightMap::new(MapConfig::default())?;
        scan_views(&renderer, &mut map, &THREE_P_VIEWS, seed)?;
        let t = Instant::now();
        let proposals = propose_pushes(
            &map,
            &proposal_config,
            vpush_push::PushConfig::default().approach_m,
        )?;
        propose_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        for p in &proposals {
            push_map(&map, p, &map_config)?;
        }
        crop_ms.push(t.elapsed().as_secs_f64() * 1e3);
        counts.push(proposals.len());
        let arm = ArmInScene::new(&scene, &camera, MotionConfig::default());
        let t = Instant::now();
        let ok = executable_pushes(
            &arm,
            &HOME_JOINTS,
            proposals,
            &PushConfig::default(),
            &arm_config,
            map.config().board_top_z_m,
        )?;
        arm_ms.push(t.elapsed().as_secs_f64() * 1e3);
        executable.push(ok.len() as f64);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let c: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
    println!(
        "{scenes} scenes: proposals mean {:.1} (min {}, max {}), propose {:.2} ms, push maps {:.2} ms",
        mean(&c),
        counts.iter().min().unwrap_or(&0),
        counts.iter().max().unwrap_or(&0),
        mean(&propose_ms),
        mean(&crop_ms)
    );
    println!(
        "executable by the arm from home: mean {:.1}, checked in {:.2} ms",
        mean(&executable),
        mean(&arm_ms)
    );
    Ok(())
}
