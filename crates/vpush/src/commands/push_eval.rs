//! `vpush eval --pipeline push`: push scorers on the same scenes after the same viewpoint planner (the paper's
//! Table II), with the push-length ablation; JSON and Markdown.

use std::fmt::Write as _;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use vpush_learn::{Learned, LearnedPushScorer};
use vpush_plan::{
    evaluate_pushes, make_planner, PipelineConfig, PlanError, PushEvalReport, PushEvalSetup,
    PushScorer, RandomPushScorer, ViewpointPlanner,
};

use crate::commands::eval::EvalArgs;
use crate::commands::map::write_atomically;
use crate::commands::train::progress_bar;
use crate::config::VpushConfig;
use crate::GIT_REV;

#[derive(Serialize)]
struct PushEvalFile<'a> {
    git_rev: &'static str,
    config: &'a VpushConfig,
    pipeline: &'a PipelineConfig,
    wall_s: f64,
    #[serde(flatten)]
    report: &'a PushEvalReport,
}

/// Runs the push evaluation and writes `push-eval.json` and `push-eval.md`.
pub fn run(args: &EvalArgs, config: &VpushConfig) -> Result<()> {
    if args.pushers.is_empty() || args.push_length_cm.is_empty() {
        bail!("need at least one push scorer and one push length");
    }
    for name in &args.pushers {
        if name != "random" && name != "learned" {
            bail!("unknown push scorer '{name}'; known: random, learned");
        }
    }
    let learned_scorer = if args.pushers.iter().any(|n| n == "learned") {
        Some(LearnedPushScorer::load(&args.push_model).with_context(|| {
            format!(
                "cannot load the push model from {} (train one with `vpush train push`)",
                args.push_model.display()
            )
        })?)
    } else {
        None
    };
    let lengths_m: Vec<f32> = args.push_length_cm.iter().map(|c| c / 100.0).collect();
    if lengths_m.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
        bail!("push lengths must be positive: {:?}", args.push_length_cm);
    }
    let learned = if args.planner.starts_with("learned") {
        Some(
            Learned::load(&args.model, config.env.action_space.clone()).with_context(|| {
                format!(
                    "cannot load the learned planner from {}",
                    args.model.display()
                )
            })?,
        )
    } else {
        make_planner(&args.planner, &config.eval.gain)?;
        None
    };
    let make_env = || config.sampling_env();
    let make_view_planner = || -> Result<Box<dyn ViewpointPlanner>, PlanError> {
        match &learned {
            Some(model) => Ok(Box::new(model.clone())),
            None => make_planner(&args.planner, &config.eval.gain),
        }
    };
    let make_scorer = |name: &str| -> Result<Box<dyn PushScorer>, PlanError> {
        match (name, &learned_scorer) {
            ("learned", Some(scorer)) => Ok(Box::new(scorer.clone())),
            ("random", _) => Ok(Box::new(RandomPushScorer::new(0))),
            _ => Err(PlanError::InvalidConfig(format!(
                "push scorer '{name}' is not loaded"
            ))),
        }
    };
    let bar = progress_bar(
        args.scenes,
        "{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}",
    );
    let on_scene_done = || bar.inc(1);
    let pipeline = config.push.pipeline.clone();
    let setup = PushEvalSetup {
        make_env: &make_env,
        make_planner: &make_view_planner,
        make_scorer: &make_scorer,
        pipeline: pipeline.clone(),
        gain: config.eval.gain.clone(),
        physics: config.physics.clone(),
        on_scene_done: &on_scene_done,
    };
    let seeds: Vec<u64> = (args.seed_start..args.seed_start + args.scenes).collect();
    let names: Vec<&str> = args.pushers.iter().map(String::as_str).collect();
    let t0 = std::time::Instant::now();
    let report = evaluate_pushes(&setup, &args.planner, &names, &lengths_m, &seeds)?;
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let file = PushEvalFile {
        git_rev: GIT_REV,
        config,
        pipeline: &pipeline,
        wall_s,
        report: &report,
    };
    write_atomically(
        &args.out.join("push-eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    let markdown = markdown(&report, wall_s);
    write_atomically(&args.out.join("push-eval.md"), &markdown)?;
    print!("{markdown}");
    println!("wrote {}: push-eval.json, push-eval.md", args.out.display());
    Ok(())
}

fn markdown(report: &PushEvalReport, wall_s: f64) -> String {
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
        "| scorer | push [cm] | entropy reduction after viewpoint planning [%] | displacement [m] | pushes | drop rate |\n|---|---|---|---|---|---|"
    );
    for m in &report.methods {
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.1} ± {:.1} | {:.3} ± {:.3} | {:.2} | {:.2} |",
            m.method,
            100.0 * m.length_m,
            m.entropy_reduction_mean,
            m.entropy_reduction_se,
            m.displacement_mean_m,
            m.displacement_se_m,
            m.pushes_mean,
            m.drop_rate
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
