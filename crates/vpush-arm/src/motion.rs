//! Joint-space motion: a straight move when it is free, otherwise RRT-Connect within a time budget, then
//! shortcutting.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use vpush_core::setting::check;

use crate::{ArmCollisionModel, ArmError, Joints};

/// Motion planning settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionConfig {
    /// Give up after this many RRT-Connect iterations. A count, not a wall-clock budget, so that the same seed
    /// plans the same path however loaded the machine is. 5,000 take about 0.2 s on one core of the
    /// development machine (the time budget this count replaced); the paths of the evaluations need up to about
    /// 3,000 (measured over 30 scenes of the push evaluation).
    pub max_iterations: usize,
    /// Longest tree edge, radians (largest joint change).
    pub step_rad: f64,
    /// Shortcutting attempts on a found path.
    pub shortcut_tries: usize,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            max_iterations: 5_000,
            step_rad: 0.3,
            shortcut_tries: 40,
        }
    }
}

impl MotionConfig {
    /// Checks every value: a positive edge length (zero would never reach anything), an iteration budget that ends.
    pub fn validate(&self) -> Result<(), ArmError> {
        check(
            "env.motion.max_iterations",
            self.max_iterations,
            1,
            1_000_000,
        )?;
        check(
            "env.motion.step_rad",
            self.step_rad,
            1e-3,
            2.0 * std::f64::consts::PI,
        )?;
        check("env.motion.shortcut_tries", self.shortcut_tries, 0, 100_000)?;
        Ok(())
    }
}

/// A collision-free joint path and what it cost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointPath {
    /// Waypoints from start to goal.
    pub waypoints: Vec<Joints>,
    /// Sum of the joint-space (Euclidean) lengths of the segments, radians.
    pub length_rad: f64,
    /// Whether the straight move was free (no planning needed).
    pub straight: bool,
}

fn distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn steer(from: &Joints, to: &Joints, step: f64) -> Joints {
    let d = a_max(from, to);
    if d <= step {
        return *to;
    }
    let s = step / d;
    std::array::from_fn(|i| from[i] + (to[i] - from[i]) * s)
}

fn a_max(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn length(path: &[Joints]) -> f64 {
    path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
}

/// A collision-free path from `start` to `goal`; `seed` makes the sampling reproducible.
pub fn plan_motion(
    model: &ArmCollisionModel,
    start: &Joints,
    goal: &Joints,
    config: &MotionConfig,
    seed: u64,
) -> Result<JointPath, ArmError> {
    config.validate()?;
    if let Some(hit) = model.check(start) {
        return Err(ArmError::NoPath(format!(
            "the start is in collision ({hit})"
        )));
    }
    if let Some(hit) = model.check(goal) {
        return Err(ArmError::NoPath(format!(
            "the goal is in collision ({hit})"
        )));
    }
    if model.check_path(start, goal).is_none() {
        return Ok(JointPath {
            waypoints: vec![*start, *goal],
            length_rad: distance(start, goal),
            straight: true,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let arm = model.arm();
    // Two trees of (configuration, parent index).
    let mut trees: [Vec<(Joints, usize)>; 2] = [vec![(*start, 0)], vec![(*goal, 0)]];
    let nearest = |tree: &[(Joints, usize)], q: &Joints| {
        (0..tree.len())
            .min_by(|&a, &b| distance(&tree[a].0, q).total_cmp(&distance(&tree[b].0, q)))
            .unwrap_or(0)
    };
    let mut iterations = 0;
    while iterations < config.max_iterations {
        iterations += 1;
        let sample: Joints = std::array::from_fn(|i| rng.random_range(arm.lower[i]..=arm.upper[i]));
        let (a, b) = if iterations % 2 == 0 { (0, 1) } else { (1, 0) };
        // Extend tree a toward the sample.
        let near = nearest(&trees[a], &sample);
        let new = steer(&trees[a][near].0, &sample, config.step_rad);
        if model.check_path(&trees[a][near].0, &new).is_some() {
            continue;
        }
        trees[a].push((new, near));
        let new_index = trees[a].len() - 1;
        // Connect tree b toward the new node.
        let mut from = nearest(&trees[b], &new);
        // Each connect step moves `step_rad` closer in the largest joint, so this many reach any node; the
        // bound only guards against round-off that would keep the loop from meeting `new` exactly.
        let connect_steps = (a_max(&trees[b][from].0, &new) / config.step_rad).ceil() as usize + 2;
        for _ in 0..connect_steps {
            let target = steer(&trees[b][from].0, &new, config.step_rad);
            if model.check_path(&trees[b][from].0, &target).is_some() {
                break;
            }
            trees[b].push((target, from));
            from = trees[b].len() - 1;
            if a_max(&target, &new) < 1e-9 {
                // Joined: walk both trees back to their roots.
                let walk = |tree: &[(Joints, usize)], mut i: usize| {
                    let mut out = vec![tree[i].0];
                    while i != 0 {
                        i = tree[i].1;
                        out.push(tree[i].0);
                    }
                    out
                };
                let (mut to_a, to_b) = (walk(&trees[a], new_index), walk(&trees[b], from));
                to_a.reverse();
                let mut path: Vec<Joints> =
                    to_a.into_iter().chain(to_b.into_iter().skip(1)).collect();
                if a == 1 {
                    path.reverse();
                }
                shortcut(model, &mut path, config.shortcut_tries, &mut rng);
                return Ok(JointPath {
                    length_rad: length(&path),
                    waypoints: path,
                    straight: false,
                });
            }
        }
    }
    Err(ArmError::NoPath(format!(
        "none found in {iterations} iterations"
    )))
}

/// Replaces random sub-paths by straight moves where those are free.
fn shortcut(model: &ArmCollisionModel, path: &mut Vec<Joints>, tries: usize, rng: &mut ChaCha8Rng) {
    for _ in 0..tries {
        if path.len() < 3 {
            return;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        if model.check_path(&path[i], &path[j]).is_none() {
            path.drain(i + 1..j);
        }
    }
}
