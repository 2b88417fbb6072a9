//! The paired comparison of push scorers (the paper's Table II): every scorer at every push length on the same
//! scenes after the same viewpoint planner; entropy reduction relative to the map after viewpoint planning,
//! displacement, pushes, drops, with standard errors and paired t-tests.

use serde::{Deserialize, Serialize};
use vpush_env::{MapAccuracy, ViewEnv};
use vpush_push::{
    run_pipeline, PipelineConfig, PipelineOutcome, PipelineTimings, PushError, PushRecord,
    PushSanity, PushScorer,
};
use vpush_sim::Scene;
use vpush_views::{GainConfig, PlanError, ViewpointPlanner};

use crate::harness::{all_pairs, record_episode};
use crate::stats::{mean, paired_t_test, percentile, standard_error};
use crate::{AccuracySummary, EvalError, Harness, MeanSe, PairComparison};

/// Per-scorer summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushMethodSummary {
    /// Scorer name.
    pub method: String,
    /// Push length, metres.
    pub length_m: f32,
    /// Mean entropy reduction by pushing, relative to the map after viewpoint planning, percent.
    pub entropy_reduction_mean: f64,
    /// Its standard error.
    pub entropy_reduction_se: f64,
    /// Two-sided p-value of a one-sample t-test of the entropy reduction against zero: whether pushing
    /// reduced h(M) beyond viewpoint planning alone (None when undefined, e.g. every scene equal).
    pub entropy_reduction_p_vs_zero: Option<f64>,
    /// Mean summed displacement of all object centres over the pipeline, metres.
    pub displacement_mean_m: f64,
    /// Its standard error.
    pub displacement_se_m: f64,
    /// Mean pushes per scene.
    pub pushes_mean: f64,
    /// Share of scenes in which an object dropped.
    pub drop_rate: f64,
    /// Mean proposals per push decision.
    pub proposals_mean: f64,
    /// Mean proposals the arm could execute per push decision.
    pub executable_mean: f64,
    /// Physics sanity over all its pushes.
    #[serde(flatten)]
    pub physics: PushSanity,
    /// Per scene: entropy reduction, percent.
    pub entropy_reduction: Vec<f64>,
    /// Per scene: summed displacement, metres.
    pub displacement_m: Vec<f64>,
    /// Per scene: 1 if an object dropped.
    pub drops: Vec<f64>,
    /// mIoU after the first viewpoint phase, against the scene before any push.
    pub miou_after_views: MeanSe,
    /// mIoU at the end, against the scene after the pushes.
    pub miou_final: MeanSe,
    /// The end's map against the truth, in full.
    pub accuracy_final: AccuracySummary,
    /// How much the pushes changed the scene ([`PipelineOutcome::truth_change`]).
    pub truth_change: MeanSe,
    /// Per scene: the change of mIoU from after the first viewpoint phase to the end.
    pub miou_change: Vec<f64>,
}

/// How long a scorer's push decisions took.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushMethodTimings {
    /// Scorer name.
    pub method: String,
    /// Push length, metres.
    pub length_m: f32,
    /// Median wall time of a push decision (proposals, arm check, scorer), milliseconds.
    pub decision_ms_median: f64,
    /// Its 95th percentile, milliseconds.
    pub decision_ms_p95: f64,
}

/// The comparison of push scorers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushesReport {
    /// Scene seeds.
    pub seeds: Vec<u64>,
    /// The viewpoint planner every scorer followed.
    pub planner: String,
    /// Per (scorer, length).
    pub methods: Vec<PushMethodSummary>,
    /// Paired t-tests on the entropy reduction.
    pub entropy_t: Vec<PairComparison>,
    /// Paired t-tests on the displacement.
    pub displacement_t: Vec<PairComparison>,
    /// Paired t-tests on the drops (a paired test of the per-scene 0/1 outcomes).
    pub drop_t: Vec<PairComparison>,
    /// Paired t-tests on the change of mIoU.
    pub miou_change_t: Vec<PairComparison>,
    /// Every pipeline run, per scene, in method order.
    pub runs: Vec<Vec<PipelineOutcome>>,
}

/// The timings of a [`PushesReport`], kept beside it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PushesTimings {
    /// Per (scorer, length), in the report's order.
    pub methods: Vec<PushMethodTimings>,
    /// Every run's timings, per scene, in method order.
    pub runs: Vec<Vec<PipelineTimings>>,
}

/// Makes a push scorer by name.
pub type ScorerFactory<'a> = dyn Fn(&str) -> Result<Box<dyn PushScorer>, PushError> + Sync + 'a;
/// Makes the viewpoint planner.
pub type ViewPlannerFactory<'a> =
    dyn Fn() -> Result<Box<dyn ViewpointPlanner>, PlanError> + Sync + 'a;

/// What the push comparison runs besides the harness.
pub struct PushesSetup<'a> {
    /// The viewpoint planner before and between the pushes.
    pub make_planner: &'a ViewPlannerFactory<'a>,
    /// Push scorers by name.
    pub make_scorer: &'a ScorerFactory<'a>,
    /// The pipeline (its push length is replaced by each of the lengths compared).
    pub pipeline: PipelineConfig,
    /// Probe rays of the baselines' candidate views.
    pub gain: GainConfig,
}

/// Every (scorer, push length) through the pipeline on a run of scenes: what one shard of a push evaluation
/// holds, and what its summary is computed from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushRuns {
    /// The viewpoint planner every scorer followed.
    pub planner: String,
    /// The (scorer, push length in metres) compared, in order.
    pub methods: Vec<(String, f32)>,
    /// Scene seeds, in order.
    pub seeds: Vec<u64>,
    /// Per scene, per method.
    pub runs: Vec<Vec<PipelineOutcome>>,
    /// Their timings, beside them.
    pub timings: Vec<Vec<PipelineTimings>>,
}

impl PushRuns {
    /// The runs of consecutive shards, in order, as one.
    pub fn join(parts: Vec<PushRuns>) -> Result<Self, EvalError> {
        let mut parts = parts.into_iter();
        let mut all = parts.next().ok_or(EvalError::Empty("no shard to join"))?;
        for part in parts {
            if part.planner != all.planner || part.methods != all.methods {
                return Err(EvalError::Mismatch(format!(
                    "shards of different methods: {} {:?} and {} {:?}",
                    all.planner, all.methods, part.planner, part.methods
                )));
            }
            all.seeds.extend(part.seeds);
            all.runs.extend(part.runs);
            all.timings.extend(part.timings);
        }
        Ok(all)
    }

    /// The report and its timings.
    pub fn summarise(&self) -> (PushesReport, PushesTimings) {
        let mut methods = Vec::with_capacity(self.methods.len());
        let mut timings = PushesTimings::default();
        for (k, (name, length)) in self.methods.iter().enumerate() {
            let scene_runs: Vec<&PipelineOutcome> = self.runs.iter().map(|r| &r[k]).collect();
            methods.push(summarise(name, *length, &scene_runs));
            let decisions: Vec<f64> = self
                .timings
                .iter()
                .flat_map(|r| r[k].decision_ms.iter().copied())
                .collect();
            timings.methods.push(PushMethodTimings {
                method: name.clone(),
                length_m: *length,
                decision_ms_median: percentile(&decisions, 50.0),
                decision_ms_p95: percentile(&decisions, 95.0),
            });
        }
        timings.runs = self.timings.clone();
        let name = |m: &PushMethodSummary| format!("{}@{:.0}cm", m.method, 100.0 * m.length_m);
        let report = PushesReport {
            seeds: self.seeds.clone(),
            planner: self.planner.clone(),
            entropy_t: all_pairs(&methods, name, |m| &m.entropy_reduction),
            displacement_t: all_pairs(&methods, name, |m| &m.displacement_m),
            drop_t: all_pairs(&methods, name, |m| &m.drops),
            miou_change_t: all_pairs(&methods, name, |m| &m.miou_change),
            methods,
            runs: self.runs.clone(),
        };
        (report, timings)
    }
}

/// Runs every scorer at every push length on every scene and summarises: [`run_push_scenes`], then
/// [`PushRuns::summarise`].
pub fn evaluate_pushes(
    harness: &Harness<'_>,
    setup: &PushesSetup<'_>,
    planner_name: &str,
    scorers: &[&str],
    lengths_m: &[f32],
    seeds: &[u64],
) -> Result<(PushesReport, PushesTimings), EvalError> {
    Ok(run_push_scenes(harness, setup, planner_name, scorers, lengths_m, seeds)?.summarise())
}

/// Runs every scorer at every push length on every scene.
pub fn run_push_scenes(
    harness: &Harness<'_>,
    setup: &PushesSetup<'_>,
    planner_name: &str,
    scorers: &[&str],
    lengths_m: &[f32],
    seeds: &[u64],
) -> Result<PushRuns, EvalError> {
    if scorers.is_empty() || lengths_m.is_empty() || seeds.is_empty() {
        return Err(EvalError::Empty(
            "need at least one scorer, one push length and one scene",
        ));
    }
    let combos: Vec<(&str, f32)> = scorers
        .iter()
        .flat_map(|s| lengths_m.iter().map(move |l| (*s, *l)))
        .collect();
    let per_scene = harness.run_scenes(seeds, |seed, scene| {
        scene_runs(harness, setup, &combos, seed, scene)
    })?;
    let (runs, timings): (Vec<Vec<_>>, Vec<Vec<_>>) = per_scene
        .into_iter()
        .map(|scene| scene.into_iter().unzip())
        .unzip();
    Ok(PushRuns {
        planner: planner_name.to_string(),
        methods: combos.iter().map(|(s, l)| (s.to_string(), *l)).collect(),
        seeds: seeds.to_vec(),
        runs,
        timings,
    })
}

/// Every (scorer, length) through the pipeline on one scene.
fn scene_runs(
    harness: &Harness<'_>,
    setup: &PushesSetup<'_>,
    combos: &[(&str, f32)],
    seed: u64,
    scene: &Scene,
) -> Result<Vec<(PipelineOutcome, PipelineTimings)>, EvalError> {
    let mut env = ViewEnv::new(harness.setup);
    env.record(harness.record.is_some());
    combos
        .iter()
        .map(|(name, length)| {
            let mut config = setup.pipeline.clone();
            config.proposals.length_m = *length;
            let mut planner = (setup.make_planner)()?;
            let mut scorer = (setup.make_scorer)(name)?;
            let run = run_pipeline(
                &mut env,
                scene,
                seed,
                planner.as_mut(),
                scorer.as_mut(),
                &config,
                &setup.gain,
            )?;
            let method = format!("{name}@{length}");
            let (outcome, _) = &run;
            let entropy = outcome.views.entropy_final;
            record_episode(harness, &mut env, &method, seed, &outcome.pushes, entropy)?;
            Ok(run)
        })
        .collect()
}

/// The summary of one (scorer, length) over the scenes.
fn summarise(name: &str, length_m: f32, scene_runs: &[&PipelineOutcome]) -> PushMethodSummary {
    let reduction: Vec<f64> = scene_runs
        .iter()
        .map(|r| r.push_entropy_reduction_pct())
        .collect();
    let displacement: Vec<f64> = scene_runs
        .iter()
        .map(|r| r.displacement_m.iter().map(|d| f64::from(*d)).sum())
        .collect();
    let drops: Vec<f64> = scene_runs
        .iter()
        .map(|r| f64::from(u8::from(r.dropped)))
        .collect();
    let pushes: Vec<&PushRecord> = scene_runs.iter().flat_map(|r| &r.pushes).collect();
    let miou_after_views: Vec<f64> = scene_runs
        .iter()
        .map(|r| r.accuracy_after_views.miou)
        .collect();
    let finals: Vec<MapAccuracy> = scene_runs
        .iter()
        .map(|r| r.views.final_accuracy())
        .collect();
    let miou_change: Vec<f64> = finals
        .iter()
        .zip(&miou_after_views)
        .map(|(f, a)| f.miou - a)
        .collect();
    let truth_change: Vec<f64> = scene_runs.iter().map(|r| r.truth_change).collect();
    let per_push = |f: fn(&PushRecord) -> usize| -> f64 {
        mean(&pushes.iter().map(|p| f(p) as f64).collect::<Vec<_>>())
    };
    PushMethodSummary {
        method: name.to_string(),
        length_m,
        entropy_reduction_mean: mean(&reduction),
        entropy_reduction_se: standard_error(&reduction),
        entropy_reduction_p_vs_zero: paired_t_test(&reduction, &vec![0.0; reduction.len()])
            .map(|t| t.p_value),
        displacement_mean_m: mean(&displacement),
        displacement_se_m: standard_error(&displacement),
        pushes_mean: mean(
            &scene_runs
                .iter()
                .map(|r| r.pushes.len() as f64)
                .collect::<Vec<_>>(),
        ),
        drop_rate: mean(&drops),
        proposals_mean: per_push(|p| p.proposals),
        executable_mean: per_push(|p| p.executable),
        physics: pushes.iter().fold(PushSanity::default(), |mut s, p| {
            s.add(&p.outcome);
            s
        }),
        entropy_reduction: reduction,
        displacement_m: displacement,
        drops,
        miou_after_views: MeanSe::of(&miou_after_views),
        miou_final: MeanSe::of(&finals.iter().map(|a| a.miou).collect::<Vec<_>>()),
        accuracy_final: AccuracySummary::of(finals.iter()),
        truth_change: MeanSe::of(&truth_change),
        miou_change,
    }
}
