//! How well the lookahead forecast knows what a push uncovers: on each scene, GMC maps it, every push the arm
//! can execute is forecast and then simulated and measured (the same views looked through again, as the push
//! labels are), and the forecast's choice is compared with a random choice and the clairvoyant best.
//!
//! `cargo run --release -p vpush-push --example lookahead_skill -- FIRST_SEED COUNT`
//!
//! Prints one JSON line per scene and a summary: Spearman correlation of forecast and measured gain (and of
//! displacement), and the measured gain and displacement of the forecast's choice, of the mean proposal (a
//! random choice's expectation) and of the best (by measured gain). The forecast looks from the 3P views and
//! the episode's, as the measurement does.
//!
//! Environment: `LOOKAHEAD_SKILL_BY=gain` chooses by forecast gain instead of utility;
//! `LOOKAHEAD_SKILL_WEIGHT=W` sets the utility's displacement weight per metre; `LOOKAHEAD_SKILL_NO_CHAINS=1`
//! moves the pushed object alone; `LOOKAHEAD_SKILL_DETAIL=1` prints every proposal to stderr.

use rayon::prelude::*;
use vpush_env::{Setup, SetupConfig, ViewEnv};
use vpush_push::{
    episode_poses, executable_pushes, propose_pushes, run_first_views, LookaheadConfig,
    LookaheadPushScorer, PipelineConfig, PushTrial, PushUtility, Pusher,
};
use vpush_views::{make_planner, GainConfig};

/// One scene's comparison.
#[derive(Debug, serde::Serialize)]
struct SceneSkill {
    seed: u64,
    proposals: usize,
    spearman: f64,
    spearman_displacement: f64,
    chosen_gain: f64,
    mean_gain: f64,
    best_gain: f64,
    chosen_displacement_m: f64,
    mean_displacement_m: f64,
}

use vpush_core::stats::spearman;

type AnyError = Box<dyn std::error::Error + Send + Sync>;

fn scene_skill(
    setup: &Setup,
    config: &PipelineConfig,
    gain: &GainConfig,
    seed: u64,
) -> Result<Option<SceneSkill>, AnyError> {
    let scene = setup.sample_scene(seed)?;
    let mut env = ViewEnv::new(setup);
    let mut planner = make_planner("gmc", gain)?;
    let (views, _) = run_first_views(&mut env, &scene, seed, planner.as_mut(), config, gain)?;
    let (Some(map), Some(arm), Some(joints), Some(scene)) =
        (env.map(), env.arm(), env.joints(), env.scene())
    else {
        return Err("no map after reset".into());
    };
    let board_z = map.config().board_top_z_m;
    let proposals = propose_pushes(map, &config.proposals, config.push.approach_m)?;
    let executable =
        executable_pushes(arm, &joints, proposals, &config.push, &config.arm, board_z)?;
    if executable.len() < 2 {
        return Ok(None);
    }
    let lookahead = LookaheadPushScorer::new(
        LookaheadConfig {
            chains: std::env::var_os("LOOKAHEAD_SKILL_NO_CHAINS").is_none(),
            ..LookaheadConfig::default()
        },
        PushUtility {
            displacement_weight_per_m: std::env::var("LOOKAHEAD_SKILL_WEIGHT")
                .ok()
                .and_then(|w| w.parse().ok())
                .unwrap_or(PushUtility::default().displacement_weight_per_m),
            ..PushUtility::default()
        },
        gain,
        setup.camera(),
        setup.views_3p(),
    )?;
    let forecasts = lookahead.forecast(map, &executable, &views.poses)?;
    let poses = episode_poses(setup, &views);
    let trial = PushTrial::new(scene, map, &poses, setup.camera(), seed)?;
    let pusher = Pusher::new(&config.push, &config.arm, setup.camera())?;
    let mut measured = Vec::new();
    let mut displaced = Vec::new();
    for (i, p) in executable.iter().enumerate() {
        let m = trial.measure(i, p, &pusher, setup.physics(), &joints)?;
        if std::env::var_os("LOOKAHEAD_SKILL_DETAIL").is_some() {
            eprintln!(
                "{seed} {i} {p:?} forecast {:?} measured {m:?}",
                forecasts[i]
            );
        }
        measured.push(f64::from(m.entropy_gain()));
        displaced.push(f64::from(m.total_displacement_m));
    }
    let by = std::env::var("LOOKAHEAD_SKILL_BY").unwrap_or_default();
    let forecast: Vec<f64> = forecasts
        .iter()
        .map(|f| {
            f64::from(if by == "gain" {
                f.entropy_gain
            } else {
                f.utility
            })
        })
        .collect();
    let mut chosen = 0;
    for (i, &f) in forecast.iter().enumerate() {
        if f > forecast[chosen] {
            chosen = i;
        }
    }
    let n = measured.len() as f64;
    Ok(Some(SceneSkill {
        seed,
        proposals: executable.len(),
        spearman: spearman(&forecast, &measured),
        spearman_displacement: spearman(
            &forecasts
                .iter()
                .map(|f| f64::from(f.displacement_m))
                .collect::<Vec<_>>(),
            &displaced,
        ),
        chosen_gain: measured[chosen],
        mean_gain: measured.iter().sum::<f64>() / n,
        best_gain: measured.iter().copied().fold(f64::MIN, f64::max),
        chosen_displacement_m: displaced[chosen],
        mean_displacement_m: displaced.iter().sum::<f64>() / n,
    }))
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (first, count) = match args.as_slice() {
        [a, b] => (a.parse::<u64>()?, b.parse::<u64>()?),
        _ => return Err("usage: lookahead_skill FIRST_SEED COUNT".into()),
    };
    let setup = Setup::new(SetupConfig::default())?;
    let config = PipelineConfig::default();
    let gain = GainConfig::default();
    let seeds: Vec<u64> = (first..first + count).collect();
    let skills = seeds
        .par_iter()
        .map(|&seed| scene_skill(&setup, &config, &gain, seed))
        .collect::<Result<Vec<_>, _>>()?;
    let skills: Vec<SceneSkill> = skills.into_iter().flatten().collect();
    for s in &skills {
        println!("{}", serde_json::to_string(s)?);
    }
    let n = skills.len().max(1) as f64;
    let mean = |f: fn(&SceneSkill) -> f64| skills.iter().map(f).sum::<f64>() / n;
    println!(
        "{}",
        serde_json::json!({
            "scenes": skills.len(),
            "spearman": mean(|s| s.spearman),
            "spearman_displacement": mean(|s| s.spearman_displacement),
            "chosen_gain": mean(|s| s.chosen_gain),
            "mean_gain": mean(|s| s.mean_gain),
            "best_gain": mean(|s| s.best_gain),
            "chosen_displacement_m": mean(|s| s.chosen_displacement_m),
            "mean_displacement_m": mean(|s| s.mean_displacement_m),
        })
    );
    Ok(())
}
