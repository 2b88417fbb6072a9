//! What the environment is configured by: the action box, the reward, when an episode ends, arm motion.

use serde::{Deserialize, Serialize};
use vpush_arm::MotionConfig;
use vpush_core::setting::check;

use crate::{ActionSpace, EnvError};

/// Reward r = r_coll + alpha (-c) + beta IG.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Weight of the motion cost c (metres); the paper's alpha = 1. The reference code uses 0.
    pub alpha: f32,
    /// Weight of the information gain; the paper's beta = 10.
    pub beta: f32,
    /// Collision penalty eta (from the reference code; the paper gives none): r_coll = -eta.
    pub eta: f32,
    /// On a collision, return only -eta (the reference code), not -eta plus the other terms.
    pub collision_reward_only: bool,
}

impl RewardConfig {
    /// The reward of a step with this outcome.
    pub fn of_step(&self, collision: bool, motion_m: f32, ig: f32) -> f32 {
        if collision && self.collision_reward_only {
            return -self.eta;
        }
        let r_coll = if collision { -self.eta } else { 0.0 };
        r_coll - self.alpha * motion_m + self.beta * ig
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            alpha: 1.0,
            beta: 10.0,
            eta: 25.0,
            collision_reward_only: false,
        }
    }
}

/// How the three last changes of h(M) end an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerminationRule {
    /// Each below tau_single AND their sum below tau_sum (the paper).
    And,
    /// Each below tau_single OR the sum below tau_sum (the reference code).
    Or,
}

/// When an episode ends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerminationConfig {
    /// tau_single.
    pub tau_single: f32,
    /// tau_sum.
    pub tau_sum: f32,
    /// AND (paper) or OR (reference code).
    pub rule: TerminationRule,
    /// Steps before the h(M) rule may end an episode (the reference code's guard is 4; the paper has none
    /// beyond needing three changes).
    pub min_steps: usize,
    /// Steps after which the episode is truncated.
    pub max_steps: usize,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        Self {
            tau_single: 0.01,
            tau_sum: 0.05,
            rule: TerminationRule::And,
            min_steps: 3,
            max_steps: 10,
        }
    }
}

/// The environment's configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// The action box.
    pub action_space: ActionSpace,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Termination.
    pub termination: TerminationConfig,
    /// Arm motion planning.
    pub motion: MotionConfig,
}

impl EnvConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), EnvError> {
        self.action_space.validate()?;
        let r = &self.reward;
        check("env.reward.alpha", r.alpha, 0.0, 1e6)?;
        check("env.reward.beta", r.beta, 0.0, 1e6)?;
        check("env.reward.eta", r.eta, 0.0, 1e6)?;
        let t = &self.termination;
        check("env.termination.tau_single", t.tau_single, 0.0, 1.0)?;
        check("env.termination.tau_sum", t.tau_sum, 0.0, 3.0)?;
        check("env.termination.max_steps", t.max_steps, 1, 10_000)?;
        check("env.termination.min_steps", t.min_steps, 0, t.max_steps)?;
        Ok(self.motion.validate()?)
    }
}
