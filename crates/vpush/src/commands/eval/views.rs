//! `vpush eval views`: every viewpoint planner on the same scenes (paired); the paper's Table I as JSON,
//! Markdown and a chart.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde::Serialize;
use vpush_eval::{evaluate_views, ViewsReport, ViewsTimings};
use vpush_plot::{bar_chart, Bar};

use crate::commands::eval::{with_harness, EvalScenes};
use crate::config::VpushConfig;
use crate::models::ViewPlanners;
use crate::output::{claim_output, write_atomically};
use crate::GIT_REV;

/// Arguments of `vpush eval views`.
#[derive(Debug, Args)]
pub struct ViewsArgs {
    /// Planners, comma-separated (learned, random, rse, gmc, oracle; learned-blind is the learned actor with the
    /// map latent held at zero; oracle renders every candidate and takes the largest true gain, the ceiling). The first learned one runs first on each scene until the environment's
    /// termination rule stops it, and every other planner takes as many views there.
    #[arg(long, value_delimiter = ',', default_value = "random,rse,gmc")]
    pub planners: Vec<String>,
    /// Views per episode after 3P (overrides `eval.views`).
    #[arg(long)]
    pub views: Option<usize>,
    /// Scenes, configuration and model.
    #[command(flatten)]
    pub scenes: EvalScenes,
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
    report: &'a ViewsReport,
    timings: &'a ViewsTimings,
}

/// Runs the evaluation and writes `eval.json`, `eval.md` and `eval.png`.
pub fn run(args: &ViewsArgs) -> Result<()> {
    let mut config = args.scenes.config()?;
    if let Some(views) = args.views {
        config.eval.views = views;
        config.validate()?;
    }
    let seeds = args.scenes.seeds()?;
    let names: Vec<&str> = args.planners.iter().map(String::as_str).collect();
    let planners = ViewPlanners::for_names(&names, &args.scenes.model, &config)?;
    let setup = config.setup()?;
    let _claim = claim_output(&args.out)?;
    let t0 = std::time::Instant::now();
    let factory = |name: &str| planners.make(name);
    let (report, timings) = with_harness(&setup, args.scenes.scenes, |harness| {
        evaluate_views(harness, &config.eval, &factory, &names, &seeds)
    })?;
    let wall_s = t0.elapsed().as_secs_f64();
    let file = EvalFile {
        git_rev: GIT_REV,
        config: &config,
        planners: &args.planners,
        wall_s,
        report: &report,
        timings: &timings,
    };
    write_atomically(
        &args.out.join("eval.json"),
        &serde_json::to_string_pretty(&file)?,
    )?;
    let markdown = markdown_table(&report, &timings, &seeds, wall_s);
    write_atomically(&args.out.join("eval.md"), &markdown)?;
    let bars: Vec<Bar<'_>> = report
        .methods
        .iter()
        .map(|m| Bar {
            label: &m.method,
            mean: m.entropy_reduction_mean,
            se: m.entropy_reduction_se,
        })
        .collect();
    bar_chart(
        &args.out.join("eval.png"),
        &format!("Viewpoint planners on {} scenes", seeds.len()),
        "entropy reduction relative to 3P [%], mean ± SE",
        &bars,
    )?;
    print!("{markdown}");
    println!("wrote {}: eval.json, eval.md, eval.png", args.out.display());
    Ok(())
}

fn markdown_table(
    report: &ViewsReport,
    timings: &ViewsTimings,
    seeds: &[u64],
    wall_s: f64,
) -> String {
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
    if let Some(shares) = oracle_shares(report) {
        let _ = write!(s, "\n| share of the oracle's gain over random [%] | – |");
        for share in shares {
            let _ = write!(s, " {share:.0} |");
        }
    }
    let _ = write!(s, "\n| viewpoints | 3 |");
    for m in &report.methods {
        let _ = write!(s, " {:.2} |", m.views_mean);
    }
    let _ = write!(s, "\n| planning per step, median (p95) [ms] | – |");
    for m in &timings.methods {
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

/// Each planner's share of the oracle's gain over random, (X - random) / (oracle - random), percent; None
/// unless both ran.
fn oracle_shares(report: &ViewsReport) -> Option<Vec<f64>> {
    let mean_of = |name: &str| {
        report
            .methods
            .iter()
            .find(|m| m.method == name)
            .map(|m| m.entropy_reduction_mean)
    };
    let (oracle, random) = (mean_of("oracle")?, mean_of("random")?);
    let span = oracle - random;
    (span.abs() > 1e-12).then(|| {
        report
            .methods
            .iter()
            .map(|m| 100.0 * (m.entropy_reduction_mean - random) / span)
            .collect()
    })
}
