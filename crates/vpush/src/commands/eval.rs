//! `vpush eval`: every planner on the same scenes (paired); the paper's Table I as JSON, Markdown and a plot.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use vpush_learn::Learned;
use vpush_map::Canvas;
use vpush_plan::{evaluate, make_planner, EvalReport, EvalSetup, PlanError, ViewpointPlanner};
use vpush_sim::sample_scene;

use crate::output::{claim_output, write_atomically};
use vpush_core::SeedRange;

/// Most scenes one evaluation takes: every episode of every planner is kept in memory and in `eval.json`.
pub const MAX_EVAL_SCENES: u64 = 1_000_000;
use crate::config::VpushConfig;
use crate::GIT_REV;

/// Arguments of `vpush eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Planners, comma-separated (learned, random, rse, gmc; learned-blind is the learned actor with the map
    /// latent held at zero). The first learned one runs first on each scene until the environment's
    /// termination rule stops it, and every other planner takes as many views there.
    #[arg(long, value_delimiter = ',', default_value = "random,rse,gmc")]
    pub planners: Vec<String>,
    /// Number of scenes.
    #[arg(long, default_value_t = 100)]
    pub scenes: u64,
    /// Seed of the first scene; scene i has seed `seed_start + i`.
    #[arg(long, default_value_t = 1_000_000)]
    pub seed_start: u64,
    /// Views per episode after 3P (overrides `eval.views`).
    #[arg(long)]
    pub views: Option<usize>,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The learned planner's model directory (`learned.json`, `actor.safetensors`, `vae.safetensors`).
    #[arg(long, default_value = "models/learned")]
    pub model: PathBuf,
    /// What to evaluate: `views` (viewpoint planners, Table I) or `push` (push scorers after a viewpoint
    /// planner, Table II).
    #[arg(long, default_value = "views")]
    pub pipeline: String,
    /// With `--pipeline push`: the push scorers, comma-separated (random, learned).
    #[arg(long, value_delimiter = ',', default_value = "random")]
    pub pushers: Vec<String>,
    /// With `--pushers learned`: the push model directory (`push.json`, `push.safetensors`).
    #[arg(long, default_value = "models/push")]
    pub push_model: PathBuf,
    /// With `--pipeline push`: push lengths in centimetres, comma-separated (2,5,7,10 gives the ablation).
    #[arg(long, value_delimiter = ',', default_value = "5")]
    pub push_length_cm: Vec<f32>,
    /// With `--pipeline push`: the viewpoint planner before and between the pushes.
    #[arg(long, default_value = "gmc")]
    pub planner: String,
    /// Output directory.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
}

#[derive(Serialize)]
struct EvalFile<'a> {
    git_rev: &'static str,
    config: &'a VpushConfig,
    planners: &'a [String],
    wall_s: f64,
    #[serde(flatten)]
    report: &'a EvalReport,
}

/// Runs the evaluation and writes `eval.json`, `eval.md` and `eval.png`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let mut config = VpushConfig::load(args.config.as_deref())?;
    if let Some(views) = args.views {
        config.eval.views = views;
    }
    config.validate()?;
    if args.planners.is_empty() {
        bail!("need at least one scene and one planner");
    }
    match args.pipeline.as_str() {
        "views" => {}
        "push" => return crate::commands::push_eval::run(args, &config),
        other => bail!("--pipeline {other}: expected views or push"),
    }
    let _claim = claim_output(&args.out)?;
    let seeds =
        SeedRange::bounded(args.seed_start, args.scenes, MAX_EVAL_SCENES, "scenes")?.to_vec();
    let bar = ProgressBar::new(args.scenes);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let scene_for = |seed: u64| -> Result<_, PlanError> {
        Ok(sample_scene(
            seed,
            &config.shelf,
            &config.scene,
            &config.physics,
        )?)
    };
    let on_scene_done = || bar.inc(1);
    let learned = if args.planners.iter().any(|p| p.starts_with("learned")) {
        Some(
            Learned::load(&args.model, config.env.action_space.clone()).with_context(|| {
                format!(
                    "cannot load the learned planner from {} (train one with `vpush train agent`)",
                    args.model.display()
                )
            })?,
        )
    } else {
        None
    };
    let factory = |name: &str| -> Result<Box<dyn ViewpointPlanner>, PlanError> {
        match (name, &learned) {
            ("learned", Some(model)) => Ok(Box::new(model.clone())),
            ("learned-blind", Some(model)) => Ok(Box::new(model.clone().blind())),
            _ => make_planner(name, &config.eval.gain),
        }
    };
    let setup = EvalSetup {
        env: config.env.clone(),
        camera: config.camera.clone(),
        map: config.map.clone(),
        views_3p: config.three_p.views.clone(),
        eval: config.eval.clone(),
        scene_for: &scene_for,
        on_scene_done: &on_scene_done,
        make_planner: Some(&factory),
    };
    let names: Vec<&str> = args.planners.iter().map(String::as_str).collect();
    let t0 = std::time::Instant::now();
    let report = evaluate(&setup, &names, &seeds)?;
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let file = EvalFile {
        git_rev: GIT_REV,
        config: &config,
        planners: &args.planners,
        wall_s,
        report: &report,
    };
    write_atomically(
        &args.out.join("eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    let markdown = markdown_table(&report, &seeds, wall_s);
    write_atomically(&args.out.join("eval.md"), &markdown)?;
    bar_chart(&report).save_png(&args.out.join("eval.png"))?;
    print!("{markdown}");
    println!("wrote {}: eval.json, eval.md, eval.png", args.out.display());
    Ok(())
}

fn markdown_table(report: &EvalReport, seeds: &[u64], wall_s: f64) -> String {
    let mut s = String::new();
    let (first, last) = (
        seeds.first().copied().unwrap_or(0),
        seeds.last().copied().unwrap_or(0),
    );
    let _ = writeln!(
        s,
        "# Viewpoint planners on {} paired scenes (seeds {first}..={last}), git {GIT_REV}\n",
        seeds.len()
    );
    let _ = writeln!(
        s,
        "Entropy reduction relative to 3P (mean h(M) after 3P: {:.3}), mean ± standard error.\n",
        report.entropy_3p_mean
    );
    if let Some(leader) = &report.views_set_by {
        let _ = writeln!(
            s,
            "`{leader}` stops by the environment's termination rule; on each scene every other planner takes as \
             many views as it did.\n"
        );
    }
    let _ = write!(s, "| | 3P |");
    for m in &report.methods {
        let _ = write!(s, " {} |", m.method);
    }
    let _ = write!(s, "\n|---|---|");
    for _ in &report.methods {
        let _ = write!(s, "---|");
    }
    let _ = write!(s, "\n| entropy reduction [%] | 0 |");
    for m in &report.methods {
        let _ = write!(
            s,
            " {:.1} ± {:.1} |",
            m.entropy_reduction_mean, m.entropy_reduction_se
        );
    }
    let _ = write!(s, "\n| viewpoints | 3 |");
    for m in &report.methods {
        let _ = write!(s, " {:.2} |", m.views_mean);
    }
    let _ = write!(s, "\n| planning per step, median (p95) [ms] | – |");
    for m in &report.methods {
        let _ = write!(s, " {:.2} ({:.2}) |", m.plan_ms_median, m.plan_ms_p95);
    }
    let _ = write!(s, "\n| collisions | 0 |");
    for m in &report.methods {
        let _ = write!(s, " {} |", m.collisions);
    }
    let _ = writeln!(
        s,
        "\n\nPaired t-tests on the per-scene entropy reduction:\n"
    );
    let _ = writeln!(
        s,
        "| a | b | mean a - b [pp] | t | p |\n|---|---|---|---|---|"
    );
    for pair in &report.paired_t {
        match &pair.test {
            Some(t) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:+.2} | {:.2} | {:.2e} |",
                    pair.a, pair.b, t.mean_difference, t.t, t.p_value
                );
            }
            None => {
                let _ = writeln!(s, "| {} | {} | – | – | – |", pair.a, pair.b);
            }
        }
    }
    let _ = writeln!(s, "\nWall time: {wall_s:.1} s.");
    s
}

/// Bars of the mean entropy reduction with standard-error whiskers.
fn bar_chart(report: &EvalReport) -> Canvas {
    let (w, h) = (160 + 140 * report.methods.len() as i64, 420i64);
    let mut canvas = Canvas::new(w as u32, h as u32, [255, 255, 255]);
    canvas.text(
        16,
        10,
        "entropy reduction relative to 3P [%], mean +- SE",
        1,
        [0, 0, 0],
    );
    let top = report
        .methods
        .iter()
        .map(|m| m.entropy_reduction_mean + m.entropy_reduction_se)
        .fold(1.0, f64::max);
    let scale_max = (top / 10.0).ceil() * 10.0;
    let (x0, y0, plot_h) = (70i64, 360i64, 300i64);
    let y_of = |v: f64| y0 - (v / scale_max * plot_h as f64).round() as i64;
    canvas.fill_rect(x0, y0 - plot_h, 1, plot_h + 1, [0, 0, 0]);
    canvas.fill_rect(x0, y0, w - x0 - 20, 1, [0, 0, 0]);
    for k in 0..=5 {
        let v = scale_max * k as f64 / 5.0;
        let y = y_of(v);
        canvas.fill_rect(x0 - 5, y, 5, 1, [0, 0, 0]);
        canvas.text(x0 - 50, y - 4, &format!("{v:.0}"), 1, [0, 0, 0]);
    }
    const COLOURS: [[u8; 3]; 4] = [
        [120, 120, 120],
        [0, 130, 200],
        [245, 130, 48],
        [60, 180, 75],
    ];
    for (i, m) in report.methods.iter().enumerate() {
        let x = x0 + 40 + 140 * i as i64;
        let y = y_of(m.entropy_reduction_mean.max(0.0));
        canvas.fill_rect(x, y, 80, y0 - y, COLOURS[i % COLOURS.len()]);
        let (lo, hi) = (
            y_of((m.entropy_reduction_mean - m.entropy_reduction_se).max(0.0)),
            y_of(m.entropy_reduction_mean + m.entropy_reduction_se),
        );
        canvas.fill_rect(x + 39, hi, 2, lo - hi + 1, [0, 0, 0]);
        canvas.fill_rect(x + 30, hi, 20, 2, [0, 0, 0]);
        canvas.fill_rect(x + 30, lo, 20, 2, [0, 0, 0]);
        canvas.text(x, y0 + 10, &m.method, 1, [0, 0, 0]);
        canvas.text(
            x,
            y0 + 26,
            &format!(
                "{:.1}+-{:.1}",
                m.entropy_reduction_mean, m.entropy_reduction_se
            ),
            1,
            [0, 0, 0],
        );
    }
    canvas
}
