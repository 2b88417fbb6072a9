//! The paired evaluation harness: every planner on the same scenes, from the same 3P map, with the same
//! candidate views and the same number of views; entropy reduction relative to 3P, planning time, t-tests.

use std::time::Instant;
use vpush_core::setting::check;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_map::MapConfig;
use vpush_sim::{CameraConfig, Scene, ToolTipPose};

use crate::stats::{mean, paired_t_test, percentile, standard_error, PairedT};
use crate::{
    sample_candidates, Candidate, EnvConfig, GainConfig, Gmc, PlanContext, PlanError,
    RandomPlanner, Rse, ViewEnv, ViewpointPlanner,
};

/// The planners `make_planner` knows.
pub const PLANNER_NAMES: [&str; 3] = ["random", "rse", "gmc"];

/// How an evaluation runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Views after 3P per episode (the paper's agent used 4.94 on average).
    pub views: usize,
    /// Candidate views sampled per scene, shared by every planner.
    pub candidates: usize,
    /// The probe rays of predicted gain.
    pub gain: GainConfig,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            views: 5,
            candidates: 128,
            gain: GainConfig::default(),
        }
    }
}

impl EvalConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), PlanError> {
        check("eval.views", self.views, 1, 1000)?;
        check("eval.candidates", self.candidates, 1, 4096)?;
        self.gain.validate()?;
        check_probe_budget("eval.candidates", self.candidates, &self.gain)
    }
}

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
        return Err(PlanError::InvalidConfig(format!(
            "{name} = {candidates} candidates of {} x {} probe rays cast {rays} rays per planning step, more than {MAX_PROBE_RAYS_PER_STEP}",
            gain.rays_x, gain.rays_y
        )));
    }
    Ok(())
}

/// A planner by name.
pub fn make_planner(name: &str, gain: &GainConfig) -> Result<Box<dyn ViewpointPlanner>, PlanError> {
    match name {
        "random" => Ok(Box::new(RandomPlanner::new(0))),
        "rse" => Ok(Box::new(Rse::new(gain.clone()))),
        "gmc" => Ok(Box::new(Gmc::new(gain.clone()))),
        other => Err(PlanError::InvalidConfig(format!(
            "unknown planner '{other}'; known: {}",
            PLANNER_NAMES.join(", ")
        ))),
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
    /// Wall time of each planning step, milliseconds (planning alone, not rendering or physics).
    pub plan_ms: Vec<f64>,
    /// Steps refused as collisions.
    pub collisions: usize,
    /// The chosen poses.
    pub poses: Vec<ToolTipPose>,
}

impl EpisodeOutcome {
    /// The outcome of an episode that has only run 3P so far.
    pub fn after_3p(seed: u64, entropy_3p: f32) -> Self {
        Self {
            seed,
            entropy_3p,
            entropy_final: entropy_3p,
            views: 0,
            plan_ms: Vec::new(),
            collisions: 0,
            poses: Vec::new(),
        }
    }

    /// Entropy reduction relative to 3P, percent.
    pub fn entropy_reduction_pct(&self) -> f64 {
        if self.entropy_3p <= 0.0 {
            return 0.0;
        }
        100.0 * f64::from(self.entropy_3p - self.entropy_final) / f64::from(self.entropy_3p)
    }
}

/// Asks a planner for the next view of the environment's episode and marks the chosen candidate visited.
pub fn plan_next(
    env: &ViewEnv,
    planner: &mut dyn ViewpointPlanner,
    candidates: &[Candidate],
    visited: &mut [bool],
    step: usize,
) -> Result<crate::PlannedView, PlanError> {
    let (map, current) = match (env.map(), env.pose()) {
        (Some(m), Some(p)) => (m, p),
        _ => {
            return Err(PlanError::State(
                "the environment has no episode; call reset".into(),
            ))
        }
    };
    let context = PlanContext {
        map,
        current: &current,
        camera: env.camera(),
        candidates,
        visited,
        step,
        observation: env.observation().ok(),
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
) -> Result<EpisodeOutcome, PlanError> {
    env.reset(scene, seed)?;
    planner.reset(seed);
    let entropy_3p = env.entropy_3p().unwrap_or(1.0);
    let mut outcome = EpisodeOutcome::after_3p(seed, entropy_3p);
    run_views(env, planner, candidates, views, &mut outcome)?;
    Ok(outcome)
}

/// Lets a planner take up to `views` views of the environment's running episode (until the environment ends
/// the phase), adding them to `outcome`. The push pipeline calls it again after every push.
pub fn run_views(
    env: &mut ViewEnv,
    planner: &mut dyn ViewpointPlanner,
    candidates: &[Candidate],
    views: usize,
    outcome: &mut EpisodeOutcome,
) -> Result<(), PlanError> {
    let mut visited = vec![false; candidates.len()];
    for step in 0..views {
        let t0 = Instant::now();
        let planned = plan_next(env, planner, candidates, &mut visited, step)?;
        outcome.plan_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let action = env.config().action_space.to_action(&planned.pose);
        let result = env.step(&action)?;
        outcome.views += 1;
        outcome.poses.push(planned.pose);
        outcome.entropy_final = result.info.entropy;
        if result.info.collision {
            outcome.collisions += 1;
        }
        if result.terminated || result.truncated {
            break;
        }
    }
    Ok(())
}

/// Per-method summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// Planner name.
    pub method: String,
    /// Mean entropy reduction relative to 3P, percent.
    pub entropy_reduction_mean: f64,
    /// Its standard error, percent.
    pub entropy_reduction_se: f64,
    /// Mean number of views.
    pub views_mean: f64,
    /// Median planning time per step, milliseconds.
    pub plan_ms_median: f64,
    /// 95th percentile of the planning time per step, milliseconds.
    pub plan_ms_p95: f64,
    /// Collisions over all episodes.
    pub collisions: usize,
    /// Entropy reduction per scene, percent, in scene order.
    pub entropy_reduction: Vec<f64>,
}

/// A paired comparison of two methods.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairComparison {
    /// First method.
    pub a: String,
    /// Second method.
    pub b: String,
    /// The test of a - b.
    pub test: Option<PairedT>,
}

/// The whole evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Scene seeds, in order.
    pub seeds: Vec<u64>,
    /// Mean h(M) after 3P over the scenes (the reference every reduction is measured from).
    pub entropy_3p_mean: f64,
    /// Per method.
    pub methods: Vec<MethodSummary>,
    /// Every pair.
    pub paired_t: Vec<PairComparison>,
    /// Every episode.
    pub episodes: Vec<Vec<EpisodeOutcome>>,
    /// The planner that stopped by itself and set every other planner's number of views per scene, if any.
    pub views_set_by: Option<String>,
}

/// What the harness needs besides the planners.
pub struct EvalSetup<'a> {
    /// The environment's configuration (its termination applies to a planner that stops by itself; the others
    /// run a fixed number of views).
    pub env: EnvConfig,
    /// The camera.
    pub camera: CameraConfig,
    /// The map.
    pub map: MapConfig,
    /// The initial views.
    pub views_3p: Vec<ToolTipPose>,
    /// How the run goes.
    pub eval: EvalConfig,
    /// The scene of a seed.
    pub scene_for: &'a (dyn Fn(u64) -> Result<Scene, PlanError> + Sync),
    /// Called after each scene (for a progress bar).
    pub on_scene_done: &'a (dyn Fn() + Sync),
    /// Planners by name; `None` is [`make_planner`] (the baselines).
    pub make_planner: Option<&'a PlannerFactory<'a>>,
}

/// The factory of planners by name: the baselines of [`make_planner`]; a binary with learned planners passes its
/// own through [`EvalSetup::make_planner`].
pub type PlannerFactory<'a> =
    dyn Fn(&str) -> Result<Box<dyn ViewpointPlanner>, PlanError> + Sync + 'a;

/// Runs every planner on every scene (scenes in parallel) and summarises.
///
/// A planner that [stops by itself](ViewpointPlanner::stops_itself) runs first on each scene under the
/// environment's termination rule (at most `termination.max_steps` views); every other planner then takes as
/// many views as it did on that scene. Without one, every planner takes `eval.views` views.
pub fn evaluate(
    setup: &EvalSetup<'_>,
    planners: &[&str],
    seeds: &[u64],
) -> Result<EvalReport, PlanError> {
    let baselines = |name: &str| make_planner(name, &setup.eval.gain);
    let factory: &PlannerFactory<'_> = setup.make_planner.unwrap_or(&baselines);
    let mut leader = None;
    for (k, name) in planners.iter().enumerate() {
        if factory(name)?.stops_itself() && leader.is_none() {
            leader = Some(k);
        }
    }
    if setup.eval.views == 0 {
        return Err(PlanError::InvalidConfig("views must be at least 1".into()));
    }
    let mut fixed_views = setup.env.clone();
    fixed_views.termination.min_steps = usize::MAX;
    let per_scene: Vec<Vec<EpisodeOutcome>> = seeds
        .par_iter()
        .map(|&seed| -> Result<Vec<EpisodeOutcome>, PlanError> {
            let scene = (setup.scene_for)(seed)?;
            let arm = crate::ArmInScene::new(&scene, &setup.camera, setup.env.motion.clone());
            let candidates = sample_candidates(
                setup.eval.candidates,
                seed,
                &setup.env.action_space,
                &setup.camera,
                &setup.eval.gain,
                &arm,
            )?;
            let env_with = |config: EnvConfig| {
                ViewEnv::new(
                    config,
                    setup.camera.clone(),
                    setup.map.clone(),
                    setup.views_3p.clone(),
                )
            };
            let mut outcomes: Vec<Option<EpisodeOutcome>> = vec![None; planners.len()];
            let mut views = setup.eval.views;
            if let Some(k) = leader {
                let mut env = env_with(setup.env.clone())?;
                let mut planner = factory(planners[k])?;
                let max = setup.env.termination.max_steps;
                let outcome =
                    run_episode(&mut env, &scene, seed, planner.as_mut(), &candidates, max)?;
                views = outcome.views.max(1);
                outcomes[k] = Some(outcome);
            }
            let mut config = fixed_views.clone();
            config.termination.max_steps = views;
            let mut env = env_with(config)?;
            for (k, name) in planners.iter().enumerate() {
                if outcomes[k].is_none() {
                    let mut planner = factory(name)?;
                    outcomes[k] = Some(run_episode(
                        &mut env,
                        &scene,
                        seed,
                        planner.as_mut(),
                        &candidates,
                        views,
                    )?);
                }
            }
            (setup.on_scene_done)();
            Ok(outcomes.into_iter().flatten().collect())
        })
        .collect::<Result<_, _>>()?;
    let methods: Vec<MethodSummary> = planners
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let episodes: Vec<&EpisodeOutcome> = per_scene.iter().map(|s| &s[k]).collect();
            let reduction: Vec<f64> = episodes.iter().map(|e| e.entropy_reduction_pct()).collect();
            let times: Vec<f64> = episodes
                .iter()
                .flat_map(|e| e.plan_ms.iter().copied())
                .collect();
            MethodSummary {
                method: name.to_string(),
                entropy_reduction_mean: mean(&reduction),
                entropy_reduction_se: standard_error(&reduction),
                views_mean: mean(&episodes.iter().map(|e| e.views as f64).collect::<Vec<_>>()),
                plan_ms_median: percentile(&times, 50.0),
                plan_ms_p95: percentile(&times, 95.0),
                collisions: episodes.iter().map(|e| e.collisions).sum(),
                entropy_reduction: reduction,
            }
        })
        .collect();
    let mut paired_t = Vec::new();
    for i in 0..methods.len() {
        for j in i + 1..methods.len() {
            paired_t.push(PairComparison {
                a: methods[i].method.clone(),
                b: methods[j].method.clone(),
                test: paired_t_test(&methods[i].entropy_reduction, &methods[j].entropy_reduction),
            });
        }
    }
    let entropy_3p_mean = mean(
        &per_scene
            .iter()
            .filter_map(|s| s.first())
            .map(|e| f64::from(e.entropy_3p))
            .collect::<Vec<_>>(),
    );
    Ok(EvalReport {
        seeds: seeds.to_vec(),
        entropy_3p_mean,
        methods,
        paired_t,
        episodes: per_scene,
        views_set_by: leader.map(|k| planners[k].to_string()),
    })
}
