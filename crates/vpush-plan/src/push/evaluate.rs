//! The paired evaluation of push scorers (the paper's Table II): every scorer on the same scenes after the same
//! viewpoint planner; entropy reduction relative to the map after viewpoint planning, displacement, pushes,
//! drops, with standard errors and paired t-tests.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_sim::PhysicsConfig;

use crate::stats::{mean, paired_t_test, percentile, standard_error};
use crate::{
    run_pipeline, GainConfig, PairComparison, PipelineConfig, PipelineOutcome, PlanError,
    PushRecord, PushSanity, PushScorer, ViewEnv, ViewpointPlanner,
};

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
    /// Median wall time of a push decision (proposals, arm check, scorer), milliseconds.
    pub decision_ms_median: f64,
    /// Its 95th percentile, milliseconds.
    pub decision_ms_p95: f64,
    /// Physics sanity over all its pushes.
    #[serde(flatten)]
    pub physics: PushSanity,
    /// Per scene: entropy reduction, percent.
    pub entropy_reduction: Vec<f64>,
    /// Per scene: summed displacement, metres.
    pub displacement_m: Vec<f64>,
    /// Per scene: 1 if an object dropped.
    pub drops: Vec<f64>,
}

/// The whole push evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushEvalReport {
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
    /// Every pipeline run, per scene, in method order.
    pub runs: Vec<Vec<PipelineOutcome>>,
}

/// Makes a push scorer by name.
pub type ScorerFactory<'a> = dyn Fn(&str) -> Result<Box<dyn PushScorer>, PlanError> + Sync + 'a;
/// Makes the viewpoint planner.
pub type ViewPlannerFactory<'a> =
    dyn Fn() -> Result<Box<dyn ViewpointPlanner>, PlanError> + Sync + 'a;
/// Makes an environment.
pub type EnvFactory<'a> = dyn Fn() -> Result<ViewEnv, PlanError> + Sync + 'a;

/// What the push evaluation needs.
pub struct PushEvalSetup<'a> {
    /// A fresh environment (it samples the scenes by seed).
    pub make_env: &'a EnvFactory<'a>,
    /// The viewpoint planner by name.
    pub make_planner: &'a ViewPlannerFactory<'a>,
    /// Push scorers by name.
    pub make_scorer: &'a ScorerFactory<'a>,
    /// The pipeline (its push length is replaced by each of `lengths_m`).
    pub pipeline: PipelineConfig,
    /// Probe rays of the baselines' candidate views.
    pub gain: GainConfig,
    /// Physics.
    pub physics: PhysicsConfig,
    /// Called after each scene.
    pub on_scene_done: &'a (dyn Fn() + Sync),
}

fn pairs(
    methods: &[PushMethodSummary],
    pick: impl Fn(&PushMethodSummary) -> &[f64],
) -> Vec<PairComparison> {
    let mut out = Vec::new();
    let name = |m: &PushMethodSummary| format!("{}@{:.0}cm", m.method, 100.0 * m.length_m);
    for i in 0..methods.len() {
        for j in i + 1..methods.len() {
            out.push(PairComparison {
                a: name(&methods[i]),
                b: name(&methods[j]),
                test: paired_t_test(pick(&methods[i]), pick(&methods[j])),
            });
        }
    }
    out
}

/// Runs every scorer at every push length on every scene (scenes in parallel) and summarises.
pub fn evaluate_pushes(
    setup: &PushEvalSetup<'_>,
    planner_name: &str,
    scorers: &[&str],
    lengths_m: &[f32],
    seeds: &[u64],
) -> Result<PushEvalReport, PlanError> {
    if scorers.is_empty() || lengths_m.is_empty() || seeds.is_empty() {
        return Err(PlanError::InvalidConfig(
            "need at least one scorer, one push length and one scene".into(),
        ));
    }
    let combos: Vec<(&str, f32)> = scorers
        .iter()
        .flat_map(|s| lengths_m.iter().map(move |l| (*s, *l)))
        .collect();
    let runs: Vec<Vec<PipelineOutcome>> = seeds
        .par_iter()
        .map(|&seed| -> Result<Vec<PipelineOutcome>, PlanError> {
            let mut env = (setup.make_env)()?;
            let out = combos
                .iter()
                .map(|(name, length)| {
                    let mut config = setup.pipeline.clone();
                    config.proposals.length_m = *length;
                    let mut planner = (setup.make_planner)()?;
                    let mut scorer = (setup.make_scorer)(name)?;
                    run_pipeline(
                        &mut env,
                        seed,
                        planner.as_mut(),
                        scorer.as_mut(),
                        &config,
                        &setup.gain,
                        &setup.physics,
                    )
                })
                .collect::<Result<Vec<_>, _>>()?;
            (setup.on_scene_done)();
            Ok(out)
        })
        .collect::<Result<_, _>>()?;
    let methods: Vec<PushMethodSummary> = combos
        .iter()
        .enumerate()
        .map(|(k, (name, length))| {
            let scene_runs: Vec<&PipelineOutcome> = runs.iter().map(|r| &r[k]).collect();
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
            let decisions: Vec<f64> = pushes.iter().map(|p| p.decision_ms).collect();
            PushMethodSummary {
                method: name.to_string(),
                length_m: *length,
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
                proposals_mean: mean(
                    &pushes
                        .iter()
                        .map(|p| p.proposals as f64)
                        .collect::<Vec<_>>(),
                ),
                executable_mean: mean(
                    &pushes
                        .iter()
                        .map(|p| p.executable as f64)
                        .collect::<Vec<_>>(),
                ),
                decision_ms_median: percentile(&decisions, 50.0),
                decision_ms_p95: percentile(&decisions, 95.0),
                physics: pushes.iter().fold(PushSanity::default(), |mut s, p| {
                    s.add(&p.outcome);
                    s
                }),
                entropy_reduction: reduction,
                displacement_m: displacement,
                drops,
            }
        })
        .collect();
    Ok(PushEvalReport {
        seeds: seeds.to_vec(),
        planner: planner_name.to_string(),
        entropy_t: pairs(&methods, |m| &m.entropy_reduction),
        displacement_t: pairs(&methods, |m| &m.displacement_m),
        drop_t: pairs(&methods, |m| &m.drops),
        methods,
        runs,
    })
}
