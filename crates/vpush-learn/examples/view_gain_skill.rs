//! How well does each planner's score pick the view with the largest true gain? Episodes run as the view-gain
//! labels are made (from 3P, the best candidate taken, or a random one with probability 0.3), and at every step
//! every reachable candidate's true gain (rendered at 160 x 120 and counted, as the labels are) is set against
//! GMC's utility, its local gain alone, RSE's score and the learned planner's prediction (with and without its
//! map input). Per scorer: the share of the step's best gain that its top candidate reveals, and the Spearman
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
use vpush_views::{sample_candidates, score_views, GainConfig, Gmc, Oracle, PlanContext};

const SCORERS: [&str; 9] = [
    "gmc",
    "gmc-local",
    "rse",
    "learned",
    "learned-blind",
    "local-48x36",
    "local-nocap",
    "local-48x36-nocap",
    "local-96x72-nocap",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let first: u64 = args.next().map_or(Ok(500_000), |s| s.parse())?;
    let scenes: u64 = args.next().map_or(Ok(10), |s| s.parse())?;
    let model = PathBuf::from(args.next().unwrap_or_else(|| "models/learned".into()));
    let csv_path = PathBuf::from(args.next().unwrap_or_else(|| "view-gain-skill.csv".into()));
    let setup = Setup::new(SetupConfig::default())?;
    let label_camera = CameraConfig::sized(160, 120);
    let learned = ViewGainPlanner::load(&model)?;
    let blind = learned.clone().blind();
    let gain = GainConfig::default();
    let gmc = Gmc::new(gain.clone());
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path)?);
    writeln!(csv, "seed,step,candidate,true_gain,{}", SCORERS.join(","))?;
    let (mut shares, mut ranks) = (
        vec![Vec::new(); SCORERS.len()],
        vec![Vec::new(); SCORERS.len()],
    );
    let variants: Vec<GainConfig> = [(48, 36, 100.0), (24, 18, 1e6), (48, 36, 1e6), (96, 72, 1e6)]
        .iter()
        .map(|&(x, y, cap)| GainConfig {
            rays_x: x,
            rays_y: y,
            max_footprint_cells: cap,
            ..GainConfig::default()
        })
        .collect();
    for seed in first..first + scenes {
        let scene = setup.sample_scene(seed)?;
        let fixed = TerminationConfig {
            min_steps: usize::MAX,
            max_steps: 6,
            ..setup.env().termination.clone()
        };
        let mut env = ViewEnv::new(&setup).with_termination(fixed)?;
        env.reset(&scene, seed)?;
        let arm = setup.arm(&scene);
        let candidates =
            sample_candidates(128, seed, env.action_space(), setup.camera(), &gain, &arm)?;
        let renderer = Renderer::new(&scene, &label_camera)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x71E3_6A1B);
        let mut visited = vec![false; candidates.len()];
        for step in 0..6 {
            let (Some(map), Some(current), Some(world)) = (env.map(), env.pose(), env.world())
            else {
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
            if keep.is_empty() {
                break;
            }
            let rays: Vec<_> = open.iter().map(|&i| &candidates[i].rays).collect();
            let local = score_views(map, &rays, &gain, false);
            let mut columns = vec![
                gmc.utilities(&context, &open),
                local.iter().map(|s| s.revealed).collect(),
                local.iter().map(|s| s.rse).collect(),
                learned.predicted_gains(&context, &open)?,
                blind.predicted_gains(&context, &open)?,
            ];
            for v in &variants {
                let rays: Vec<_> = open
                    .iter()
                    .map(|&i| vpush_views::ViewRays::new(setup.camera(), &candidates[i].pose, v))
                    .collect::<Result<_, _>>()?;
                let refs: Vec<_> = rays.iter().collect();
                columns.push(
                    score_views(map, &refs, v, false)
                        .iter()
                        .map(|s| s.revealed)
                        .collect(),
                );
            }
            let true_gain: Vec<f64> = keep.iter().map(|&k| f64::from(truth[k])).collect();
            let best = true_gain.iter().copied().fold(0.0, f64::max);
            for (s, column) in columns.iter().enumerate() {
                let scores: Vec<f64> = keep.iter().map(|&k| f64::from(column[k])).collect();
                let top = (0..scores.len())
                    .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
                    .unwrap_or(0);
                if best > 0.0 {
                    shares[s].push(true_gain[top] / best);
                }
                ranks[s].push(spearman(&scores, &true_gain));
            }
            for &k in &keep {
                write!(csv, "{seed},{step},{},{}", open[k], truth[k])?;
                for column in &columns {
                    write!(csv, ",{}", column[k])?;
                }
                writeln!(csv)?;
            }
            let best_k = keep
                .iter()
                .copied()
                .max_by(|&a, &b| truth[a].total_cmp(&truth[b]).then(b.cmp(&a)))
                .unwrap_or(keep[0]);
            let chosen = if rng.random::<f64>() < 0.3 {
                open[keep[rng.random_range(0..keep.len())]]
            } else {
                open[best_k]
            };
            visited[chosen] = true;
            let action = env.action_space().to_action(&candidates[chosen].pose);
            let result = env.step(&action)?;
            if result.terminated || result.truncated {
                break;
            }
        }
        eprintln!("scene {seed} done");
    }
    println!("scorer         share of the best gain   spearman   steps");
    for (s, name) in SCORERS.iter().enumerate() {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        println!(
            "{name:<14} {:>22.3} {:>10.3} {:>7}",
            mean(&shares[s]),
            mean(&ranks[s]),
            shares[s].len()
        );
    }
    Ok(())
}
