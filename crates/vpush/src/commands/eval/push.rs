//! `vpush eval push`: push scorers on the same scenes after the same viewpoint planner (the paper's Table II),
//! with the push-length ablation; JSON, Markdown and the trade-off chart.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args;
use serde::{Deserialize, Serialize};
use vpush_eval::{run_push_scenes, MeanSe, PushRuns, PushesReport, PushesSetup, PushesTimings};
use vpush_learn::{read_push_manifest, LearnedPushScorer, PushManifest};
use vpush_plot::{trade_off_chart, TradeOffPoint};
use vpush_push::{
    BlendedPushScorer, LookaheadPushScorer, PipelineConfig, PushError, PushScorer, PushUtility,
    PushValue, RandomPushScorer,
};

use crate::commands::eval::shard::{read_shards, write_shard};
use crate::commands::eval::{with_harness, write_t_tests, EvalScenes};
use crate::config::VpushConfig;
use crate::models::{load_push_scorer, ModelFiles, UsedModels, ViewPlanners};
use crate::output::{claim_output, write_atomically};
use crate::shipped::{model_dir, Shipped};
use crate::GIT_REV;
use vpush_env::Setup;

/// The push scorers there are.
const SCORER_NAMES: [&str; 4] = ["random", "learned", "lookahead", "learned+lookahead"];

/// Arguments of `vpush eval push`.
#[derive(Debug, Args)]
pub struct PushArgs {
    /// The push scorers, comma-separated (random, learned, lookahead, learned+lookahead).
    #[arg(long, value_delimiter = ',', default_value = "random")]
    pub pushers: Vec<String>,
    /// The push model directory (`push.json`, `push.safetensors`), for the scorers named `learned` and
    /// `learned+lookahead` [default: the shipped model, embedded in vpush]
    #[arg(long)]
    pub push_model: Option<PathBuf>,
    /// Push lengths in centimetres, comma-separated (2,5,7,10 gives the ablation); without it, the one of
    /// `push.pipeline.proposals.length_m`.
    #[arg(long, value_delimiter = ',')]
    pub push_length_cm: Option<Vec<f32>>,
    /// The viewpoint planner before and between the pushes.
    #[arg(long, default_value = "gmc")]
    pub planner: String,
    /// Scenes, configuration and model.
    #[command(flatten)]
    pub scenes: EvalScenes,
    /// Output directory.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
}

/// What the shards of one push evaluation must share, and what `push-eval.json` records of its inputs.
#[derive(Serialize, Deserialize)]
pub struct PushesIdentity {
    config: VpushConfig,
    pipeline: PipelineConfig,
    push_model: Option<PushManifest>,
    /// The push model's files, when the learned scorer ran.
    push_model_files: Option<ModelFiles>,
    /// The learned viewpoint planners' files, when one ran.
    #[serde(flatten)]
    models: UsedModels,
}

#[derive(Serialize)]
struct PushEvalFile<'a> {
    git_rev: &'a str,
    #[serde(flatten)]
    identity: &'a PushesIdentity,
    wall_s: f64,
    #[serde(flatten)]
    report: &'a PushesReport,
    timings: &'a PushesTimings,
}

/// The push lengths to compare, metres: the flag's, or the configuration's one.
fn push_lengths_m(args: &PushArgs, config: &VpushConfig) -> Result<Vec<f32>> {
    let Some(lengths_cm) = &args.push_length_cm else {
        return Ok(vec![config.push.pipeline.proposals.length_m]);
    };
    if lengths_cm.is_empty() {
        bail!("--push-length-cm: need at least one push length");
    }
    for length_cm in lengths_cm {
        vpush_core::setting::check_positive("--push-length-cm", *length_cm, 100.0)?;
    }
    Ok(lengths_cm.iter().map(|c| c / 100.0).collect())
}

/// The push scorers by name, for each scene anew.
struct Scorers<'a> {
    config: &'a VpushConfig,
    setup: &'a Setup,
    learned: Option<&'a LearnedPushScorer>,
}

impl Scorers<'_> {
    fn lookahead(&self, utility: PushUtility) -> Result<LookaheadPushScorer, PushError> {
        LookaheadPushScorer::new(
            self.config.push.lookahead.clone(),
            utility,
            &self.config.eval.gain,
            self.setup.camera(),
            self.setup.views_3p(),
        )
    }

    fn make(&self, name: &str) -> Result<Box<dyn PushScorer>, PushError> {
        let utility = &self.config.push.utility;
        match (name, self.learned) {
            ("learned", Some(scorer)) => Ok(Box::new(scorer.clone())),
            ("lookahead", _) => Ok(Box::new(self.lookahead(utility.clone())?)),
            ("learned+lookahead", Some(scorer)) => {
                // The network's utility prices displacement, so the forecast adds its gain alone.
                let gain_only = PushUtility {
                    displacement_weight_per_m: 0.0,
                    ..utility.clone()
                };
                let parts: Vec<(f32, Box<dyn PushValue>)> = vec![
                    (1.0, Box::new(self.lookahead(gain_only)?)),
                    (
                        self.config.push.lookahead.learned_weight,
                        Box::new(scorer.clone()),
                    ),
                ];
                Ok(Box::new(BlendedPushScorer::new(name, parts)?))
            }
            _ => Ok(Box::new(RandomPushScorer::new(0))),
        }
    }
}

/// Runs the push evaluation (or its shard) and writes `push-eval.json`, `push-eval.md` and `push-eval.png`
/// (or the shard file).
pub fn run(args: &PushArgs) -> Result<()> {
    let config = args.scenes.config()?;
    let all = args.scenes.seed_range()?;
    let seeds = args.scenes.seeds()?;
    let lengths_m = push_lengths_m(args, &config)?;
    if args.pushers.is_empty() {
        bail!("--pushers: need at least one push scorer");
    }
    if let Some(name) = args
        .pushers
        .iter()
        .find(|n| !SCORER_NAMES.contains(&n.as_str()))
    {
        bail!(
            "unknown push scorer '{name}'; known: {}",
            SCORER_NAMES.join(", ")
        );
    }
    let needs_push_model = |n: &String| matches!(n.as_str(), "learned" | "learned+lookahead");
    let push_model = if args.pushers.iter().any(needs_push_model) {
        Some(model_dir(args.push_model.as_deref(), Shipped::Push)?)
    } else {
        None
    };
    let learned_scorer: Option<LearnedPushScorer> =
        push_model.as_deref().map(load_push_scorer).transpose()?;
    let planners =
        ViewPlanners::for_names(&[args.planner.as_str()], args.scenes.model_dirs(), &config)?;
    let setup = config.setup()?;
    let _claim = match args.scenes.shard {
        Some(_) => None,
        None => Some(claim_output(&args.out)?),
    };
    let make_planner = || planners.make(&args.planner);
    let scorers = Scorers {
        config: &config,
        setup: &setup,
        learned: learned_scorer.as_ref(),
    };
    let make_scorer = |name: &str| scorers.make(name);
    let pipeline = config.push.pipeline.clone();
    let pushes = PushesSetup {
        make_planner: &make_planner,
        make_scorer: &make_scorer,
        pipeline: pipeline.clone(),
        gain: config.eval.gain.clone(),
    };
    let names: Vec<&str> = args.pushers.iter().map(String::as_str).collect();
    let t0 = std::time::Instant::now();
    let runs = if seeds.is_empty() {
        PushRuns {
            planner: args.planner.clone(),
            methods: names
                .iter()
                .flat_map(|n| lengths_m.iter().map(move |l| (n.to_string(), *l)))
                .collect(),
            seeds: Vec::new(),
            runs: Vec::new(),
            timings: Vec::new(),
        }
    } else {
        with_harness(
            &setup,
            &config,
            seeds.len(),
            args.scenes.record.as_deref(),
            |harness| run_push_scenes(harness, &pushes, &args.planner, &names, &lengths_m, &seeds),
        )?
    };
    let wall_s = t0.elapsed().as_secs_f64();
    let identity = PushesIdentity {
        push_model: push_model.as_deref().map(read_push_manifest).transpose()?,
        push_model_files: push_model.as_deref().map(ModelFiles::of_dir).transpose()?,
        models: UsedModels::of(&[args.planner.as_str()], args.scenes.model_dirs())?,
        config,
        pipeline,
    };
    if let Some(shard) = args.scenes.shard {
        let path = write_shard(&args.out, "push", shard, &all, &identity, &runs, wall_s)?;
        println!("wrote {} ({} scenes)", path.display(), seeds.len());
        return Ok(());
    }
    write_outputs(&args.out, GIT_REV, &identity, &runs, wall_s)
}

/// Joins the shards of one push evaluation into the files an unsharded run writes.
pub fn merge(paths: &[PathBuf], out: &Path) -> Result<()> {
    let shards = read_shards::<PushesIdentity, PushRuns>(paths, "push", |r| &r.seeds)?;
    let runs = PushRuns::join(shards.runs)?;
    let _claim = claim_output(out)?;
    write_outputs(out, &shards.git_rev, &shards.identity, &runs, shards.wall_s)
}

/// `push-eval.json`, `push-eval.md` and `push-eval.png` of the runs of every scene.
fn write_outputs(
    out: &Path,
    git_rev: &str,
    identity: &PushesIdentity,
    runs: &PushRuns,
    wall_s: f64,
) -> Result<()> {
    let (report, timings) = runs.summarise();
    let file = PushEvalFile {
        git_rev,
        identity,
        wall_s,
        report: &report,
        timings: &timings,
    };
    write_atomically(
        &out.join("push-eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    write_trade_off(&report, &out.join("push-eval.png"))?;
    let markdown = markdown(&report, &timings, git_rev, wall_s);
    write_atomically(&out.join("push-eval.md"), &markdown)?;
    print!("{markdown}");
    println!(
        "wrote {}: push-eval.json, push-eval.md, push-eval.png",
        out.display()
    );
    Ok(())
}

/// Entropy reduction against displacement, one point per scorer and push length with standard-error whiskers
/// on both axes: the trade-off between uncovering and disturbing.
fn write_trade_off(report: &PushesReport, path: &std::path::Path) -> Result<()> {
    let labels: Vec<String> = report
        .methods
        .iter()
        .map(|m| format!("{} {:.0} cm", m.method, 100.0 * m.length_m))
        .collect();
    let points: Vec<TradeOffPoint<'_>> = report
        .methods
        .iter()
        .zip(&labels)
        .map(|(m, label)| TradeOffPoint {
            label,
            series: vpush_plot::method_colour(&m.method),
            x: (m.displacement_mean_m, m.displacement_se_m),
            y: (m.entropy_reduction_mean, m.entropy_reduction_se),
        })
        .collect();
    trade_off_chart(
        path,
        &format!(
            "Push scorers after {} on {} scenes, mean ± SE",
            report.planner,
            report
                .methods
                .first()
                .map_or(0, |m| m.entropy_reduction.len())
        ),
        (
            "summed displacement of the objects [m]",
            "entropy reduction after viewpoint planning [%]",
        ),
        &points,
    )?;
    Ok(())
}

fn markdown(report: &PushesReport, timings: &PushesTimings, git_rev: &str, wall_s: f64) -> String {
    let mut s = String::new();
    let (first, last) = (
        report.seeds.first().copied().unwrap_or(0),
        report.seeds.last().copied().unwrap_or(0),
    );
    let _ = writeln!(
        s,
        "# Push scorers on {} paired scenes (seeds {first}..={last}) after `{}`, git {git_rev}\n",
        report.seeds.len(),
        report.planner
    );
    let _ = writeln!(
        s,
        "| scorer | push [cm] | entropy reduction after viewpoint planning [%] | p (reduction > 0) | displacement [m] | pushes | drop rate |\n|---|---|---|---|---|---|---|"
    );
    for m in &report.methods {
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.1} ± {:.1} | {} | {:.3} ± {:.3} | {:.2} | {:.2} |",
            m.method,
            100.0 * m.length_m,
            m.entropy_reduction_mean,
            m.entropy_reduction_se,
            m.entropy_reduction_p_vs_zero
                .map_or("–".to_string(), |p| format!("{p:.1e}")),
            m.displacement_mean_m,
            m.displacement_se_m,
            m.pushes_mean,
            m.drop_rate
        );
    }
    let _ = writeln!(
        s,
        "\nThe map against the true map: mIoU after the first viewpoint phase (against the scene before any push) \
         and at the end (against the scene after the pushes), its change, and how much of the scene the pushes \
         changed (cells whose true occupancy changed, as a share of the cells occupied before or after).\n\n\
         | scorer | push [cm] | mIoU after views [%] | mIoU at the end [%] | change [pp] | ECE at the end [%] | false-free at the end [%] | scene changed [%] |\n|---|---|---|---|---|---|---|---|"
    );
    for m in &report.methods {
        let change = MeanSe::of(&m.miou_change);
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.1} ± {:.1} | {:.1} ± {:.1} | {:+.2} ± {:.2} | {:.1} | {:.2} | {:.1} ± {:.1} |",
            m.method,
            100.0 * m.length_m,
            100.0 * m.miou_after_views.mean,
            100.0 * m.miou_after_views.se,
            100.0 * m.miou_final.mean,
            100.0 * m.miou_final.se,
            100.0 * change.mean,
            100.0 * change.se,
            100.0 * m.accuracy_final.ece.mean,
            100.0 * m.accuracy_final.false_free_rate.mean,
            100.0 * m.truth_change.mean,
            100.0 * m.truth_change.se
        );
    }
    let _ = writeln!(
        s,
        "\n| scorer | push [cm] | proposals | executable by the arm | decision median (p95) [ms] | pushes executed | stalled | deepest overlap [mm] | deepest below board [mm] |\n|---|---|---|---|---|---|---|---|---|"
    );
    for (m, t) in report.methods.iter().zip(&timings.methods) {
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.1} | {:.1} | {:.1} ({:.1}) | {} | {} | {:.2} | {:.2} |",
            m.method,
            100.0 * m.length_m,
            m.proposals_mean,
            m.executable_mean,
            t.decision_ms_median,
            t.decision_ms_p95,
            m.physics.executed_pushes,
            m.physics.stalled_pushes,
            1e3 * m.physics.max_overlap_m,
            1e3 * m.physics.max_below_board_m
        );
    }
    for (title, tests) in [
        ("entropy reduction", &report.entropy_t),
        ("displacement", &report.displacement_t),
        ("drops", &report.drop_t),
        ("the change of mIoU", &report.miou_change_t),
    ] {
        write_t_tests(&mut s, title, tests);
    }
    let _ = writeln!(s, "\nWall time: {wall_s:.1} s.");
    s
}
