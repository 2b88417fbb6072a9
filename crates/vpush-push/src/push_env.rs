//! The viewpoint-push pipeline one push at a time, for an agent that chooses the pushes (the Python package's
//! `vpush/ShelfPush-v0`): `reset` maps a scene from 3P and the viewpoint planner's first phase and lists the
//! pushes the arm can execute; `step` executes the chosen one, lets the planner view again, and rewards what
//! the push uncovered less what it disturbed ([`PushUtility`]). The episode ends as [`run_pipeline`]'s does: an
//! object dropped, the push uncovered no more than `tau_push`, no push is left; it is cut at `max_pushes`.
//!
//! [`run_pipeline`]: crate::run_pipeline

use vpush_env::{EnvError, MoveOutcome, ViewEnv};
use vpush_sim::Scene;
use vpush_views::{EpisodeOutcome, EpisodeTimings, GainConfig, ViewpointPlanner};

use crate::{
    executable_pushes, plan_push_approach, prepare_views_after_push, propose_pushes, push_in_env,
    run_first_views, run_view_phase, PipelineConfig, PushError, PushOutcome, PushProposal,
    PushUtility,
};

/// What one push step did.
#[derive(Clone, Debug, PartialEq)]
pub struct PushStep {
    /// The executed push's physics; `None` when the arm found no path to the chosen push (nothing moved).
    pub outcome: Option<PushOutcome>,
    /// h(M) before the push.
    pub entropy_before: f32,
    /// h(M) after the push and the views after it.
    pub entropy_after: f32,
    /// The push's utility: the h(M) it uncovered less its displacement and drop costs.
    pub reward: f32,
    /// The episode ended (a drop, too small a gain, no push left).
    pub terminated: bool,
    /// The episode reached `max_pushes`.
    pub truncated: bool,
}

struct Episode {
    seed: u64,
    views: EpisodeOutcome,
    timings: EpisodeTimings,
    initial: Scene,
    executable: Vec<PushProposal>,
    pushes: usize,
    done: bool,
}

/// The pipeline with the push choice left to the caller.
pub struct PushEnv {
    env: ViewEnv,
    planner: Box<dyn ViewpointPlanner>,
    config: PipelineConfig,
    gain: GainConfig,
    utility: PushUtility,
    episode: Option<Episode>,
}

impl PushEnv {
    /// A push environment over `env`'s world, viewing with `planner` between pushes.
    pub fn new(
        env: ViewEnv,
        planner: Box<dyn ViewpointPlanner>,
        config: PipelineConfig,
        gain: GainConfig,
        utility: PushUtility,
    ) -> Result<Self, PushError> {
        config.validate()?;
        utility.validate()?;
        Ok(Self {
            env,
            planner,
            config,
            gain,
            utility,
            episode: None,
        })
    }

    /// Samples the scene of `seed`, maps it from 3P and the planner's first phase, and lists the executable
    /// pushes.
    pub fn reset(&mut self, seed: u64) -> Result<&[PushProposal], PushError> {
        let scene = self.env.setup().sample_scene(seed)?;
        let (views, timings) = run_first_views(
            &mut self.env,
            &scene,
            seed,
            self.planner.as_mut(),
            &self.config,
            &self.gain,
        )?;
        let mut episode = Episode {
            seed,
            views,
            timings,
            initial: scene,
            executable: Vec::new(),
            pushes: 0,
            done: false,
        };
        episode.executable = self.executable()?;
        episode.done = episode.executable.is_empty() || self.config.max_pushes == 0;
        Ok(&self.episode.insert(episode).executable)
    }

    /// The pushes the arm can execute from where it stands in the current map, in the proposals' order.
    fn executable(&self) -> Result<Vec<PushProposal>, PushError> {
        let (map, arm, joints) = match (self.env.map(), self.env.arm(), self.env.joints()) {
            (Some(map), Some(arm), Some(joints)) => (map, arm, joints),
            _ => return Err(EnvError::State("no map or arm after reset").into()),
        };
        let board_z = map.config().board_top_z_m;
        let proposals = propose_pushes(map, &self.config.proposals, self.config.push.approach_m)?;
        executable_pushes(
            arm,
            &joints,
            proposals,
            &self.config.push,
            &self.config.arm,
            board_z,
        )
    }

    /// The pushes the next step chooses from.
    pub fn proposals(&self) -> &[PushProposal] {
        self.episode.as_ref().map_or(&[], |e| &e.executable)
    }

    /// Whether the episode has ended.
    pub fn done(&self) -> bool {
        self.episode.as_ref().is_none_or(|e| e.done)
    }

    /// The viewing environment (map, scene, truth).
    pub fn view_env(&self) -> &ViewEnv {
        &self.env
    }

    /// The viewpoint phases so far.
    pub fn views(&self) -> Option<&EpisodeOutcome> {
        self.episode.as_ref().map(|e| &e.views)
    }

    /// The scene the episode started from (before any push).
    pub fn initial_scene(&self) -> Option<&Scene> {
        self.episode.as_ref().map(|e| &e.initial)
    }

    /// Executes push `choice` of [`Self::proposals`], then a viewpoint phase.
    pub fn step(&mut self, choice: usize) -> Result<PushStep, PushError> {
        let episode = self
            .episode
            .as_ref()
            .ok_or(EnvError::State("step before reset"))?;
        if episode.done {
            return Err(EnvError::State("the episode has ended; call reset").into());
        }
        let Some(&chosen) = episode.executable.get(choice) else {
            return Err(PushError::InvalidPush(format!(
                "push {choice} chosen, but only {} are executable",
                episode.executable.len()
            )));
        };
        let motion_seed = episode.seed.wrapping_add(episode.pushes as u64);
        let entropy_before = self.env.map().map_or(1.0, |m| m.entropy());
        let outcome = if self.reaches(&chosen, motion_seed)? {
            Some(push_in_env(
                &mut self.env,
                &chosen.command(),
                &self.config.push,
                &self.config.arm,
            )?)
        } else {
            None
        };
        let dropped = outcome.as_ref().is_some_and(|o| !o.dropped.is_empty());
        if outcome.is_some() && !dropped {
            self.view_after_push(chosen.object_label)?;
        }
        let entropy_after = self.env.map().map_or(1.0, |m| m.entropy());
        let reward = outcome.as_ref().map_or(0.0, |o| {
            entropy_before
                - entropy_after
                - self.utility.displacement_weight_per_m * o.total_displacement_m
                - if dropped {
                    self.utility.drop_weight
                } else {
                    0.0
                }
        });
        let executable = self.executable()?;
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("step before reset"))?;
        episode.pushes += 1;
        episode.executable = executable;
        let terminated = dropped
            || (outcome.is_some() && entropy_before - entropy_after <= self.config.tau_push)
            || episode.executable.is_empty();
        let truncated = !terminated && episode.pushes >= self.config.max_pushes;
        episode.done = terminated || truncated;
        Ok(PushStep {
            outcome,
            entropy_before,
            entropy_after,
            reward,
            terminated,
            truncated,
        })
    }

    /// A step that pushes nothing (an agent's choice of a slot with no push behind it): the map and the
    /// scene stay, the reward is 0, and the step counts toward `max_pushes`, so an episode always ends.
    pub fn pass(&mut self) -> Result<PushStep, PushError> {
        let max_pushes = self.config.max_pushes;
        let entropy = self.env.map().map_or(1.0, |m| m.entropy());
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("step before reset"))?;
        if episode.done {
            return Err(EnvError::State("the episode has ended; call reset").into());
        }
        episode.pushes += 1;
        let truncated = episode.pushes >= max_pushes;
        episode.done = truncated;
        Ok(PushStep {
            outcome: None,
            entropy_before: entropy,
            entropy_after: entropy,
            reward: 0.0,
            terminated: false,
            truncated,
        })
    }

    /// Whether the arm finds a path to the push's approach (always, with the arm check off).
    fn reaches(&self, chosen: &PushProposal, motion_seed: u64) -> Result<bool, PushError> {
        if !self.config.arm.enabled {
            return Ok(true);
        }
        let (map, arm, joints) = match (self.env.map(), self.env.arm(), self.env.joints()) {
            (Some(map), Some(arm), Some(joints)) => (map, arm, joints),
            _ => return Err(EnvError::State("no map or arm after reset").into()),
        };
        let approach = plan_push_approach(
            arm,
            &joints,
            chosen,
            &self.config.push,
            &self.config.arm,
            map.config().board_top_z_m,
            motion_seed,
        )?;
        Ok(matches!(approach, MoveOutcome::Reached { .. }))
    }

    /// The viewpoint phase after a push of the object labelled `pushed`, as the pipeline runs it.
    fn view_after_push(&mut self, pushed: u16) -> Result<(), PushError> {
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("step before reset"))?;
        prepare_views_after_push(&mut self.env, &self.config, pushed)?;
        run_view_phase(
            &mut self.env,
            self.planner.as_mut(),
            &mut episode.views,
            &mut episode.timings,
            episode.pushes as u64 + 1,
            &self.config,
            &self.gain,
        )
    }
}
