//! The paired comparison of viewpoint planners (the paper's Table I): every planner on the same scenes, from
//! the same 3P map, with the same candidate views and the same number of views; entropy reduction relative to
//! 3P, planning time, t-tests.

use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_env::{MapAccuracy, TerminationConfig, ViewEnv};
use vpush_sim::Scene;
use vpush_views::{
    check_probe_budget, run_episode, sample_candidates, EpisodeOutcome, EpisodeTimings, GainConfig,
    PlanError, ViewpointPlanner,
};

use crate::harness::{all_pairs, record_episode};
use crate::stats::{mean, percentile, standard_error};
use crate::{EvalError, Harness, PairComparison};

/// How an evaluation of viewpoint planners runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Views after 3P per episode (the paper's agent used 4.94 on average).
    pub views: usize,
    /// A planner that stops by itself (the paper's agent) sets the number of views of every planner on each
    /// scene; when false, every planner, that one too, takes `views` views.
    pub views_set_by_stopping_planner: bool,
    /// Candidate views sampled per scene, shared by every planner.
    pub candidates: usize,
    /// The probe rays of predicted gain.
    pub gain: GainConfig,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            views: 5,
            views_set_by_stopping_planner: true,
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

/// A mean with its standard error.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanSe {
    /// The mean.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
}

impl MeanSe {
    /// Of a sample (0 ± 0 when empty).
    pub fn of(values: &[f64]) -> Self {
        Self {
            mean: mean(values),
            se: standard_error(values),
        }
    }
}

/// The map after view `view` (0 is 3P), averaged over the episodes that took that many views.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ViewStep {
    /// Views after 3P.
    pub view: usize,
    /// Episodes that got this far.
    pub episodes: usize,
    /// h(M).
    pub entropy: MeanSe,
    /// mIoU over the interior.
    pub miou: MeanSe,
}

/// The final map's accuracy, averaged over the scenes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AccuracySummary {
    /// mIoU over the interior (unknown cells count as wrong).
    pub miou: MeanSe,
    /// mIoU over observed cells.
    pub miou_observed: MeanSe,
    /// Occupied IoU over the interior.
    pub occupied_iou: MeanSe,
    /// Free IoU over the interior.
    pub free_iou: MeanSe,
    /// Mean absolute height error over cells both call occupied, metres.
    pub height_mae_m: MeanSe,
    /// Label accuracy over truly occupied, observed cells.
    pub label_accuracy: MeanSe,
    /// Expected calibration error of the occupancy probability.
    pub ece: MeanSe,
    /// Share of truly occupied cells called free.
    pub false_free_rate: MeanSe,
}

impl AccuracySummary {
    /// Over the maps of `scenes`.
    pub fn of<'a>(scenes: impl Iterator<Item = &'a MapAccuracy> + Clone) -> Self {
        let over =
            |f: fn(&MapAccuracy) -> f64| MeanSe::of(&scenes.clone().map(f).collect::<Vec<_>>());
        Self {
            miou: over(|a| a.miou),
            miou_observed: over(|a| a.miou_observed),
            occupied_iou: over(|a| a.occupied_iou),
            free_iou: over(|a| a.free_iou),
            height_mae_m: over(|a| a.height_mae_m),
            label_accuracy: over(|a| a.label_accuracy),
            ece: over(|a| a.ece),
            false_free_rate: over(|a| a.false_free_rate),
        }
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
    /// The share of the oracle's mean gain over random that this planner reaches,
    /// (X - random) / (oracle - random), percent; None unless both ran.
    pub oracle_share_pct: Option<f64>,
    /// Mean number of views.
    pub views_mean: f64,
    /// Collisions over all episodes.
    pub collisions: usize,
    /// The final map against the truth.
    pub accuracy: AccuracySummary,
    /// The map after every view, for the curves.
    pub per_view: Vec<ViewStep>,
    /// Entropy reduction per scene, percent, in scene order.
    pub entropy_reduction: Vec<f64>,
    /// The final mIoU per scene, in scene order.
    pub miou: Vec<f64>,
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
    /// Mean mIoU after 3P.
    pub miou_3p_mean: f64,
    /// Per method.
    pub methods: Vec<MethodSummary>,
    /// Every pair, on the entropy reduction.
    pub paired_t: Vec<PairComparison>,
    /// Every pair, on the final mIoU.
    pub miou_t: Vec<PairComparison>,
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

/// Every planner's episodes on a run of scenes: what one shard of an evaluation holds, and what its summary is
/// computed from. Shards of one evaluation [join](ViewRuns::join) into the runs of all its scenes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewRuns {
    /// The planners, in order.
    pub planners: Vec<String>,
    /// The planner that stopped by itself and set the others' number of views, if any.
    pub views_set_by: Option<String>,
    /// Scene seeds, in order.
    pub seeds: Vec<u64>,
    /// Per scene, per planner.
    pub episodes: Vec<Vec<EpisodeOutcome>>,
    /// Their planning times, beside them.
    pub timings: Vec<Vec<EpisodeTimings>>,
}

impl ViewRuns {
    /// The runs of consecutive shards, in order, as one: the same planners, seeds concatenated.
    pub fn join(parts: Vec<ViewRuns>) -> Result<Self, EvalError> {
        let mut parts = parts.into_iter();
        let mut all = parts.next().ok_or(EvalError::Empty("no shard to join"))?;
        for part in parts {
            if part.planners != all.planners || part.views_set_by != all.views_set_by {
                return Err(EvalError::Mismatch(format!(
                    "shards of different planners: {:?} and {:?}",
                    all.planners, part.planners
                )));
            }
            all.seeds.extend(part.seeds);
            all.episodes.extend(part.episodes);
            all.timings.extend(part.timings);
        }
        Ok(all)
    }

    /// The report and its timings.
    pub fn summarise(&self) -> (ViewsReport, ViewsTimings) {
        let mut methods: Vec<MethodSummary> = (0..self.planners.len())
            .map(|k| self.method_summary(k))
            .collect();
        let mean_of = |name: &str| {
            methods
                .iter()
                .find(|m| m.method == name)
                .map(|m| m.entropy_reduction_mean)
        };
        if let (Some(oracle), Some(random)) = (mean_of("oracle"), mean_of("random")) {
            let span = oracle - random;
            for m in &mut methods {
                m.oracle_share_pct = (span.abs() > 1e-12)
                    .then(|| 100.0 * (m.entropy_reduction_mean - random) / span);
            }
        }
        let timings = ViewsTimings {
            methods: (0..self.planners.len())
                .map(|k| self.method_timings(k))
                .collect(),
            episodes: self.timings.clone(),
        };
        let first = |f: fn(&EpisodeOutcome) -> f64| {
            mean(
                &self
                    .episodes
                    .iter()
                    .filter_map(|s| s.first())
                    .map(f)
                    .collect::<Vec<_>>(),
            )
        };
        let report = ViewsReport {
            seeds: self.seeds.clone(),
            entropy_3p_mean: first(|e| f64::from(e.entropy_3p)),
            miou_3p_mean: first(|e| e.per_view.first().map_or(0.0, |m| m.accuracy.miou)),
            paired_t: all_pairs(&methods, |m| m.method.clone(), |m| &m.entropy_reduction),
            miou_t: all_pairs(&methods, |m| m.method.clone(), |m| &m.miou),
            methods,
            episodes: self.episodes.clone(),
            views_set_by: self.views_set_by.clone(),
        };
        (report, timings)
    }

    fn method_summary(&self, k: usize) -> MethodSummary {
        let episodes: Vec<&EpisodeOutcome> = self.episodes.iter().map(|s| &s[k]).collect();
        let reduction: Vec<f64> = episodes.iter().map(|e| e.entropy_reduction_pct()).collect();
        let finals: Vec<MapAccuracy> = episodes.iter().map(|e| e.final_accuracy()).collect();
        let views: Vec<f64> = episodes.iter().map(|e| e.views as f64).collect();
        let longest = episodes.iter().map(|e| e.per_view.len()).max().unwrap_or(0);
        let per_view = (0..longest)
            .map(|view| {
                let at: Vec<_> = episodes
                    .iter()
                    .filter_map(|e| e.per_view.get(view))
                    .collect();
                ViewStep {
                    view,
                    episodes: at.len(),
                    entropy: MeanSe::of(
                        &at.iter().map(|m| f64::from(m.entropy)).collect::<Vec<_>>(),
                    ),
                    miou: MeanSe::of(&at.iter().map(|m| m.accuracy.miou).collect::<Vec<_>>()),
                }
            })
            .collect();
        MethodSummary {
            method: self.planners[k].clone(),
            entropy_reduction_mean: mean(&reduction),
            entropy_reduction_se: standard_error(&reduction),
            oracle_share_pct: None,
            views_mean: mean(&views),
            collisions: episodes.iter().map(|e| e.collisions).sum(),
            accuracy: AccuracySummary::of(finals.iter()),
            per_view,
            entropy_reduction: reduction,
            miou: finals.iter().map(|a| a.miou).collect(),
        }
    }

    fn method_timings(&self, k: usize) -> MethodTimings {
        let times: Vec<f64> = self
            .timings
            .iter()
            .flat_map(|s| s[k].plan_ms.iter().copied())
            .collect();
        MethodTimings {
            method: self.planners[k].clone(),
            plan_ms_median: percentile(&times, 50.0),
            plan_ms_p95: percentile(&times, 95.0),
        }
    }
}

/// Runs every planner on every scene and summarises: [`run_view_scenes`], then [`ViewRuns::summarise`].
pub fn evaluate_views(
    harness: &Harness<'_>,
    eval: &EvalConfig,
    factory: &PlannerFactory<'_>,
    planners: &[&str],
    seeds: &[u64],
) -> Result<(ViewsReport, ViewsTimings), EvalError> {
    Ok(run_view_scenes(harness, eval, factory, planners, seeds)?.summarise())
}

/// Runs every planner on every scene.
///
/// A planner that [stops by itself](ViewpointPlanner::stops_itself) runs first on each scene under the
/// environment's termination rule (at most `termination.max_steps` views); every other planner then takes as
/// many views as it did on that scene. Without one, every planner takes `eval.views` views.
pub fn run_view_scenes(
    harness: &Harness<'_>,
    eval: &EvalConfig,
    factory: &PlannerFactory<'_>,
    planners: &[&str],
    seeds: &[u64],
) -> Result<ViewRuns, EvalError> {
    if planners.is_empty() || seeds.is_empty() {
        return Err(EvalError::Empty("need at least one planner and one scene"));
    }
    let mut leader = None;
    for (k, name) in planners.iter().enumerate() {
        if factory(name)?.stops_itself() && leader.is_none() && eval.views_set_by_stopping_planner {
            leader = Some(k);
        }
    }
    let per_scene = harness.run_scenes(seeds, |seed, scene| {
        scene_episodes(harness, eval, factory, planners, leader, seed, scene)
    })?;
    let (episodes, timings): (Vec<Vec<_>>, Vec<Vec<_>>) = per_scene
        .into_iter()
        .map(|scene| scene.into_iter().unzip())
        .unzip();
    Ok(ViewRuns {
        planners: planners.iter().map(|p| p.to_string()).collect(),
        views_set_by: leader.map(|k| planners[k].to_string()),
        seeds: seeds.to_vec(),
        episodes,
        timings,
    })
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
        env.record(harness.record.is_some());
        let mut planner = factory(planners[k])?;
        let max = setup.env().termination.max_steps;
        let run = run_episode(&mut env, scene, seed, planner.as_mut(), &candidates, max)?;
        record_episode(
            harness,
            &mut env,
            planners[k],
            seed,
            &[],
            run.0.entropy_final,
        )?;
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
    env.record(harness.record.is_some());
    for (k, name) in planners.iter().enumerate() {
        if outcomes[k].is_none() {
            let mut planner = factory(name)?;
            let run = run_episode(&mut env, scene, seed, planner.as_mut(), &candidates, views)?;
            record_episode(harness, &mut env, name, seed, &[], run.0.entropy_final)?;
            outcomes[k] = Some(run);
        }
    }
    Ok(outcomes.into_iter().flatten().collect())
}
