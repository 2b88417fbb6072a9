//! The gym-style viewpoint environment: `reset` maps a scene from 3P, `step` moves the camera to a 5D action,
//! renders, integrates, and returns observation, reward, terminated, truncated and info.

use std::collections::VecDeque;
use vpush_core::setting::check;

use glam::Vec3;
use serde::{Deserialize, Serialize};
use vpush_map::{information_gain, MapConfig, OccupancyHeightMap};
use vpush_sim::{
    execute_push, frame_seed, sample_scene, scan_view_with_robot, CameraConfig, PhysicsConfig,
    PushCommand, PushConfig, PushOutcome, Renderer, Scene, SceneSamplerConfig, ShelfGeometry,
    ToolTipPose, THREE_P_VIEWS,
};

use vpush_arm::{Joints, MotionConfig, HOME_JOINTS};

use crate::{ActionSpace, ArmInScene, MoveOutcome, PlanError};

/// Length of the observation vector (the paper's 43).
pub const OBSERVATION_LEN: usize = 43;
/// Length of the map latent inside the observation.
pub const LATENT_LEN: usize = 32;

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
    pub fn validate(&self) -> Result<(), PlanError> {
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
        self.motion
            .validate()
            .map_err(|e| PlanError::InvalidConfig(e.to_string()))
    }
}

/// Maps the map to the observation's 32 latent values. Zeros until the VAE exists.
pub trait MapEncoder: Send + Sync {
    /// Fills `latent` (length [`LATENT_LEN`]) from the map, each value in [-1, 1].
    fn encode(&self, map: &OccupancyHeightMap, latent: &mut [f32]);
}

/// The encoder used before a VAE is trained: all zeros.
pub struct ZeroEncoder;

impl MapEncoder for ZeroEncoder {
    fn encode(&self, _map: &OccupancyHeightMap, latent: &mut [f32]) {
        latent.fill(0.0);
    }
}

/// Everything `step` reports besides observation and reward.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// h(M) after the step.
    pub entropy: f32,
    /// Coverage after the step.
    pub coverage: f32,
    /// Information gain of the step.
    pub ig: f32,
    /// Motion cost: distance between the previous and the new camera positions, metres (0 when not executed).
    pub motion_cost_m: f32,
    /// The pose would collide or was unreachable, and was not executed.
    pub collision: bool,
    /// What it would have hit, or why it was unreachable.
    pub collision_with: Option<String>,
    /// The pose has no joint solution within the limits (flagged and penalised like a collision).
    pub unreachable: bool,
    /// The arm's joints after the step.
    pub joints: Joints,
    /// Joint-space length of the executed path, radians (the motion cost stays the camera distance).
    pub joint_path_rad: f64,
    /// Steps taken in this episode.
    pub steps: usize,
    /// The executed (or refused) tool-tip pose.
    pub pose: ToolTipPose,
}

/// The result of a step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResult {
    /// The observation after the step.
    pub observation: [f32; OBSERVATION_LEN],
    /// The reward.
    pub reward: f32,
    /// The episode ended (h(M) stopped changing, or a collision).
    pub terminated: bool,
    /// The episode hit `max_steps`.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// The home pose the arm starts from and the reference observation's initial last action.
pub const HOME_POSE: ToolTipPose = THREE_P_VIEWS[0];

struct Episode {
    scene: Scene,
    renderer: Renderer,
    arm: ArmInScene,
    joints: Joints,
    map: OccupancyHeightMap,
    seed: u64,
    steps: usize,
    pose: ToolTipPose,
    last_action: [f32; 5],
    last_ig: f32,
    last_motion_m: f32,
    last_collision: bool,
    entropy_changes: VecDeque<f32>,
    entropy_3p: f32,
    done: bool,
}

/// The viewpoint environment over one scene at a time.
pub struct ViewEnv {
    config: EnvConfig,
    camera: CameraConfig,
    map_config: MapConfig,
    views_3p: Vec<ToolTipPose>,
    encoder: Box<dyn MapEncoder>,
    sampling: Option<(ShelfGeometry, SceneSamplerConfig, PhysicsConfig)>,
    episode: Option<Episode>,
}

/// Largest distance between two camera positions in the action space, used to normalise the motion cost.
fn motion_scale(space: &ActionSpace) -> f32 {
    let d = Vec3::new(
        space.x_m[1] - space.x_m[0],
        space.y_m[1] - space.y_m[0],
        space.z_m[1] - space.z_m[0],
    );
    d.length().max(1e-3)
}

impl ViewEnv {
    /// An environment; `views_3p` are the initial views of every episode.
    pub fn new(
        config: EnvConfig,
        camera: CameraConfig,
        map_config: MapConfig,
        views_3p: Vec<ToolTipPose>,
    ) -> Result<Self, PlanError> {
        config.action_space.validate()?;
        camera.validate()?;
        map_config.validate()?;
        if config.termination.max_steps == 0 {
            return Err(PlanError::InvalidConfig(
                "termination.max_steps must be at least 1".into(),
            ));
        }
        Ok(Self {
            config,
            camera,
            map_config,
            views_3p,
            encoder: Box::new(ZeroEncoder),
            sampling: None,
            episode: None,
        })
    }

    /// Lets [`Self::reset_seed`] sample its scenes with these settings.
    pub fn with_scene_sampling(
        mut self,
        shelf: ShelfGeometry,
        sampler: SceneSamplerConfig,
        physics: PhysicsConfig,
    ) -> Self {
        self.sampling = Some((shelf, sampler, physics));
        self
    }

    /// The gym-style reset: samples the scene of `seed` (see [`Self::with_scene_sampling`]; the defaults
    /// otherwise), maps it from 3P and returns the observation.
    pub fn reset_seed(&mut self, seed: u64) -> Result<[f32; OBSERVATION_LEN], PlanError> {
        let (shelf, sampler, physics) = self.sampling.clone().unwrap_or_default();
        let scene = sample_scene(seed, &shelf, &sampler, &physics)?;
        self.reset(&scene, seed)
    }

    /// Replaces the map encoder (the VAE, once trained).
    pub fn set_encoder(&mut self, encoder: Box<dyn MapEncoder>) {
        self.encoder = encoder;
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The initial views every episode starts with.
    pub fn views_3p(&self) -> &[ToolTipPose] {
        &self.views_3p
    }

    /// The camera.
    pub fn camera(&self) -> &CameraConfig {
        &self.camera
    }

    /// Starts an episode on `scene`: maps it from the initial views and returns the observation. `seed` seeds
    /// the sensor noise of the episode.
    pub fn reset(&mut self, scene: &Scene, seed: u64) -> Result<[f32; OBSERVATION_LEN], PlanError> {
        let renderer = Renderer::new(scene, &self.camera)?;
        let arm = ArmInScene::new(scene, &self.camera, self.config.motion.clone());
        let mut map = OccupancyHeightMap::new(self.map_config.clone())?;
        // 3P with the arm: each view is taken where the arm got to, with its links masked.
        for (i, (outcome, q)) in arm
            .move_through(&self.views_3p, seed)?
            .into_iter()
            .enumerate()
        {
            if let MoveOutcome::Reached { .. } = outcome {
                scan_view_with_robot(
                    &renderer,
                    &mut map,
                    &self.views_3p[i],
                    &arm.robot_capsules(&q),
                    frame_seed(seed, i),
                )?;
            }
        }
        let entropy_3p = map.entropy();
        // As in the reference, the arm goes back home after 3P, and the episode starts there.
        let joints = HOME_JOINTS;
        self.episode = Some(Episode {
            scene: scene.clone(),
            renderer,
            arm,
            joints,
            map,
            seed,
            steps: 0,
            pose: HOME_POSE,
            last_action: self.config.action_space.to_action(&HOME_POSE),
            last_ig: 0.0,
            last_motion_m: 0.0,
            last_collision: false,
            entropy_changes: VecDeque::with_capacity(3),
            entropy_3p,
            done: false,
        });
        self.observation()
    }

    /// The scene as it is now (after any pushes).
    pub fn scene(&self) -> Option<&Scene> {
        self.episode.as_ref().map(|e| &e.scene)
    }

    /// Executes a push in physics on the current scene. Afterwards the renderer and the arm's obstacles are
    /// those of the pushed scene; the map is kept as it is (what moved is seen again by later views), and the
    /// viewpoint phase may start again ([`Self::resume_viewing`]).
    pub fn push(
        &mut self,
        command: &PushCommand,
        push: &PushConfig,
        physics: &PhysicsConfig,
    ) -> Result<PushOutcome, PlanError> {
        let camera = self.camera.clone();
        let motion = self.config.motion.clone();
        let episode = self
            .episode
            .as_mut()
            .ok_or_else(|| PlanError::State("push before reset".into()))?;
        let (after, outcome) = execute_push(&episode.scene, command, push, physics)?;
        if !outcome.blocked {
            episode.renderer = Renderer::new(&after, &camera)?;
            episode.arm = ArmInScene::new(&after, &camera, motion);
            episode.scene = after;
        }
        Ok(outcome)
    }

    /// Lets `step` run again after the episode's viewpoint phase ended (the pipeline's views after a push):
    /// clears the end flag, the termination history and the step count; map, pose and arm stay.
    pub fn resume_viewing(&mut self) -> Result<(), PlanError> {
        let episode = self
            .episode
            .as_mut()
            .ok_or_else(|| PlanError::State("no episode; call reset".into()))?;
        episode.done = false;
        episode.steps = 0;
        episode.entropy_changes.clear();
        Ok(())
    }

    /// The current map.
    pub fn map(&self) -> Option<&OccupancyHeightMap> {
        self.episode.as_ref().map(|e| &e.map)
    }

    /// h(M) right after 3P.
    pub fn entropy_3p(&self) -> Option<f32> {
        self.episode.as_ref().map(|e| e.entropy_3p)
    }

    /// The tool-tip pose the camera is at.
    pub fn pose(&self) -> Option<ToolTipPose> {
        self.episode.as_ref().map(|e| e.pose)
    }

    /// The arm's joints.
    pub fn joints(&self) -> Option<Joints> {
        self.episode.as_ref().map(|e| e.joints)
    }

    /// The arm among the current scene.
    pub fn arm(&self) -> Option<&ArmInScene> {
        self.episode.as_ref().map(|e| &e.arm)
    }

    /// Moves to a normalised action. NaN or out-of-range actions are errors and change nothing; a pose the
    /// wrist cannot take without hitting the scene is refused (collision flag, penalty, episode ends).
    pub fn step(&mut self, action: &[f32; 5]) -> Result<StepResult, PlanError> {
        let pose = self.config.action_space.to_pose(action)?;
        let reward_config = self.config.reward.clone();
        let termination = self.config.termination.clone();
        let episode = self
            .episode
            .as_mut()
            .ok_or_else(|| PlanError::State("step before reset".into()))?;
        if episode.done {
            return Err(PlanError::State("the episode has ended; call reset".into()));
        }
        episode.steps += 1;
        episode.last_action = *action;
        let outcome = episode.arm.move_to(
            &episode.joints,
            &pose,
            frame_seed(episode.seed, 1000 + episode.steps),
        )?;
        let (collision_with, unreachable, path_length_rad) = match &outcome {
            MoveOutcome::Reached {
                joints,
                path_length_rad,
                ..
            } => {
                episode.joints = *joints;
                (None, false, *path_length_rad)
            }
            MoveOutcome::Unreachable(why) => (Some(why.clone()), true, 0.0),
            MoveOutcome::Collision(what) => (Some(what.clone()), false, 0.0),
        };
        let (ig, motion_m, collision) = if collision_with.is_some() {
            (0.0, 0.0, true)
        } else {
            let before = episode.renderer.camera().world_from_camera(&episode.pose)?;
            let unknown_before = episode.map.unknown_cell_count();
            let entropy_before = episode.map.entropy();
            let noise_seed = frame_seed(episode.seed, self.views_3p.len() + episode.steps);
            let robot = episode.arm.robot_capsules(&episode.joints);
            let (record, _) = scan_view_with_robot(
                &episode.renderer,
                &mut episode.map,
                &pose,
                &robot,
                noise_seed,
            )?;
            let motion = Vec3::from(record.camera_position_m).distance(before.translation.into());
            episode.pose = pose;
            if episode.entropy_changes.len() == 3 {
                episode.entropy_changes.pop_front();
            }
            episode
                .entropy_changes
                .push_back(entropy_before - record.entropy);
            (
                information_gain(unknown_before, episode.map.unknown_cell_count()),
                motion,
                false,
            )
        };
        episode.last_ig = ig;
        episode.last_motion_m = motion_m;
        episode.last_collision = collision;
        let reward = if collision && reward_config.collision_reward_only {
            -reward_config.eta
        } else {
            let r_coll = if collision { -reward_config.eta } else { 0.0 };
            r_coll - reward_config.alpha * motion_m + reward_config.beta * ig
        };
        let settled =
            episode.entropy_changes.len() == 3 && episode.steps >= termination.min_steps && {
                let each = episode
                    .entropy_changes
                    .iter()
                    .all(|d| *d < termination.tau_single);
                let sum = episode.entropy_changes.iter().sum::<f32>() < termination.tau_sum;
                match termination.rule {
                    TerminationRule::And => each && sum,
                    TerminationRule::Or => each || sum,
                }
            };
        let terminated = collision || settled;
        let truncated = !terminated && episode.steps >= termination.max_steps;
        episode.done = terminated || truncated;
        let info = StepInfo {
            entropy: episode.map.entropy(),
            coverage: episode.map.coverage(),
            ig,
            motion_cost_m: motion_m,
            collision,
            collision_with,
            unreachable,
            joints: episode.joints,
            joint_path_rad: path_length_rad,
            steps: episode.steps,
            pose,
        };
        Ok(StepResult {
            observation: self.observation()?,
            reward,
            terminated,
            truncated,
            info,
        })
    }

    /// The observation: latent (32), last action (5), IG, motion cost, collision flag, centre of the largest
    /// unknown region (3), every value in [-1, 1].
    pub fn observation(&self) -> Result<[f32; OBSERVATION_LEN], PlanError> {
        let episode = self
            .episode
            .as_ref()
            .ok_or_else(|| PlanError::State("no episode; call reset".into()))?;
        let mut obs = [0.0f32; OBSERVATION_LEN];
        self.encoder.encode(&episode.map, &mut obs[..LATENT_LEN]);
        obs[LATENT_LEN..LATENT_LEN + 5].copy_from_slice(&episode.last_action);
        obs[37] = 2.0 * episode.last_ig.clamp(0.0, 1.0) - 1.0;
        obs[38] = 2.0
            * (episode.last_motion_m / motion_scale(&self.config.action_space)).clamp(0.0, 1.0)
            - 1.0;
        obs[39] = if episode.last_collision { 1.0 } else { -1.0 };
        let config = episode.map.config();
        let [x, y] = episode.map.unknown_target_m();
        let norm = |v: f32, r: [f32; 2]| (2.0 * (v - r[0]) / (r[1] - r[0]) - 1.0).clamp(-1.0, 1.0);
        obs[40] = norm(x, config.evaluation_x_m);
        obs[41] = norm(y, config.evaluation_y_m);
        // The reference fixes z at 0.97 m; it carries the height of the target above the board, normalised to
        // the action space's z range.
        obs[42] = norm(0.97, self.config.action_space.z_m);
        for v in &mut obs {
            *v = v.clamp(-1.0, 1.0);
        }
        Ok(obs)
    }

    /// The declared bounds of every observation value: [-1, 1].
    pub fn observation_bounds() -> ([f32; OBSERVATION_LEN], [f32; OBSERVATION_LEN]) {
        ([-1.0; OBSERVATION_LEN], [1.0; OBSERVATION_LEN])
    }
}
