//! The paired comparison of viewpoint planners (the paper's Table I): every planner on the same scenes, from
//! the same 3P map, with the same candidate views and the same number of views; entropy reduction relative to
//! 3P, planning time, t-tests.

use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_env::{TerminationConfig, ViewEnv};
use vpush_sim::Scene;
use vpush_views::{
    check_probe_budget, run_episode, sample_candidates, EpisodeOutcome, EpisodeTimings, GainConfig,
    PlanError, ViewpointPlanner,
};

use crate::harness::all_pairs;
use crate::stats::{mean, percentile, standard_error};
use crate::{EvalError, Harness, PairComparison};

/// How an evaluation of viewpoint planners runs.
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

/// Per-planner summary.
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
    /// Collisions over all episodes.
    pub collisions: usize,
    /// Entropy reduction per scene, percent, in scene order.
    pub entropy_reduction: Vec<f64>,
}

/// How long a planner took to plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodTimings {
    /// Planner name.
    pub method: String,
    /// Median planning time per step, milliseconds.
    pub plan_ms_median: f64,
    /// 95th percentile of the planning time per step, milliseconds.
    pub plan_ms_p95: f64,
}

/// The comparison of viewpoint planners.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewsReport {
    /// Scene seeds, in order.
    pub seeds: Vec<u64>,
    /// Mean h(M) after 3P over the scenes (the reference every reduction is measured from).
    pub entropy_3p_mean: f64,
    /// Per method.
    pub methods: Vec<MethodSummary>,
    /// Every pair.
    pub paired_t: Vec<PairComparison>,
    /// Every episode, per scene, in method order.
    pub episodes: Vec<Vec<EpisodeOutcome>>,
    /// The planner that stopped by itself and set every other planner's number of views per scene, if any.
    pub views_set_by: Option<String>,
}

/// The timings of a [`ViewsReport`], kept beside it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViewsTimings {
    /// Per method, in the report's order.
    pub methods: Vec<MethodTimings>,
    /// Every episode's planning times, per scene, in method order.
    pub episodes: Vec<Vec<EpisodeTimings>>,
}

/// The factory of planners by name: the baselines of [`vpush_views::make_planner`], or a binary's own with
/// learned planners.
pub type PlannerFactory<'a> =
    dyn Fn(&str) -> Result<Box<dyn ViewpointPlanner>, PlanError> + Sync + 'a;

/// Runs every planner on every scene and summarises.
///
/// A planner that [stops by itself](ViewpointPlanner::stops_itself) runs first on each scene under the
/// environment's termination rule (at most `termination.max_steps` views); every other planner then takes as
/// many views as it did on that scene. Without one, every planner takes `eval.views` views.
pub fn evaluate_views(
    harness: &Harness<'_>,
    eval: &EvalConfig,
    factory: &PlannerFactory<'_>,
    planners: &[&str],
    seeds: &[u64],
) -> Result<(ViewsReport, ViewsTimings), EvalError> {
    if planners.is_empty() || seeds.is_empty() {
        return Err(EvalError::Empty("need at least one planner and one scene"));
    }
    let mut leader = None;
    for (k, name) in planners.iter().enumerate() {
        if factory(name)?.stops_itself() && leader.is_none() {
            leader = Some(k);
        }
    }
    let per_scene = harness.run_scenes(seeds, |seed, scene| {
        scene_episodes(harness, eval, factory, planners, leader, seed, scene)
    })?;
    let (episodes, episode_timings): (Vec<Vec<_>>, Vec<Vec<_>>) = per_scene
        .into_iter()
        .map(|scene| scene.into_iter().unzip())
        .unzip();
    let mut methods = Vec::with_capacity(planners.len());
    let mut timings = ViewsTimings::default();
    for (k, name) in planners.iter().enumerate() {
        let scene_episodes: Vec<&EpisodeOutcome> = episodes.iter().map(|s| &s[k]).collect();
        let reduction: Vec<f64> = scene_episodes
            .iter()
            .map(|e| e.entropy_reduction_pct())
            .collect();
        let views: Vec<f64> = scene_episodes.iter().map(|e| e.views as f64).collect();
        methods.push(MethodSummary {
            method: name.to_string(),
            entropy_reduction_mean: mean(&reduction),
            entropy_reduction_se: standard_error(&reduction),
            views_mean: mean(&views),
            collisions: scene_episodes.iter().map(|e| e.collisions).sum(),
            entropy_reduction: reduction,
        });
        let times: Vec<f64> = episode_timings
            .iter()
            .flat_map(|s| s[k].plan_ms.iter().copied())
            .collect();
        timings.methods.push(MethodTimings {
            method: name.to_string(),
            plan_ms_median: percentile(&times, 50.0),
            plan_ms_p95: percentile(&times, 95.0),
        });
    }
    timings.episodes = episode_timings;
    let entropy_3p: Vec<f64> = episodes
        .iter()
        .filter_map(|s| s.first())
        .map(|e| f64::from(e.entropy_3p))
        .collect();
    let report = ViewsReport {
        seeds: seeds.to_vec(),
        entropy_3p_mean: mean(&entropy_3p),
        paired_t: all_pairs(&methods, |m| m.method.clone(), |m| &m.entropy_reduction),
        methods,
        episodes,
        views_set_by: leader.map(|k| planners[k].to_string()),
    };
    Ok((report, timings))
}

/// Every planner on one scene: the leader first (if any) under the termination rule, then the others for as
/// many views as it took (or `eval.views`), all from the same candidates.
fn scene_episodes(
    harness: &Harness<'_>,
    eval: &EvalConfig,
    factory: &PlannerFactory<'_>,
    planners: &[&str],
    leader: Option<usize>,
    seed: u64,
    scene: &Scene,
) -> Result<Vec<(EpisodeOutcome, EpisodeTimings)>, EvalError> {
    let setup = harness.setup;
    let arm = setup.arm(scene);
    let space = &setup.env().action_space;
    let candidates = sample_candidates(
        eval.candidates,
        seed,
        space,
        setup.camera(),
        &eval.gain,
        &arm,
    )?;
    let mut outcomes: Vec<Option<(EpisodeOutcome, EpisodeTimings)>> = vec![None; planners.len()];
    let mut views = eval.views;
    if let Some(k) = leader {
        let mut env = ViewEnv::new(setup);
        let mut planner = factory(planners[k])?;
        let max = setup.env().termination.max_steps;
        let run = run_episode(&mut env, scene, seed, planner.as_mut(), &candidates, max)?;
        views = run.0.views.max(1);
        outcomes[k] = Some(run);
    }
    // The others take a fixed number of views: the h(M) rule never ends their episodes early.
    let fixed = TerminationConfig {
        min_steps: usize::MAX,
        max_steps: views,
        ..setup.env().termination.clone()
    };
    let mut env = ViewEnv::new(setup).with_termination(fixed)?;
    for (k, name) in planners.iter().enumerate() {
        if outcomes[k].is_none() {
            let mut planner = factory(name)?;
            let run = run_episode(&mut env, scene, seed, planner.as_mut(), &candidates, views)?;
            outcomes[k] = Some(run);
        }
    }
    Ok(outcomes.into_iter().flatten().collect())
}
