//! `vpush eval --pipeline push`: push scorers on the same scenes after the same viewpoint planner (the paper's
//! Table II), with the push-length ablation; JSON and Markdown.

use std::fmt::Write as _;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use vpush_learn::{read_push_manifest, Learned, LearnedPushScorer, PushManifest};
use vpush_map::Canvas;
use vpush_plan::{
    evaluate_pushes, make_planner, PipelineConfig, PlanError, PushEvalReport, PushEvalSetup,
    PushScorer, RandomPushScorer, ViewpointPlanner,
};

use crate::commands::eval::EvalArgs;
use crate::commands::eval::MAX_EVAL_SCENES;
use crate::commands::train::progress_bar;
use crate::config::VpushConfig;
use crate::output::{claim_output, write_atomically};
use crate::GIT_REV;
use vpush_core::SeedRange;

#[derive(Serialize)]
struct PushEvalFile<'a> {
    git_rev: &'static str,
    config: &'a VpushConfig,
    pipeline: &'a PipelineConfig,
    push_model: Option<PushManifest>,
    wall_s: f64,
    #[serde(flatten)]
    report: &'a PushEvalReport,
}

/// Runs the push evaluation and writes `push-eval.json` and `push-eval.md`.
pub fn run(args: &EvalArgs, config: &VpushConfig) -> Result<()> {
    if args.pushers.is_empty() || args.push_length_cm.is_empty() {
        bail!("need at least one push scorer and one push length");
    }
    let seeds =
        SeedRange::bounded(args.seed_start, args.scenes, MAX_EVAL_SCENES, "scenes")?.to_vec();
    let _claim = claim_output(&args.out)?;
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
    for length_cm in &args.push_length_cm {
        vpush_core::setting::check_positive("--push-length-cm", *length_cm, 100.0)?;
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
    let names: Vec<&str> = args.pushers.iter().map(String::as_str).collect();
    let t0 = std::time::Instant::now();
    let report = evaluate_pushes(&setup, &args.planner, &names, &lengths_m, &seeds)?;
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let file = PushEvalFile {
        git_rev: GIT_REV,
        config,
        pipeline: &pipeline,
        push_model: if learned_scorer.is_some() {
            Some(read_push_manifest(&args.push_model)?)
        } else {
            None
        },
        wall_s,
        report: &report,
    };
    write_atomically(
        &args.out.join("push-eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    trade_off_png(&report).save_png(&args.out.join("push-eval.png"))?;
    let markdown = markdown(&report, wall_s);
    write_atomically(&args.out.join("push-eval.md"), &markdown)?;
    print!("{markdown}");
    println!(
        "wrote {}: push-eval.json, push-eval.md, push-eval.png",
        args.out.display()
    );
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
    for m in &report.methods {
        let _ = writeln!(
            s,
            "| {} | {:.0} | {:.1} | {:.1} | {:.1} ({:.1}) | {} | {} | {:.2} | {:.2} |",
            m.method,
            100.0 * m.length_m,
            m.proposals_mean,
            m.executable_mean,
            m.decision_ms_median,
            m.decision_ms_p95,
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

/// Entropy reduction against displacement, one point per scorer and push length with standard-error whiskers
/// on both axes: the trade-off between uncovering and disturbing.
fn trade_off_png(report: &PushEvalReport) -> Canvas {
    let (w, h) = (640i64, 480i64);
    let mut canvas = Canvas::new(w as u32, h as u32, [255, 255, 255]);
    canvas.text(
        16,
        10,
        "entropy reduction [%] against displacement [m], mean +- SE",
        1,
        [0, 0, 0],
    );
    let nice_max = |v: f64, step: f64| ((v / step).ceil() * step).max(step);
    let x_max = nice_max(
        report
            .methods
            .iter()
            .map(|m| m.displacement_mean_m + m.displacement_se_m)
            .fold(0.0, f64::max),
        0.05,
    );
    let y_max = nice_max(
        report
            .methods
            .iter()
            .map(|m| m.entropy_reduction_mean + m.entropy_reduction_se)
            .fold(0.0, f64::max),
        10.0,
    );
    let (x0, y0, plot_w, plot_h) = (70i64, 420i64, 520i64, 370i64);
    let px = |v: f64| x0 + (v / x_max * plot_w as f64).round() as i64;
    let py = |v: f64| y0 - (v / y_max * plot_h as f64).round() as i64;
    canvas.fill_rect(x0, y0 - plot_h, 1, plot_h + 1, [0, 0, 0]);
    canvas.fill_rect(x0, y0, plot_w + 1, 1, [0, 0, 0]);
    for k in 0..=5 {
        let (vx, vy) = (x_max * k as f64 / 5.0, y_max * k as f64 / 5.0);
        canvas.fill_rect(px(vx), y0, 1, 5, [0, 0, 0]);
        canvas.text(px(vx) - 12, y0 + 10, &format!("{vx:.2}"), 1, [0, 0, 0]);
        canvas.fill_rect(x0 - 5, py(vy), 5, 1, [0, 0, 0]);
        canvas.text(x0 - 40, py(vy) - 4, &format!("{vy:.0}"), 1, [0, 0, 0]);
    }
    for m in &report.methods {
        let colour = if m.method == "learned" {
            [0, 130, 200]
        } else {
            [245, 130, 48]
        };
        let (x, y) = (px(m.displacement_mean_m), py(m.entropy_reduction_mean));
        let (x_lo, x_hi) = (
            px(m.displacement_mean_m - m.displacement_se_m),
            px(m.displacement_mean_m + m.displacement_se_m),
        );
        let (y_hi, y_lo) = (
            py(m.entropy_reduction_mean + m.entropy_reduction_se),
            py(m.entropy_reduction_mean - m.entropy_reduction_se),
        );
        canvas.fill_rect(x_lo, y, x_hi - x_lo + 1, 1, colour);
        canvas.fill_rect(x, y_hi, 1, y_lo - y_hi + 1, colour);
        canvas.fill_rect(x - 3, y - 3, 7, 7, colour);
        canvas.text(
            x + 6,
            y - 14,
            &format!("{} {:.0} cm", m.method, 100.0 * m.length_m),
            1,
            colour,
        );
    }
    canvas
}
