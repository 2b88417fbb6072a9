//! How well does each planner's score pick the view with the largest true gain? Episodes run as the view-gain
//! labels are made (from 3P, the best candidate taken, or a random one with probability 0.3), and at every step
//! every reachable candidate's true gain (rendered at 160 x 120 and counted, as the labels are) is set against
//! GMC's utility, its local gain alone (also with a fan of four times the probe rays, and with no or a denser
//! hidden surface), RSE's score and the learned planner's prediction (with and without its map input). Per scorer: the share of the step's best gain that its top candidate reveals, and the Spearman
//! correlation of its scores with the true gains, averaged over steps. Every candidate's row goes to a CSV.
//!
//! ```text
//! cargo run --release -p vpush-learn --example view_gain_skill -- SEED SCENES MODEL_DIR OUT.csv
//! ```

use std::io::Write;
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_core::stats::spearman;
use vpush_env::{Setup, SetupConfig, TerminationConfig, ViewEnv, World};
use vpush_learn::ViewGainPlanner;
use vpush_sim::{CameraConfig, Renderer};
use vpush_views::{sample_candidates, score_views, GainConfig, Gmc, Oracle, PlanContext, ViewRays};

const SCORERS: [&str; 14] = [
    "gmc",
    "gmc-local",
    "gmc-local-48x36",
    "rse",
    "learned",
    "learned-blind",
    "gmc-local-h0",
    "gmc-local-h15",
    "covered-blocks",
    "x",
    "y",
    "z",
    "yaw",
    "pitch",
];

/// The columns that are scores (the rest are the candidate's pose).
const SCORED: usize = 9;

/// Every scorer this compares.
struct Scorers {
    gain: GainConfig,
    dense: GainConfig,
    hidden_none: GainConfig,
    hidden_dense: GainConfig,
    gmc: Gmc,
    learned: ViewGainPlanner,
    blind: ViewGainPlanner,
}

impl Scorers {
    /// The local gain of each of `open`'s candidates under another probe configuration.
    fn local(
        context: &PlanContext<'_>,
        open: &[usize],
        config: &GainConfig,
    ) -> Result<Vec<f32>, Box<dyn std::error::Error>> {
        let rays: Vec<_> = open
            .iter()
            .map(|&i| ViewRays::new(context.camera, &context.candidates[i].pose, config))
            .collect::<Result<_, _>>()?;
        let refs: Vec<_> = rays.iter().collect();
        Ok(score_views(context.map, &refs, config, false)
            .iter()
            .map(|s| s.revealed)
            .collect())
    }

    /// Each scorer's score of each of `open`'s candidates, in `SCORERS`' order (the pose's values last: the
    /// CSV's inputs for a model, not scorers).
    fn columns(
        &self,
        context: &PlanContext<'_>,
        open: &[usize],
    ) -> Result<Vec<Vec<f32>>, Box<dyn std::error::Error>> {
        let rays: Vec<_> = open.iter().map(|&i| &context.candidates[i].rays).collect();
        let local = score_views(context.map, &rays, &self.gain, true);
        let pose = |f: fn(&vpush_sim::ToolTipPose) -> f32| {
            open.iter()
                .map(|&i| f(&context.candidates[i].pose))
                .collect::<Vec<f32>>()
        };
        Ok(vec![
            self.gmc.utilities(context, open),
            local.iter().map(|s| s.revealed).collect(),
            Self::local(context, open, &self.dense)?,
            local.iter().map(|s| s.rse).collect(),
            self.learned.predicted_gains(context, open)?,
            self.blind.predicted_gains(context, open)?,
            Self::local(context, open, &self.hidden_none)?,
            Self::local(context, open, &self.hidden_dense)?,
            local.iter().map(|s| s.covered.len() as f32).collect(),
            pose(|p| p.x_m),
            pose(|p| p.y_m),
            pose(|p| p.z_m),
            pose(|p| p.yaw_deg),
            pose(|p| p.pitch_deg),
        ])
    }
}

/// Per scorer, the share of the best gain its top candidate kept and its rank correlation, one per step.
struct Tally {
    shares: Vec<Vec<f64>>,
    ranks: Vec<Vec<f64>>,
}

impl Tally {
    fn add(&mut self, columns: &[Vec<f32>], keep: &[usize], truth: &[f32]) {
        let true_gain: Vec<f64> = keep.iter().map(|&k| f64::from(truth[k])).collect();
        let best = true_gain.iter().copied().fold(0.0, f64::max);
        for (s, column) in columns.iter().enumerate() {
            let scores: Vec<f64> = keep.iter().map(|&k| f64::from(column[k])).collect();
            let top = (0..scores.len())
                .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
                .unwrap_or(0);
            if best > 0.0 {
                self.shares[s].push(true_gain[top] / best);
            }
            self.ranks[s].push(spearman(&scores, &true_gain));
        }
    }

    fn print(&self) {
        println!("scorer            share of the best gain   spearman   steps");
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        for (s, name) in SCORERS.iter().enumerate().take(SCORED) {
            println!(
                "{name:<17} {:>22.3} {:>10.3} {:>7}",
                mean(&self.shares[s]),
                mean(&self.ranks[s]),
                self.shares[s].len()
            );
        }
    }
}

/// One scene's episode, as the labels run it: every step's candidates scored, tallied and written.
fn run_scene(
    setup: &Setup,
    scorers: &Scorers,
    seed: u64,
    tally: &mut Tally,
    csv: &mut impl Write,
) -> Result<(), Box<dyn std::error::Error>> {
    let scene = setup.sample_scene(seed)?;
    let fixed = TerminationConfig {
        min_steps: usize::MAX,
        max_steps: STEPS,
        ..setup.env().termination.clone()
    };
    let mut env = ViewEnv::new(setup).with_termination(fixed)?;
    env.reset(&scene, seed)?;
    let arm = setup.arm(&scene);
    let candidates = sample_candidates(
        128,
        seed,
        env.action_space(),
        setup.camera(),
        &scorers.gain,
        &arm,
    )?;
    let renderer = Renderer::new(&scene, &CameraConfig::sized(160, 120))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x71E3_6A1B);
    let mut visited = vec![false; candidates.len()];
    for step in 0..STEPS {
        let (Some(map), Some(current), Some(world)) = (env.map(), env.pose(), env.world()) else {
            break;
        };
        let context = PlanContext {
            map,
            current: &current,
            camera: setup.camera(),
            candidates: &candidates,
            visited: &visited,
            step,
            observation: None,
            world: Some(World {
                renderer: &renderer,
                ..world
            }),
        };
        let (open, truth) = Oracle.candidate_gains(&context)?;
        let keep: Vec<usize> = (0..open.len()).filter(|&k| truth[k].is_finite()).collect();
        let Some(&best) = keep
            .iter()
            .max_by(|&&a, &&b| truth[a].total_cmp(&truth[b]).then(b.cmp(&a)))
        else {
            break;
        };
        let columns = scorers.columns(&context, &open)?;
        tally.add(&columns, &keep, &truth);
        for &k in &keep {
            write!(csv, "{seed},{step},{},{}", open[k], truth[k])?;
            for column in &columns {
                write!(csv, ",{}", column[k])?;
            }
            writeln!(csv)?;
        }
        let chosen = if rng.random::<f64>() < 0.3 {
            open[keep[rng.random_range(0..keep.len())]]
        } else {
            open[best]
        };
        visited[chosen] = true;
        let action = env.action_space().to_action(&candidates[chosen].pose);
        let result = env.step(&action)?;
        if result.terminated || result.truncated {
            break;
        }
    }
    Ok(())
}

/// Labelled steps per scene after 3P, as `vpush dataset views` makes them by default.
const STEPS: usize = 6;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let first: u64 = args.next().map_or(Ok(500_000), |s| s.parse())?;
    let scenes: u64 = args.next().map_or(Ok(10), |s| s.parse())?;
    let model = PathBuf::from(args.next().unwrap_or_else(|| "models/learned".into()));
    let csv_path = PathBuf::from(args.next().unwrap_or_else(|| "view-gain-skill.csv".into()));
    let setup = Setup::new(SetupConfig::default())?;
    let gain = GainConfig::default();
    let learned = ViewGainPlanner::load(&model, &gain)?;
    let scorers = Scorers {
        // GMC's local gain with four times the probe rays: what a denser fan is worth.
        dense: GainConfig {
            rays_x: 48,
            rays_y: 36,
            ..gain.clone()
        },
        hidden_none: GainConfig {
            hidden_surface_per_m: 0.0,
            ..gain.clone()
        },
        hidden_dense: GainConfig {
            hidden_surface_per_m: 15.0,
            ..gain.clone()
        },
        gmc: Gmc::new(gain.clone()),
        blind: learned.clone().blind(),
        learned,
        gain,
    };
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path)?);
    writeln!(csv, "seed,step,candidate,true_gain,{}", SCORERS.join(","))?;
    let mut tally = Tally {
        shares: vec![Vec::new(); SCORERS.len()],
        ranks: vec![Vec::new(); SCORERS.len()],
    };
    for seed in first..first + scenes {
        run_scene(&setup, &scorers, seed, &mut tally, &mut csv)?;
        eprintln!("scene {seed} done");
    }
    tally.print();
    Ok(())
}
