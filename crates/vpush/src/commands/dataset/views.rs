//! `vpush dataset views`: self-supervised view-gain labels. On each scene an episode runs from 3P; at every step
//! every reachable unvisited candidate is rendered (the arm where it would stand) and the unknown cells its view
//! would reveal are counted, exactly what the environment would measure; the step's map input, the candidates
//! and their gains go to the shard file, with each candidate's ray-walk scores (the view ranker's inputs). The
//! episode goes on with the best candidate, or with probability
//! `--explore` a random one, so the maps cover more than the oracle's path. With `--policy-model` it goes on with
//! a learned planner's choice instead of the best candidate, so the labels are of the maps that planner itself
//! reaches (DAgger's data: a ranker trained on the oracle's maps alone never sees its own mistakes' maps).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::json;
use vpush_env::{Setup, TerminationConfig, ViewEnv, World};
use vpush_formats::{
    ViewGainHeader, ViewGainSample, ViewGainStep, ViewGainWriter, NO_WALK_RAYS, WALK_SCORES,
};
use vpush_learn::map_input::{INPUT_COLS, INPUT_ROWS};
use vpush_learn::view_gain_input::{gain_input_from_map, pose_values, GAIN_INPUT_CHANNELS};
use vpush_learn::{ViewGainPlanner, WalkScorer};
use vpush_sim::{Renderer, Scene};
use vpush_views::{sample_candidates, Candidate, Oracle, PlanContext};

use super::{create_shard, finish_shard, parse_shard, shard_seeds};
use crate::config::VpushConfig;
use crate::models::{load_view_gain, ModelFiles};
use crate::ui::progress_bar;
use crate::GIT_REV;

/// Arguments of `vpush dataset views`.
#[derive(Debug, Args)]
pub struct ViewsArgs {
    /// Scenes in the whole dataset (over all shards).
    #[arg(long, default_value_t = 20)]
    pub scenes: u64,
    /// Seed of the first scene. Keep training seeds apart from the evaluation's (which start at 1000000).
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed_start: u64,
    /// This process's shard, as i/n: it labels the i-th of n contiguous seed ranges.
    #[arg(long, default_value = "0/1")]
    pub shard: String,
    /// Labelled steps per scene after 3P.
    #[arg(long, default_value_t = 6)]
    pub steps: usize,
    /// Probability that the episode goes on with a random candidate instead of the best one.
    #[arg(long, default_value_t = 0.3)]
    pub explore: f64,
    /// Go on with this learned planner's choice (a `vpush train ranker` model directory) instead of the
    /// best candidate's, so the maps are those the planner reaches. Default: the best candidate.
    #[arg(long)]
    pub policy_model: Option<PathBuf>,
    /// The candidates are rendered at the camera's resolution divided by this (1: exactly the gain the
    /// environment measures; 2 at 320 x 240 ranks the candidates as 320 x 240 does, Spearman 0.98, at a third
    /// of the cost).
    #[arg(long, default_value_t = 1)]
    pub label_scale: u32,
    /// Leave out the candidates' ray-walk scores: labels for `vpush train views` alone, which does not read
    /// them (`vpush train ranker` refuses such files), without the walk's cost (with the ranker's 96 x 72
    /// probe rays, more than half of a label step's).
    #[arg(long)]
    pub no_walk: bool,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/view-gains")]
    pub out: PathBuf,
}

/// Runs `vpush dataset views`.
pub fn run(args: &ViewsArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let (index, count) = parse_shard(&args.shard)?;
    if !(0.0..=1.0).contains(&args.explore) {
        bail!("--explore {} is not a probability", args.explore);
    }
    if !(1..=8).contains(&args.label_scale) {
        bail!("--label-scale {} is not between 1 and 8", args.label_scale);
    }
    if !(1..=1000).contains(&args.steps) {
        bail!("--steps {} is not between 1 and 1000", args.steps);
    }
    let setup = config.setup()?;
    let mut label_camera = setup.camera().clone();
    label_camera.width /= args.label_scale;
    label_camera.height /= args.label_scale;
    label_camera
        .validate()
        .with_context(|| format!("--label-scale {}", args.label_scale))?;
    let range = shard_seeds(args.seed_start, args.scenes, index, count)?;
    let seeds = range.half_open();
    let policy = match &args.policy_model {
        Some(dir) => {
            let planner = load_view_gain(dir, &config.eval.gain)
                .with_context(|| format!("--policy-model {}", dir.display()))?;
            if planner.walk_rays().is_none() {
                bail!(
                    "--policy-model {} has no ranker.json: the policy must be a `vpush train ranker` model",
                    dir.display()
                );
            }
            Some((planner, ModelFiles::of_dir(dir)?))
        }
        None => None,
    };
    let chooser = match &policy {
        Some((_, files)) => json!({"model": files}),
        None => json!("best"),
    };
    let source = json!({
        "policy": {"chooser": chooser, "with_probability": 1.0 - args.explore, "else": "random"},
        "steps": args.steps, "label_camera": [label_camera.width, label_camera.height],
        "shard": [index, count], "scenes": args.scenes, "config": config,
    });
    let walk =
        (!args.no_walk).then(|| WalkScorer::new(&config.eval.gain, config.views.ranker.walk_rays));
    let header = ViewGainHeader::new(
        [GAIN_INPUT_CHANNELS, INPUT_ROWS, INPUT_COLS],
        seeds,
        source,
        GIT_REV,
    )
    .with_walk_rays(walk.as_ref().map_or(NO_WALK_RAYS, WalkScorer::rays));
    let mut shard = create_shard(&args.out, "view-gains", index, count, "vpgains")?;
    let mut writer = ViewGainWriter::new(&mut shard.file, header)?;
    let t0 = std::time::Instant::now();
    let all: Vec<u64> = range.to_vec();
    let bar = progress_bar(
        all.len() as u64,
        "{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}",
    );
    let job = LabelJob {
        config: &config,
        setup: &setup,
        label_camera: &label_camera,
        steps: args.steps,
        explore: args.explore,
        walk,
        policy: policy.as_ref().map(|(planner, _)| planner),
    };
    let mut candidates = 0usize;
    // Scenes in parallel (each step's candidates too), written in seed order, a batch at a time.
    for batch in all.chunks(8) {
        let scenes = batch
            .par_iter()
            .map(|&seed| {
                let steps = job
                    .label_scene(seed)
                    .with_context(|| format!("labelling the views of scene {seed}"));
                bar.inc(1);
                steps
            })
            .collect::<Result<Vec<_>>>()?;
        for sample in scenes.iter().flatten() {
            writer.write(sample)?;
            candidates += sample.step.gains.len();
        }
    }
    bar.finish_and_clear();
    let records = writer.finish()?;
    finish_shard(
        shard,
        json!({
            "seeds": seeds,
            "records": records,
            "labelled_candidates": candidates,
            "wall_s": t0.elapsed().as_secs_f64(),
        }),
    )
}

/// What labelling one scene needs.
struct LabelJob<'a> {
    config: &'a VpushConfig,
    setup: &'a Setup,
    label_camera: &'a vpush_sim::CameraConfig,
    steps: usize,
    explore: f64,
    /// The walk whose scores go beside the labels; none: labels without them (`--no-walk`).
    walk: Option<WalkScorer>,
    /// The learned planner whose choice the episode follows; none: the best candidate.
    policy: Option<&'a ViewGainPlanner>,
}

impl LabelJob<'_> {
    /// The labelled steps of one scene's episode.
    fn label_scene(&self, seed: u64) -> Result<Vec<ViewGainSample>> {
        let setup = self.setup;
        let scene = setup.sample_scene(seed)?;
        let fixed = TerminationConfig {
            min_steps: usize::MAX,
            max_steps: self.steps,
            ..setup.env().termination.clone()
        };
        let mut env = ViewEnv::new(setup).with_termination(fixed)?;
        env.reset(&scene, seed)?;
        let candidates = self.candidates(&env, &scene, seed)?;
        let label_renderer = Renderer::new(&scene, self.label_camera)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x71E3_6A1B);
        let mut visited = vec![false; candidates.len()];
        let mut out = Vec::new();
        for step in 0..self.steps {
            let (map, current, world) = match (env.map(), env.pose(), env.world()) {
                (Some(m), Some(p), Some(w)) => (m, p, w),
                _ => bail!("the environment lost its episode"),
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
                    renderer: &label_renderer,
                    ..world
                }),
            };
            let (open, gains) = Oracle.candidate_gains(&context)?;
            let reachable: Vec<(usize, f32)> = open
                .into_iter()
                .zip(gains)
                .filter(|(_, g)| g.is_finite())
                .collect();
            let reachable_indices: Vec<usize> = reachable.iter().map(|&(i, _)| i).collect();
            let walk = match &self.walk {
                Some(walk) => walk.scores(&context, &reachable_indices)?,
                None => Vec::new(),
            };
            let gains: Vec<f32> = reachable.iter().map(|&(_, g)| g).collect();
            let Some(best) = first_best(&gains) else {
                break;
            };
            let chosen = if rng.random::<f64>() < self.explore {
                reachable[rng.random_range(0..reachable.len())].0
            } else {
                match self.policy {
                    Some(planner) => {
                        self.policy_choice(planner, &context, &reachable_indices, &walk)?
                    }
                    None => reachable_indices[best],
                }
            };
            out.push(ViewGainSample {
                step: ViewGainStep {
                    seed,
                    step: step as u16,
                    poses: reachable
                        .iter()
                        .map(|&(i, _)| pose_values(&candidates[i].pose))
                        .collect(),
                    gains,
                    walk,
                },
                input: gain_input_from_map(map),
            });
            visited[chosen] = true;
            let action = env.action_space().to_action(&candidates[chosen].pose);
            let result = env.step(&action)?;
            if result.terminated || result.truncated {
                break;
            }
        }
        Ok(out)
    }

    /// The scene's candidate views, sampled as the evaluation samples them.
    fn candidates(&self, env: &ViewEnv, scene: &Scene, seed: u64) -> Result<Vec<Candidate>> {
        let eval = &self.config.eval;
        Ok(sample_candidates(
            eval.candidates,
            seed,
            env.action_space(),
            self.setup.camera(),
            &eval.gain,
            &self.setup.arm(scene),
        )?)
    }

    /// The reachable candidate `planner` would take (the first of equal scores), the job's walk reused when
    /// the planner was trained on it.
    fn policy_choice(
        &self,
        planner: &ViewGainPlanner,
        context: &PlanContext<'_>,
        reachable: &[usize],
        walk: &[[f32; WALK_SCORES]],
    ) -> Result<usize> {
        let scores = match &self.walk {
            Some(job_walk) => {
                planner.scores_with_walk(context, reachable, walk, job_walk.rays())?
            }
            None => planner.scores(context, reachable)?,
        };
        let best = first_best(&scores).context("no reachable candidate to choose")?;
        Ok(reachable[best])
    }
}

/// The index of the largest score, the first of equal ones (as the planners break ties).
fn first_best(scores: &[f32]) -> Option<usize> {
    (0..scores.len()).max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_sim::CameraConfig;

    /// A label job at 160 x 120 that always goes on with the best candidate.
    fn job_config() -> VpushConfig {
        let mut config = VpushConfig {
            camera: CameraConfig::sized(160, 120),
            ..VpushConfig::default()
        };
        config.eval.candidates = 24;
        config
    }

    /// A label job of `steps` steps at the camera's own resolution.
    fn label_job<'a>(
        config: &'a VpushConfig,
        setup: &'a Setup,
        steps: usize,
        explore: f64,
        policy: Option<&'a ViewGainPlanner>,
    ) -> LabelJob<'a> {
        LabelJob {
            config,
            setup,
            label_camera: setup.camera(),
            steps,
            explore,
            walk: Some(WalkScorer::new(
                &config.eval.gain,
                config.views.ranker.walk_rays,
            )),
            policy,
        }
    }

    /// The probe rays of a job's walk.
    fn job_walk_rays(job: &LabelJob<'_>) -> [u32; 2] {
        job.walk.as_ref().expect("a walk").rays()
    }

    /// A fresh environment on scene `seed`, to replay a labelled episode.
    fn replay_env(setup: &Setup, seed: u64) -> ViewEnv {
        let scene = setup.sample_scene(seed).expect("scene");
        let mut env = ViewEnv::new(setup);
        env.reset(&scene, seed).expect("reset");
        env
    }

    #[test]
    fn a_label_is_the_gain_the_environment_measures_when_it_takes_that_view() {
        let config = job_config();
        let setup = config.setup().expect("setup");
        let job = label_job(&config, &setup, 3, 0.0, None);
        let seed = 5;
        let labelled = job.label_scene(seed).expect("labels");
        assert!(labelled.len() >= 2, "{} steps labelled", labelled.len());
        // Replay the episode: each step takes the best labelled candidate, and the map must lose exactly as
        // many unknown cells as its label says.
        let mut env = replay_env(&setup, seed);
        for sample in &labelled {
            let step = &sample.step;
            assert_eq!(sample.input, gain_input_from_map(env.map().expect("map")));
            assert_eq!(
                step.walk.len(),
                step.poses.len(),
                "one set of walk scores per candidate"
            );
            let best = first_best(&step.gains).expect("a candidate");
            let pose = vpush_learn::view_gain_input::pose_of_values(&step.poses[best]);
            let before = env.map().expect("map").unknown_cell_count() as i64;
            let result = env
                .step(&env.action_space().to_action(&pose))
                .expect("steps");
            assert!(!result.info.collision, "step {} collided", step.step);
            let after = env.map().expect("map").unknown_cell_count() as i64;
            assert_eq!(
                step.gains[best] as i64,
                before - after,
                "step {}",
                step.step
            );
        }
    }

    /// The shipped learned planner, from the repository's `models/learned`.
    fn shipped_planner(config: &VpushConfig) -> ViewGainPlanner {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/learned");
        load_view_gain(&dir, &config.eval.gain).expect("the shipped learned planner")
    }

    #[test]
    fn a_policy_episode_takes_the_planners_own_choice_and_its_labels_are_what_the_environment_measures(
    ) {
        let config = job_config();
        let setup = config.setup().expect("setup");
        let planner = shipped_planner(&config);
        let job = label_job(&config, &setup, 4, 0.0, Some(&planner));
        assert_eq!(
            planner.walk_rays(),
            Some(job_walk_rays(&job)),
            "the walk is reused"
        );
        let seed = 5;
        let labelled = job.label_scene(seed).expect("labels");
        assert!(labelled.len() >= 3, "{} steps labelled", labelled.len());
        // Replay: each step takes the candidate the planner scores best with its own walk; the map inputs must
        // follow, and the taken view's label must be what the map loses.
        let mut env = replay_env(&setup, seed);
        let scene = setup.sample_scene(seed).expect("scene");
        let candidates = job.candidates(&env, &scene, seed).expect("candidates");
        let mut visited = vec![false; candidates.len()];
        let mut off_the_oracles_path = 0;
        for sample in &labelled {
            let step = &sample.step;
            let map = env.map().expect("map");
            assert!(
                sample.input == gain_input_from_map(map),
                "the map input of step {} is not the replayed map's",
                step.step
            );
            let open: Vec<usize> = step
                .poses
                .iter()
                .map(|p| {
                    (0..candidates.len())
                        .find(|&i| !visited[i] && pose_values(&candidates[i].pose) == *p)
                        .expect("a labelled pose is an open candidate")
                })
                .collect();
            let current = env.pose().expect("pose");
            let context = PlanContext {
                map,
                current: &current,
                camera: setup.camera(),
                candidates: &candidates,
                visited: &visited,
                step: step.step as usize,
                observation: None,
                world: None,
            };
            let scores = planner.scores(&context, &open).expect("scores");
            assert_eq!(
                planner
                    .scores_with_walk(&context, &open, &step.walk, job_walk_rays(&job))
                    .expect("scores"),
                scores,
                "the labels' walk, reused, scores as the planner's own"
            );
            assert!(
                planner
                    .scores_with_walk(&context, &open, &step.walk[1..], job_walk_rays(&job))
                    .is_err(),
                "a walk of other candidates than the open ones is an error"
            );
            let taken = first_best(&scores).expect("a candidate");
            let best_gain = step.gains.iter().copied().fold(f32::MIN, f32::max);
            if step.gains[taken] < best_gain {
                off_the_oracles_path += 1;
            }
            let before = map.unknown_cell_count() as i64;
            visited[open[taken]] = true;
            env.step(&env.action_space().to_action(&candidates[open[taken]].pose))
                .expect("steps");
            let after = env.map().expect("map").unknown_cell_count() as i64;
            assert_eq!(
                step.gains[taken] as i64,
                before - after,
                "step {}",
                step.step
            );
        }
        assert!(
            off_the_oracles_path > 0,
            "the planner took the best view at every step, so the replay cannot tell its path from the oracle's"
        );
    }

    #[test]
    fn labels_without_the_walk_are_the_same_labels_without_its_scores() {
        let config = job_config();
        let setup = config.setup().expect("setup");
        let with_walk = label_job(&config, &setup, 2, 0.5, None);
        let without = LabelJob {
            walk: None,
            ..label_job(&config, &setup, 2, 0.5, None)
        };
        let (a, b) = (
            with_walk.label_scene(8).expect("labels"),
            without.label_scene(8).expect("labels"),
        );
        assert_eq!(a.len(), b.len());
        for (a, b) in a.iter().zip(&b) {
            assert!(b.step.walk.is_empty() && !a.step.walk.is_empty());
            assert_eq!(a.input, b.input);
            assert_eq!(
                (&a.step.poses, &a.step.gains),
                (&b.step.poses, &b.step.gains)
            );
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_labels() {
        let config = job_config();
        let setup = config.setup().expect("setup");
        let job = label_job(&config, &setup, 2, 0.5, None);
        assert_eq!(
            job.label_scene(8).expect("labels"),
            job.label_scene(8).expect("labels")
        );
    }
}
