//! A planner through an episode: the baselines by name, asking a planner for the next view, and running it for a
//! number of views in the environment. The evaluation harness and the push pipeline both run views through here.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use vpush_env::{EnvError, MapAccuracy, ViewEnv};
use vpush_sim::{Scene, ToolTipPose};

use crate::{
    Candidate, GainConfig, Gmc, Oracle, PlanContext, PlanError, PlannedView, RandomPlanner, Rse,
    ViewpointPlanner,
};

/// The planners `make_planner` knows.
pub const PLANNER_NAMES: [&str; 4] = ["random", "rse", "gmc", "oracle"];

/// Most probe rays one planning step may cast: every candidate view's rays, 100 times the defaults' 55,296.
pub const MAX_PROBE_RAYS_PER_STEP: u64 = 5_529_600;

/// `candidates` views of `gain`'s rays each must fit [`MAX_PROBE_RAYS_PER_STEP`]: the count and the ray grid
/// are each bounded, but their product is what a step costs.
pub fn check_probe_budget(
    name: &str,
    candidates: usize,
    gain: &GainConfig,
) -> Result<(), PlanError> {
    let rays = candidates as u64 * u64::from(gain.rays_x) * u64::from(gain.rays_y);
    if rays > MAX_PROBE_RAYS_PER_STEP {
        return Err(PlanError::Setting(vpush_core::SettingError::new(name, format!(
            "{name} = {candidates} candidates of {} x {} probe rays cast {rays} rays per planning step, more than {MAX_PROBE_RAYS_PER_STEP}",
            gain.rays_x, gain.rays_y
        ))));
    }
    Ok(())
}

/// A planner by name.
pub fn make_planner(name: &str, gain: &GainConfig) -> Result<Box<dyn ViewpointPlanner>, PlanError> {
    match name {
        "random" => Ok(Box::new(RandomPlanner::new(0))),
        "rse" => Ok(Box::new(Rse::new(gain.clone()))),
        "gmc" => Ok(Box::new(Gmc::new(gain.clone()))),
        "oracle" => Ok(Box::new(Oracle)),
        other => Err(PlanError::UnknownPlanner {
            name: other.to_string(),
            known: PLANNER_NAMES.join(", "),
        }),
    }
}

/// One planner on one scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    /// The scene's seed.
    pub seed: u64,
    /// h(M) after 3P.
    pub entropy_3p: f32,
    /// h(M) after the last view.
    pub entropy_final: f32,
    /// Views taken after 3P.
    pub views: usize,
    /// Steps refused as collisions.
    pub collisions: usize,
    /// The chosen poses.
    pub poses: Vec<ToolTipPose>,
    /// The map after 3P, then after every view (refused ones included): h(M) and accuracy against the truth
    /// of the scene as it was then.
    pub per_view: Vec<ViewMetrics>,
}

/// The map at one point of an episode: h(M) and how right it is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewMetrics {
    /// h(M).
    pub entropy: f32,
    /// Against the truth.
    #[serde(flatten)]
    pub accuracy: MapAccuracy,
}

impl ViewMetrics {
    /// The metrics of the environment's map now.
    pub fn of(env: &ViewEnv) -> Result<Self, EnvError> {
        match (env.map(), env.accuracy()) {
            (Some(map), Some(accuracy)) => Ok(Self {
                entropy: map.entropy(),
                accuracy,
            }),
            _ => Err(EnvError::State(
                "the environment has no episode; call reset",
            )),
        }
    }
}

impl EpisodeOutcome {
    /// The outcome of the environment's episode that has only run 3P so far.
    pub fn after_3p(env: &ViewEnv, seed: u64) -> Result<Self, EnvError> {
        let entropy_3p = env.entropy_3p().ok_or(EnvError::State(
            "the environment has no episode; call reset",
        ))?;
        Ok(Self {
            seed,
            entropy_3p,
            entropy_final: entropy_3p,
            views: 0,
            collisions: 0,
            poses: Vec::new(),
            per_view: vec![ViewMetrics::of(env)?],
        })
    }

    /// The map's accuracy at the end of the episode.
    pub fn final_accuracy(&self) -> MapAccuracy {
        self.per_view.last().map(|m| m.accuracy).unwrap_or_default()
    }

    /// Entropy reduction relative to 3P, percent.
    pub fn entropy_reduction_pct(&self) -> f64 {
        if self.entropy_3p <= 0.0 {
            return 0.0;
        }
        100.0 * f64::from(self.entropy_3p - self.entropy_final) / f64::from(self.entropy_3p)
    }
}

/// How long an episode's planning took: beside its [`EpisodeOutcome`], so outcomes of two runs compare with
/// `==`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTimings {
    /// Wall time of each planning step, milliseconds (planning alone, not rendering or physics).
    pub plan_ms: Vec<f64>,
}

/// Asks a planner for the next view of the environment's episode and marks the chosen candidate visited.
pub fn plan_next(
    env: &ViewEnv,
    planner: &mut dyn ViewpointPlanner,
    candidates: &[Candidate],
    visited: &mut [bool],
    step: usize,
) -> Result<PlannedView, PlanError> {
    let (map, current) = match (env.map(), env.pose()) {
        (Some(m), Some(p)) => (m, p),
        _ => return Err(EnvError::State("the environment has no episode; call reset").into()),
    };
    let context = PlanContext {
        map,
        current: &current,
        camera: env.setup().camera(),
        candidates,
        visited,
        step,
        observation: env.observation().ok(),
        world: env.world(),
    };
    let planned = planner.plan(&context)?;
    if let Some(v) = planned.candidate.and_then(|i| visited.get_mut(i)) {
        *v = true;
    }
    Ok(planned)
}

/// Runs one planner for `views` views on a scene.
pub fn run_episode(
    env: &mut ViewEnv,
    scene: &Scene,
    seed: u64,
    planner: &mut dyn ViewpointPlanner,
    candidates: &[Candidate],
    views: usize,
) -> Result<(EpisodeOutcome, EpisodeTimings), PlanError> {
    env.reset(scene, seed)?;
    planner.reset(seed);
    let mut outcome = EpisodeOutcome::after_3p(env, seed)?;
    let mut timings = EpisodeTimings::default();
    run_views(env, planner, candidates, views, &mut outcome, &mut timings)?;
    Ok((outcome, timings))
}

/// Lets a planner take up to `views` views of the environment's running episode (until the environment ends
/// the phase), adding them to `outcome` and their planning times to `timings`. The push pipeline calls it again after every push.
pub fn run_views(
    env: &mut ViewEnv,
    planner: &mut dyn ViewpointPlanner,
    candidates: &[Candidate],
    views: usize,
    outcome: &mut EpisodeOutcome,
    timings: &mut EpisodeTimings,
) -> Result<(), PlanError> {
    let mut visited = vec![false; candidates.len()];
    for step in 0..views {
        let t0 = Instant::now();
        let planned = plan_next(env, planner, candidates, &mut visited, step)?;
        timings.plan_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let action = env.action_space().to_action(&planned.pose);
        let result = env.step(&action)?;
        outcome.views += 1;
        outcome.poses.push(planned.pose);
        outcome.entropy_final = result.info.entropy;
        outcome.per_view.push(ViewMetrics::of(env)?);
        if result.info.collision {
            outcome.collisions += 1;
        }
        if result.terminated || result.truncated {
            break;
        }
    }
    Ok(())
}
