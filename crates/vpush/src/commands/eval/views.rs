//! `vpush eval views`: every viewpoint planner on the same scenes (paired); the paper's Table I as JSON,
//! Markdown and a chart.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use serde::{Deserialize, Serialize};
use vpush_eval::{
    run_view_scenes, MeanSe, MethodSummary, ViewRuns, ViewStep, ViewsReport, ViewsTimings,
};
use vpush_plot::{bars_and_lines_chart, Bar, LinePanel, Series};

use crate::commands::eval::shard::{read_shards, write_shard};
use crate::commands::eval::{with_harness, write_t_tests, EvalScenes};
use crate::config::VpushConfig;
use crate::models::{UsedModels, ViewPlanners};
use crate::output::{claim_output, write_atomically};
use crate::GIT_REV;

/// Arguments of `vpush eval views`.
#[derive(Debug, Args)]
pub struct ViewsArgs {
    /// Planners, comma-separated: random, rse, gmc, oracle (renders every candidate and takes the largest true
    /// gain: the ceiling of greedy planning), learned (greedy on the view-gain model's predicted gains),
    /// learned-blind (the same with its map input zeroed), paper (the paper's VAE + TQC agent), paper-blind (its
    /// map latent held at zero). A paper agent runs first on each scene until the environment's termination
    /// rule stops it, and every other planner takes as many views there.
    #[arg(long, value_delimiter = ',', default_value = "random,rse,gmc")]
    pub planners: Vec<String>,
    /// Views per episode after 3P (overrides `eval.views`).
    #[arg(long)]
    pub views: Option<usize>,
    /// Every planner, the paper's agent too, takes exactly `eval.views` views (sets
    /// `eval.views_set_by_stopping_planner = false`).
    #[arg(long)]
    pub fixed_views: bool,
    /// Scenes, configuration and model.
    #[command(flatten)]
    pub scenes: EvalScenes,
    /// Output directory.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
}

/// What the shards of one evaluation must share, and what `eval.json` records of its inputs.
#[derive(Serialize, Deserialize)]
pub struct ViewsIdentity {
    config: VpushConfig,
    planners: Vec<String>,
    /// The learned planners' files, when they ran.
    #[serde(flatten)]
    models: UsedModels,
}

#[derive(Serialize)]
struct EvalFile<'a> {
    git_rev: &'a str,
    #[serde(flatten)]
    identity: &'a ViewsIdentity,
    wall_s: f64,
    #[serde(flatten)]
    report: &'a ViewsReport,
    timings: &'a ViewsTimings,
}

/// Runs the evaluation (or its shard) and writes `eval.json`, `eval.md` and `eval.png` (or the shard file).
pub fn run(args: &ViewsArgs) -> Result<()> {
    let mut config = args.scenes.config()?;
    if let Some(views) = args.views {
        config.eval.views = views;
        config.validate()?;
    }
    if args.fixed_views {
        config.eval.views_set_by_stopping_planner = false;
    }
    let all = args.scenes.seed_range()?;
    let seeds = args.scenes.seeds()?;
    let names: Vec<&str> = args.planners.iter().map(String::as_str).collect();
    let planners = ViewPlanners::for_names(&names, args.scenes.model_dirs(), &config)?;
    let models = UsedModels::of(&names, args.scenes.model_dirs())?;
    let setup = config.setup()?;
    let _claim = match args.scenes.shard {
        Some(_) => None,
        None => Some(claim_output(&args.out)?),
    };
    let t0 = std::time::Instant::now();
    let factory = |name: &str| planners.make(name);
    let runs = if seeds.is_empty() {
        ViewRuns {
            planners: args.planners.clone(),
            views_set_by: None,
            seeds: Vec::new(),
            episodes: Vec::new(),
            timings: Vec::new(),
        }
    } else {
        with_harness(
            &setup,
            &config,
            seeds.len(),
            args.scenes.record.as_deref(),
            |harness| run_view_scenes(harness, &config.eval, &factory, &names, &seeds),
        )?
    };
    let wall_s = t0.elapsed().as_secs_f64();
    let identity = ViewsIdentity {
        config,
        planners: args.planners.clone(),
        models,
    };
    if let Some(shard) = args.scenes.shard {
        let path = write_shard(&args.out, "views", shard, &all, &identity, &runs, wall_s)?;
        println!("wrote {} ({} scenes)", path.display(), seeds.len());
        return Ok(());
    }
    write_outputs(&args.out, GIT_REV, &identity, &runs, wall_s)
}

/// Joins the shards of one evaluation into the files an unsharded run writes.
pub fn merge(paths: &[PathBuf], out: &Path) -> Result<()> {
    let shards = read_shards::<ViewsIdentity, ViewRuns>(paths, "views", |r| &r.seeds)?;
    let runs = ViewRuns::join(shards.runs)?;
    let _claim = claim_output(out)?;
    write_outputs(out, &shards.git_rev, &shards.identity, &runs, shards.wall_s)
}

/// `eval.json`, `eval.md` and `eval.png` of the runs of every scene.
fn write_outputs(
    out: &Path,
    git_rev: &str,
    identity: &ViewsIdentity,
    runs: &ViewRuns,
    wall_s: f64,
) -> Result<()> {
    let (report, timings) = runs.summarise();
    let file = EvalFile {
        git_rev,
        identity,
        wall_s,
        report: &report,
        timings: &timings,
    };
    write_atomically(
        &out.join("eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    let markdown = markdown_table(&report, &timings, git_rev, wall_s);
    write_atomically(&out.join("eval.md"), &markdown)?;
    write_figure(&out.join("eval.png"), &report)?;
    print!("{markdown}");
    println!("wrote {}: eval.json, eval.md, eval.png", out.display());
    Ok(())
}

/// The bars of the entropy reduction beside the per-view curves of h(M) and mIoU.
fn write_figure(path: &Path, report: &ViewsReport) -> Result<()> {
    let bars: Vec<Bar<'_>> = report
        .methods
        .iter()
        .map(|m| Bar {
            label: &m.method,
            mean: m.entropy_reduction_mean,
            se: m.entropy_reduction_se,
        })
        .collect();
    let curve = |pick: fn(&ViewStep) -> MeanSe| -> Vec<Series<'_>> {
        report
            .methods
            .iter()
            .map(|m| Series {
                label: &m.method,
                points: m
                    .per_view
                    .iter()
                    .map(|step| (step.view as f64, pick(step).mean, pick(step).se))
                    .collect(),
            })
            .collect()
    };
    let panels = [
        LinePanel {
            title: "h(M) after each view, mean ± SE",
            x_label: "views after 3P (0 = after 3P)",
            y_label: "h(M), share of unknown cells",
            series: curve(|s| s.entropy),
        },
        LinePanel {
            title: "mIoU against the true map, mean ± SE",
            x_label: "views after 3P (0 = after 3P)",
            y_label: "mIoU over the board interior",
            series: curve(|s| s.miou),
        },
    ];
    bars_and_lines_chart(
        path,
        (
            &format!("Viewpoint planners on {} scenes", report.seeds.len()),
            "entropy reduction relative to 3P [%], mean ± SE",
        ),
        &bars,
        &panels,
    )?;
    Ok(())
}

fn markdown_table(
    report: &ViewsReport,
    timings: &ViewsTimings,
    git_rev: &str,
    wall_s: f64,
) -> String {
    let mut s = String::new();
    let seeds = &report.seeds;
    let (first, last) = (
        seeds.first().copied().unwrap_or(0),
        seeds.last().copied().unwrap_or(0),
    );
    let _ = writeln!(
        s,
        "# Viewpoint planners on {} paired scenes (seeds {first}..={last}), git {git_rev}\n",
        seeds.len()
    );
    let _ = writeln!(
        s,
        "Entropy reduction relative to 3P (mean h(M) after 3P: {:.3}), and the final map against the true map \
         over the board interior (mIoU counts unknown cells as wrong), mean ± standard error.\n",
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
    let mut row = |title: &str, at_3p: String, cell: &dyn Fn(&MethodSummary) -> String| {
        let _ = write!(s, "\n| {title} | {at_3p} |");
        for m in &report.methods {
            let _ = write!(s, " {} |", cell(m));
        }
    };
    let pm = |v: MeanSe, scale: f64, digits: usize| {
        format!("{:.digits$} ± {:.digits$}", scale * v.mean, scale * v.se)
    };
    row("entropy reduction [%]", "0".into(), &|m| {
        format!(
            "{:.1} ± {:.1}",
            m.entropy_reduction_mean, m.entropy_reduction_se
        )
    });
    if report.methods.iter().any(|m| m.oracle_share_pct.is_some()) {
        row(
            "share of the oracle's gain over random [%]",
            "–".into(),
            &|m| m.oracle_share_pct.map_or("–".into(), |v| format!("{v:.0}")),
        );
    }
    row(
        "mIoU [%]",
        format!("{:.1}", 100.0 * report.miou_3p_mean),
        &|m| pm(m.accuracy.miou, 100.0, 1),
    );
    row("mIoU over observed cells [%]", "–".into(), &|m| {
        pm(m.accuracy.miou_observed, 100.0, 1)
    });
    row("calibration error (ECE) [%]", "–".into(), &|m| {
        pm(m.accuracy.ece, 100.0, 1)
    });
    row("false-free rate [%]", "–".into(), &|m| {
        pm(m.accuracy.false_free_rate, 100.0, 2)
    });
    row("height error (MAE) [mm]", "–".into(), &|m| {
        pm(m.accuracy.height_mae_m, 1000.0, 2)
    });
    row("label accuracy [%]", "–".into(), &|m| {
        pm(m.accuracy.label_accuracy, 100.0, 1)
    });
    row("viewpoints", "3".into(), &|m| {
        format!("{:.2}", m.views_mean)
    });
    row("collisions", "0".into(), &|m| m.collisions.to_string());
    let _ = write!(s, "\n| planning per step, median (p95) [ms] | – |");
    for m in &timings.methods {
        let _ = write!(s, " {:.2} ({:.2}) |", m.plan_ms_median, m.plan_ms_p95);
    }
    s.push('\n');
    write_t_tests(
        &mut s,
        "the per-scene entropy reduction [pp]",
        &report.paired_t,
    );
    write_t_tests(&mut s, "the per-scene final mIoU", &report.miou_t);
    let _ = writeln!(s, "\nWall time: {wall_s:.1} s.");
    s
}
