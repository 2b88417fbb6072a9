//! `vpush eval push`: push scorers on the same scenes after the same viewpoint planner (the paper's Table II),
//! with the push-length ablation; JSON, Markdown and the trade-off chart.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use serde::Serialize;
use vpush_eval::{evaluate_pushes, PushesReport, PushesSetup, PushesTimings};
use vpush_learn::{read_push_manifest, LearnedPushScorer, PushManifest};
use vpush_plot::{trade_off_chart, TradeOffPoint};
use vpush_push::{PipelineConfig, PushError, PushScorer, RandomPushScorer};

use crate::commands::eval::{with_harness, EvalScenes};
use crate::config::VpushConfig;
use crate::models::{load_push_scorer, ViewPlanners};
use crate::output::{claim_output, write_atomically};
use crate::GIT_REV;

/// The push scorers there are.
const SCORER_NAMES: [&str; 2] = ["random", "learned"];

/// Arguments of `vpush eval push`.
#[derive(Debug, Args)]
pub struct PushArgs {
    /// The push scorers, comma-separated (random, learned).
    #[arg(long, value_delimiter = ',', default_value = "random")]
    pub pushers: Vec<String>,
    /// The push model directory (`push.json`, `push.safetensors`), for the scorer named `learned`.
    #[arg(long, default_value = "models/push")]
    pub push_model: PathBuf,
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

#[derive(Serialize)]
struct PushEvalFile<'a> {
    git_rev: &'static str,
    config: &'a VpushConfig,
    pipeline: &'a PipelineConfig,
    push_model: Option<PushManifest>,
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

/// Runs the push evaluation and writes `push-eval.json`, `push-eval.md` and `push-eval.png`.
pub fn run(args: &PushArgs) -> Result<()> {
    let config = args.scenes.config()?;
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
    let learned_scorer: Option<LearnedPushScorer> = if args.pushers.iter().any(|n| n == "learned") {
        Some(load_push_scorer(&args.push_model)?)
    } else {
        None
    };
    let planners = ViewPlanners::for_names(&[args.planner.as_str()], &args.scenes.model, &config)?;
    let setup = config.setup()?;
    let _claim = claim_output(&args.out)?;
    let make_planner = || planners.make(&args.planner);
    let make_scorer = |name: &str| -> Result<Box<dyn PushScorer>, PushError> {
        match (name, &learned_scorer) {
            ("learned", Some(scorer)) => Ok(Box::new(scorer.clone())),
            _ => Ok(Box::new(RandomPushScorer::new(0))),
        }
    };
    let pipeline = config.push.pipeline.clone();
    let pushes = PushesSetup {
        make_planner: &make_planner,
        make_scorer: &make_scorer,
        pipeline: pipeline.clone(),
        gain: config.eval.gain.clone(),
    };
    let names: Vec<&str> = args.pushers.iter().map(String::as_str).collect();
    let t0 = std::time::Instant::now();
    let (report, timings) = with_harness(&setup, args.scenes.scenes, |harness| {
        evaluate_pushes(harness, &pushes, &args.planner, &names, &lengths_m, &seeds)
    })?;
    let wall_s = t0.elapsed().as_secs_f64();
    let file = PushEvalFile {
        git_rev: GIT_REV,
        config: &config,
        pipeline: &pipeline,
        push_model: match learned_scorer {
            Some(_) => Some(read_push_manifest(&args.push_model)?),
            None => None,
        },
        wall_s,
        report: &report,
        timings: &timings,
    };
    write_atomically(
        &args.out.join("push-eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    write_trade_off(&report, &args.out.join("push-eval.png"))?;
    let markdown = markdown(&report, &timings, wall_s);
    write_atomically(&args.out.join("push-eval.md"), &markdown)?;
    print!("{markdown}");
    println!(
        "wrote {}: push-eval.json, push-eval.md, push-eval.png",
        args.out.display()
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
            series: SCORER_NAMES
                .iter()
                .position(|n| *n == m.method)
                .unwrap_or(0),
            x: (m.displacement_mean_m, m.displacement_se_m),
            y: (m.entropy_reduction_mean, m.entropy_reduction_se),
        })
        .collect();
    trade_off_chart(
        path,
        &format!("Push scorers after {}, mean ± SE", report.planner),
        (
            "summed displacement of the objects [m]",
            "entropy reduction after viewpoint planning [%]",
        ),
        &points,
    )?;
    Ok(())
}

fn markdown(report: &PushesReport, timings: &PushesTimings, wall_s: f64) -> String {
    let mut s = String::new();
    let (first, last) = (
        report.seeds.first().copied().unwrap_or(0),
        report.seeds.last().copied().unwrap_or(0),
    );
    let _ = writeln!(
        s,
        "# Push scorers on {} paired scenes (seeds {first}..={last}) after `{}`, git {GIT_REV}\n",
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
    ] {
        if tests.is_empty() {
            continue;
        }
        let _ = writeln!(
            s,
            "\nPaired t-tests on {title}:\n\n| a | b | mean a - b | p |\n|---|---|---|---|"
        );
        for pair in tests {
            match &pair.test {
                Some(t) => {
                    let _ = writeln!(
                        s,
                        "| {} | {} | {:+.3} | {:.2e} |",
                        pair.a, pair.b, t.mean_difference, t.p_value
                    );
                }
                None => {
                    let _ = writeln!(s, "| {} | {} | – | – |", pair.a, pair.b);
                }
            }
        }
    }
    let _ = writeln!(s, "\nWall time: {wall_s:.1} s.");
    s
}
