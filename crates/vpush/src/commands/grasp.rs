//! `vpush grasp`: object reasoning and grasping from the map. Each scene is mapped (3P, then the viewpoint
//! planner's views unless `--after 3p`), its objects are found in the map, and every target the map saw gets a
//! grasp by each rule, checked with the UR5 among the shelf and the other objects, and simulated in physics
//! when the arm can execute it. Writes `grasp.json`, `grasp.md` and per scene `scene-<seed>.png` (the label
//! layer, every object's box, the box rule's executable grasps as red crosses).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use serde::Serialize;
use vpush_env::{ArmInScene, ViewEnv};
use vpush_grasp::{
    check_grasp, find_objects, plan_grasp, simulate_grasp, GraspCheck, GraspOutcome, GraspPlan,
    GraspRule, MapObject,
};
use vpush_views::{run_views, sample_candidates, EpisodeOutcome, EpisodeTimings};

use crate::commands::eval::SceneRun;
use crate::config::VpushConfig;
use crate::output::{claim_output, write_atomically};
use crate::GIT_REV;

use crate::commands::map::{
    OBJECT_MIN_CELLS as MIN_OBJECT_CELLS, OBJECT_MIN_HEIGHT_M as MIN_OBJECT_HEIGHT_M,
};

/// When the map is taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum After {
    /// After the three initial views.
    #[value(name = "3p")]
    ThreeP,
    /// After the viewpoint planner's views.
    Views,
    /// After the viewpoint-push pipeline (the planner's views, then pushes chosen by the one-push lookahead,
    /// each followed by views), in the scene as the pushes left it.
    Push,
}

/// Which grasp rules run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rules {
    /// The paper's rule.
    Paper,
    /// The box rule.
    Box,
    /// Both, on the same maps.
    Both,
}

impl Rules {
    /// Whether `rule` runs.
    fn has(self, rule: GraspRule) -> bool {
        matches!(
            (self, rule),
            (Self::Both, _) | (Self::Paper, GraspRule::Paper) | (Self::Box, GraspRule::Box)
        )
    }
}

/// Arguments of `vpush grasp`.
#[derive(Debug, Args)]
pub struct GraspArgs {
    #[command(flatten)]
    pub scenes: SceneRun,
    /// Grasp only objects of this catalogue name (default: every object of each scene).
    #[arg(long)]
    pub target: Option<String>,
    /// When the map is taken.
    #[arg(long, value_enum, default_value_t = After::Views)]
    pub after: After,
    /// The viewpoint planner of `--after views`: random, rse, gmc, oracle.
    #[arg(long, default_value = "gmc")]
    pub planner: String,
    /// The grasp rule: `paper` (the cluster centre 10 cm above the board, from the front), `box` (across the
    /// narrow side, below the top), or `both`.
    #[arg(long, value_enum, default_value_t = Rules::Both)]
    pub rule: Rules,
    /// Output directory.
    #[arg(long, default_value = "out/grasp")]
    pub out: PathBuf,
}

/// One rule's grasp of one target.
#[derive(Serialize)]
struct RuleResult {
    plan: GraspPlan,
    check: GraspCheck,
    /// Distance of the grasp point from the object's true centre in the board plane, metres.
    point_error_m: f32,
    /// Finding the objects in the map and placing this grasp, milliseconds.
    plan_ms: f64,
    /// The arm's check, milliseconds.
    check_ms: f64,
    /// The grasp in physics, when the arm can execute it.
    sim: Option<GraspOutcome>,
}

/// One target of one scene.
#[derive(Serialize)]
struct TargetResult {
    seed: u64,
    name: String,
    label: u16,
    true_centre_m: [f32; 2],
    /// Its cluster in the map; `None` when the map holds none of it.
    object: Option<MapObject>,
    /// Distance of the cluster's centre from the true centre, metres.
    centre_error_m: Option<f32>,
    paper: Option<RuleResult>,
    box_rule: Option<RuleResult>,
}

fn board_distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The scene of `seed`, mapped from 3P and, with `--after views`, the planner's views; with `--after push` the
/// pipeline's, and the scene as the pushes left it.
fn map_scene(
    config: &VpushConfig,
    args: &GraspArgs,
    seed: u64,
) -> Result<(vpush_env::Setup, vpush_sim::Scene, ViewEnv)> {
    let setup = config.setup()?;
    let scene = setup.sample_scene(seed)?;
    let mut env = ViewEnv::new(&setup);
    if args.after == After::Push {
        let mut planner = vpush_views::make_planner(&args.planner, &config.eval.gain)?;
        let mut scorer = vpush_push::LookaheadPushScorer::new(
            config.push.lookahead.clone(),
            config.push.utility.clone(),
            &config.eval.gain,
            setup.camera(),
            setup.views_3p(),
        )?;
        vpush_push::run_pipeline(
            &mut env,
            &scene,
            seed,
            planner.as_mut(),
            &mut scorer,
            &config.push.pipeline,
            &config.eval.gain,
        )?;
        let pushed = env.scene().cloned().unwrap_or(scene);
        return Ok((setup, pushed, env));
    }
    env.reset(&scene, seed)?;
    if args.after == After::Views {
        let arm = setup.arm(&scene);
        let candidates = sample_candidates(
            config.eval.candidates,
            seed,
            &setup.env().action_space,
            setup.camera(),
            &config.eval.gain,
            &arm,
        )?;
        let mut planner = vpush_views::make_planner(&args.planner, &config.eval.gain)?;
        planner.reset(seed);
        let mut outcome = EpisodeOutcome::after_3p(&env, seed)?;
        let mut timings = EpisodeTimings::default();
        run_views(
            &mut env,
            planner.as_mut(),
            &candidates,
            config.eval.views,
            &mut outcome,
            &mut timings,
        )?;
    }
    Ok((setup, scene, env))
}

/// Maps one scene and grasps its targets.
fn grasp_scene(config: &VpushConfig, args: &GraspArgs, seed: u64) -> Result<Vec<TargetResult>> {
    let (setup, scene, env) = map_scene(config, args, seed)?;
    let map = env
        .map()
        .ok_or_else(|| anyhow::anyhow!("no map after reset"))?;
    let board = map.config().board_top_z_m;
    let started = Instant::now();
    let objects = find_objects(map, MIN_OBJECT_HEIGHT_M, MIN_OBJECT_CELLS);
    let find_ms = started.elapsed().as_secs_f64() * 1e3;
    let mut out = Vec::new();
    for (i, truth) in scene.objects.iter().enumerate() {
        if args.target.as_ref().is_some_and(|t| *t != truth.name) {
            continue;
        }
        let label = vpush_sim::FIRST_OBJECT_LABEL + i as u16;
        let true_centre = [truth.position().x, truth.position().y];
        let object = objects.iter().find(|o| o.label == Some(label)).cloned();
        let mut without = scene.clone();
        without.objects.remove(i);
        let arm = ArmInScene::new(&without, setup.camera(), setup.env().motion.clone());
        let rule = |rule: GraspRule| -> Result<Option<RuleResult>> {
            let Some(object) = object.as_ref().filter(|_| args.rule.has(rule)) else {
                return Ok(None);
            };
            let t0 = Instant::now();
            let plan = plan_grasp(object, rule, &config.grasp, board);
            let plan_ms = find_ms + t0.elapsed().as_secs_f64() * 1e3;
            let t1 = Instant::now();
            let check = check_grasp(&arm, &plan, &config.grasp, &vpush_arm::HOME_JOINTS)?;
            let check_ms = t1.elapsed().as_secs_f64() * 1e3;
            let sim = if check.feasible {
                Some(simulate_grasp(
                    &scene,
                    i,
                    &plan,
                    &config.grasp,
                    setup.physics(),
                )?)
            } else {
                None
            };
            Ok(Some(RuleResult {
                point_error_m: board_distance([plan.point_m[0], plan.point_m[1]], true_centre),
                plan,
                check,
                plan_ms,
                check_ms,
                sim,
            }))
        };
        out.push(TargetResult {
            seed,
            name: truth.name.clone(),
            label,
            true_centre_m: true_centre,
            centre_error_m: object
                .as_ref()
                .map(|o| board_distance(o.centre_m, true_centre)),
            paper: rule(GraspRule::Paper)?,
            box_rule: rule(GraspRule::Box)?,
            object,
        });
    }
    let points: Vec<[f32; 2]> = out
        .iter()
        .filter_map(|t| t.box_rule.as_ref())
        .filter(|r| r.check.feasible)
        .map(|r| [r.plan.point_m[0], r.plan.point_m[1]])
        .collect();
    let boxes = crate::commands::map::box_marks(&objects);
    vpush_plot::map_pictures::label_picture_with_marks(map, &scene.label_names(), &boxes, &points)
        .save_png(&args.out.join(format!("scene-{seed}.png")))?;
    Ok(out)
}

/// Summary of one group of targets (an item, or all of them).
fn summary_row(name: &str, targets: &[&TargetResult]) -> String {
    let n = targets.len();
    let observed: Vec<&&TargetResult> = targets.iter().filter(|t| t.object.is_some()).collect();
    let held = |pick: fn(&TargetResult) -> Option<&RuleResult>| {
        targets
            .iter()
            .filter(|t| pick(t).is_some_and(|r| r.sim.as_ref().is_some_and(|s| s.success)))
            .count()
    };
    let feasible = |pick: fn(&TargetResult) -> Option<&RuleResult>| {
        targets
            .iter()
            .filter(|t| pick(t).is_some_and(|r| r.check.feasible))
            .count()
    };
    let mut errors: Vec<f64> = observed
        .iter()
        .filter_map(|t| t.centre_error_m)
        .map(f64::from)
        .collect();
    errors.sort_by(f64::total_cmp);
    let mut box_errors: Vec<f64> = observed
        .iter()
        .filter_map(|t| t.box_rule.as_ref().map(|r| f64::from(r.point_error_m)))
        .collect();
    box_errors.sort_by(f64::total_cmp);
    let scenes: std::collections::BTreeSet<u64> = targets.iter().map(|t| t.seed).collect();
    let graspable: std::collections::BTreeSet<u64> = targets
        .iter()
        .filter(|t| {
            [&t.paper, &t.box_rule]
                .iter()
                .any(|r| r.as_ref().is_some_and(|r| r.check.feasible))
        })
        .map(|t| t.seed)
        .collect();
    let median = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v[v.len() / 2]
        }
    };
    let pct = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    // A rule that did not run (`--rule`) shows as such, not as 0 %.
    let rule_cells = |pick: fn(&TargetResult) -> Option<&RuleResult>| {
        if targets.iter().any(|t| pick(t).is_some()) {
            format!("{:.0} % ({:.0} %)", pct(feasible(pick)), pct(held(pick)))
        } else {
            "not run".to_string()
        }
    };
    format!(
        "| {name} | {n} | {:.0} % | {} | {} | {} of {} | {:.1} | {:.1} |",
        pct(observed.len()),
        rule_cells(|t| t.paper.as_ref()),
        rule_cells(|t| t.box_rule.as_ref()),
        graspable.len(),
        scenes.len(),
        1e3 * median(&errors),
        1e3 * median(&box_errors),
    )
}

/// Runs `vpush grasp`.
pub fn run(args: &GraspArgs) -> Result<()> {
    let config = args.scenes.config()?;
    if let Some(t) = &args.target {
        if vpush_sim::catalogue_item(t).is_none() {
            bail!("--target {t}: {}", vpush_sim::catalogue_hint(t));
        }
    }
    vpush_views::make_planner(&args.planner, &config.eval.gain)?;
    let seeds = args.scenes.seed_range()?.to_vec();
    let _claim = claim_output(&args.out)?;
    let started = Instant::now();
    let per_scene = seeds
        .par_iter()
        .map(|&seed| grasp_scene(&config, args, seed))
        .collect::<Result<Vec<_>>>()?;
    let targets: Vec<TargetResult> = per_scene.into_iter().flatten().collect();
    let wall_s = started.elapsed().as_secs_f64();
    let mut plan_ms: Vec<f64> = targets
        .iter()
        .filter_map(|t| t.box_rule.as_ref().map(|r| r.plan_ms))
        .collect();
    plan_ms.sort_by(f64::total_cmp);
    let median_plan_ms = plan_ms.get(plan_ms.len() / 2).copied().unwrap_or(f64::NAN);
    let mut names: Vec<&str> = targets.iter().map(|t| t.name.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    let mut md = format!(
        "# Grasps from the map\n\n{} scenes from seed {}, map after {:?} ({}), git {GIT_REV}, {wall_s:.1} s.\n\n| target | targets | in the map | paper rule: feasible (held in physics) | box rule: feasible (held) | scenes with a feasible grasp | cluster centre error, median [mm] | box-rule point error, median [mm] |\n|---|---|---|---|---|---|---|---|\n",
        seeds.len(),
        seeds.first().copied().unwrap_or(0),
        args.after,
        args.planner
    );
    for name in &names {
        let group: Vec<&TargetResult> = targets.iter().filter(|t| t.name == *name).collect();
        md.push_str(&summary_row(name, &group));
        md.push('\n');
    }
    md.push_str(&summary_row("all", &targets.iter().collect::<Vec<_>>()));
    md.push_str(&format!(
        "\n\nFinding the objects and placing a grasp: median {median_plan_ms:.2} ms.\n"
    ));
    let json = serde_json::json!({
        "git_rev": GIT_REV,
        "config": &config,
        "seeds": &seeds,
        "after": args.after,
        "rule": args.rule,
        "planner": &args.planner,
        "target": &args.target,
        "wall_s": wall_s,
        "targets": &targets,
    });
    write_atomically(
        &args.out.join("grasp.json"),
        &serde_json::to_string_pretty(&json)?,
    )?;
    write_atomically(&args.out.join("grasp.md"), &md)?;
    print!("{md}");
    println!(
        "wrote {}: grasp.json, grasp.md, scene-*.png",
        args.out.display()
    );
    Ok(())
}
