//! The gym-style viewpoint environment: `reset` maps a scene from 3P, `step` moves the camera to a 5D action,
//! renders, integrates, and returns observation, reward, terminated, truncated and info.

use std::collections::VecDeque;

use glam::Vec3;
use serde::{Deserialize, Serialize};
use vpush_arm::{Joints, HOME_JOINTS};
use vpush_map::{DepthImage, OccupancyHeightMap};
use vpush_sim::{Renderer, Scene, ToolTipPose, THREE_P_VIEWS};

use crate::scan::scan_view_counted;
use crate::{
    frame_seed, map_accuracy, run_three_p_with, ActionSpace, ArmInScene, EnvError, MapAccuracy,
    MapEncoder, MoveOutcome, Observation, Setup, TerminationConfig, TerminationRule, TrueMap,
    ZeroEncoder, OBSERVATION_LEN,
};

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

/// The simulator behind an episode, for planners allowed to see it (the oracle): what a view from any pose
/// would show, with the arm where it would be.
#[derive(Clone, Copy)]
pub struct World<'a> {
    /// The renderer of the current scene.
    pub renderer: &'a Renderer,
    /// The arm among the current scene.
    pub arm: &'a ArmInScene,
    /// The arm's joints now.
    pub joints: Joints,
}

/// The home pose the arm starts from and the reference observation's initial last action.
pub const HOME_POSE: ToolTipPose = THREE_P_VIEWS[0];

struct Episode {
    scene: Scene,
    /// The true map of `scene`, for scoring the map (never seen by a planner).
    truth: TrueMap,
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
    /// The depth image every step draws into.
    image: DepthImage,
}

impl Episode {
    /// Scans the view at `pose` (the arm is already there): returns its information gain, the camera's motion
    /// and the map's unknown cells after it, and remembers the change of h(M) for the termination rule.
    fn view(&mut self, pose: &ToolTipPose, noise_seed: u64) -> Result<(f32, f32, usize), EnvError> {
        let before = self.renderer.camera().world_from_camera(&self.pose)?;
        let unknown_before = self.map.unknown_cell_count();
        let entropy_before = self.map.entropy_of(unknown_before);
        let robot = self.arm.robot_capsules(&self.joints);
        let (record, _, unknown_after) = scan_view_counted(
            &self.renderer,
            &mut self.map,
            pose,
            &robot,
            noise_seed,
            &mut self.image,
            unknown_before,
        )?;
        let motion = Vec3::from(record.camera_position_m).distance(before.translation.into());
        self.pose = *pose;
        if self.entropy_changes.len() == 3 {
            self.entropy_changes.pop_front();
        }
        self.entropy_changes
            .push_back(entropy_before - record.entropy);
        Ok((record.ig, motion, unknown_after))
    }

    /// Whether the last three changes of h(M) end the episode.
    fn settled(&self, termination: &TerminationConfig) -> bool {
        if self.entropy_changes.len() < 3 || self.steps < termination.min_steps {
            return false;
        }
        let each = self
            .entropy_changes
            .iter()
            .all(|d| *d < termination.tau_single);
        let sum = self.entropy_changes.iter().sum::<f32>() < termination.tau_sum;
        match termination.rule {
            TerminationRule::And => each && sum,
            TerminationRule::Or => each || sum,
        }
    }
}

/// The viewpoint environment over one scene at a time.
pub struct ViewEnv {
    setup: Setup,
    termination: TerminationConfig,
    encoder: Box<dyn MapEncoder>,
    episode: Option<Episode>,
    /// The events of the current episode, when recording (`record`).
    events: Option<Vec<EpisodeEvent>>,
}

/// What happened in an episode, in order, as a recording replays it.
#[derive(Clone, Debug)]
pub enum EpisodeEvent {
    /// A view was taken (3P's and the steps'): the tool-tip pose and the depth image that was integrated.
    View {
        /// Where the tool tip was.
        pose: ToolTipPose,
        /// What the camera saw, as integrated (noise and the arm's own pixels included).
        image: DepthImage,
    },
    /// The scene was replaced (after a push); the map was kept.
    SceneReplaced,
    /// The map's cells of an object were forgotten (after pushing it).
    Forgot {
        /// The object's label.
        label: u16,
    },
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
    /// An environment over the setup's world; its episodes end by the setup's termination rule.
    pub fn new(setup: &Setup) -> Self {
        Self {
            termination: setup.env().termination.clone(),
            setup: setup.clone(),
            encoder: Box::new(ZeroEncoder),
            episode: None,
            events: None,
        }
    }

    /// Starts (or stops) keeping every episode's events: the views with their images, and the scene changes.
    /// Off by default: a recording holds every image.
    pub fn record(&mut self, on: bool) {
        self.events = on.then(Vec::new);
    }

    /// The events of the episode so far (each `reset` starts a new list); empty when not recording.
    pub fn take_events(&mut self) -> Vec<EpisodeEvent> {
        self.events.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The same environment with another termination rule (an evaluation fixes the number of views).
    pub fn with_termination(mut self, termination: TerminationConfig) -> Result<Self, EnvError> {
        vpush_core::setting::check(
            "env.termination.max_steps",
            termination.max_steps,
            1,
            usize::MAX,
        )?;
        self.termination = termination;
        Ok(self)
    }

    /// The gym-style reset: samples and settles the scene of `seed`, maps it from 3P and returns the
    /// observation.
    pub fn reset_seed(&mut self, seed: u64) -> Result<[f32; OBSERVATION_LEN], EnvError> {
        let scene = self.setup.sample_scene(seed)?;
        self.reset(&scene, seed)
    }

    /// Replaces the map encoder (the VAE, once trained).
    pub fn set_encoder(&mut self, encoder: Box<dyn MapEncoder>) {
        self.encoder = encoder;
    }

    /// The world it runs in.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// The action space.
    pub fn action_space(&self) -> &ActionSpace {
        &self.setup.env().action_space
    }

    /// The termination rule in force.
    pub fn termination(&self) -> &TerminationConfig {
        &self.termination
    }

    /// Starts an episode on `scene`: maps it from the initial views and returns the observation. `seed` seeds
    /// the sensor noise of the episode.
    pub fn reset(&mut self, scene: &Scene, seed: u64) -> Result<[f32; OBSERVATION_LEN], EnvError> {
        let renderer = self.setup.renderer(scene)?;
        let arm = self.setup.arm(scene);
        // A recorded episode keeps a copy of each view's image; 3P itself draws every view into one.
        let mut taken = Vec::new();
        let recording = self.events.is_some();
        let run = run_three_p_with(&self.setup, &renderer, &arm, seed, |view| {
            if recording {
                taken.push(EpisodeEvent::View {
                    pose: view.view.pose,
                    image: view.image.clone(),
                });
            }
            Ok::<(), EnvError>(())
        })?;
        if let Some(events) = self.events.as_mut() {
            events.clear();
            events.extend(taken);
        }
        let map = run.map;
        let entropy_3p = map.entropy();
        let truth = TrueMap::of_scene(scene, self.setup.map())?;
        // As in the reference, the arm goes back home after 3P, and the episode starts there.
        self.episode = Some(Episode {
            scene: scene.clone(),
            truth,
            renderer,
            arm,
            joints: HOME_JOINTS,
            map,
            seed,
            steps: 0,
            pose: HOME_POSE,
            last_action: self.action_space().to_action(&HOME_POSE),
            last_ig: 0.0,
            last_motion_m: 0.0,
            last_collision: false,
            entropy_changes: VecDeque::with_capacity(3),
            entropy_3p,
            done: false,
            image: DepthImage::blank(1, 1, true)?,
        });
        self.observation()
    }

    /// The scene as it is now (after any pushes).
    pub fn scene(&self) -> Option<&Scene> {
        self.episode.as_ref().map(|e| &e.scene)
    }

    /// Replaces the episode's scene by `after` (the scene after a push): the renderer and the arm's obstacles
    /// become those of the new scene, and so does the truth; the map is kept as it is (what moved is seen
    /// again by later views).
    pub fn replace_scene(&mut self, after: Scene) -> Result<(), EnvError> {
        let renderer = self.setup.renderer(&after)?;
        let arm = self.setup.arm(&after);
        let truth = TrueMap::of_scene(&after, self.setup.map())?;
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("push before reset"))?;
        episode.renderer = renderer;
        episode.arm = arm;
        episode.scene = after;
        episode.truth = truth;
        if let Some(events) = self.events.as_mut() {
            events.push(EpisodeEvent::SceneReplaced);
        }
        Ok(())
    }

    /// Forgets the map's cells of object `label` (see `OccupancyHeightMap::forget_label`): after that
    /// object was pushed. Recorded as an event, so a replay forgets them too.
    pub fn forget_object(&mut self, label: u16) -> Result<usize, EnvError> {
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("no episode; call reset"))?;
        if let Some(events) = self.events.as_mut() {
            events.push(EpisodeEvent::Forgot { label });
        }
        Ok(episode.map.forget_label(label))
    }

    /// Lets `step` run again after the episode's viewpoint phase ended (the pipeline's views after a push):
    /// clears the end flag, the termination history and the step count; map, pose and arm stay.
    pub fn resume_viewing(&mut self) -> Result<(), EnvError> {
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("no episode; call reset"))?;
        episode.done = false;
        episode.steps = 0;
        episode.entropy_changes.clear();
        Ok(())
    }

    /// The current map.
    pub fn map(&self) -> Option<&OccupancyHeightMap> {
        self.episode.as_ref().map(|e| &e.map)
    }

    /// The true map of the scene as it is now.
    pub fn truth(&self) -> Option<&TrueMap> {
        self.episode.as_ref().map(|e| &e.truth)
    }

    /// The map scored against the truth of the scene as it is now (about 1 ms; on demand, so that training
    /// does not pay for it).
    pub fn accuracy(&self) -> Option<MapAccuracy> {
        self.episode
            .as_ref()
            .map(|e| map_accuracy(&e.map, &e.truth))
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

    /// What a clairvoyant planner may see of the episode: the renderer of the current scene, the arm among it
    /// and its joints.
    pub fn world(&self) -> Option<World<'_>> {
        self.episode.as_ref().map(|e| World {
            renderer: &e.renderer,
            arm: &e.arm,
            joints: e.joints,
        })
    }

    /// The arm among the current scene.
    pub fn arm(&self) -> Option<&ArmInScene> {
        self.episode.as_ref().map(|e| &e.arm)
    }

    /// Moves to a normalised action. NaN or out-of-range actions are errors and change nothing; a pose the
    /// wrist cannot take without hitting the scene is refused (collision flag, penalty, episode ends).
    pub fn step(&mut self, action: &[f32; 5]) -> Result<StepResult, EnvError> {
        let pose = self.action_space().to_pose(action)?;
        let views_3p = self.setup.views_3p().len();
        let episode = self
            .episode
            .as_mut()
            .ok_or(EnvError::State("step before reset"))?;
        if episode.done {
            return Err(EnvError::State("the episode has ended; call reset"));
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
        let collision = collision_with.is_some();
        let (ig, motion_m, unknown) = if collision {
            (0.0, 0.0, episode.map.unknown_cell_count())
        } else {
            let viewed = episode.view(&pose, frame_seed(episode.seed, views_3p + episode.steps))?;
            if let Some(events) = self.events.as_mut() {
                events.push(EpisodeEvent::View {
                    pose,
                    image: episode.image.clone(),
                });
            }
            viewed
        };
        episode.last_ig = ig;
        episode.last_motion_m = motion_m;
        episode.last_collision = collision;
        let reward = self.setup.env().reward.of_step(collision, motion_m, ig);
        let terminated = collision || episode.settled(&self.termination);
        let truncated = !terminated && episode.steps >= self.termination.max_steps;
        episode.done = terminated || truncated;
        let info = StepInfo {
            entropy: episode.map.entropy_of(unknown),
            coverage: episode.map.coverage_of(unknown),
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

    /// The observation ([`Observation`] gives the layout), every value in [-1, 1].
    pub fn observation(&self) -> Result<[f32; OBSERVATION_LEN], EnvError> {
        let episode = self
            .episode
            .as_ref()
            .ok_or(EnvError::State("no episode; call reset"))?;
        let space = self.action_space();
        let mut obs = [0.0f32; OBSERVATION_LEN];
        self.encoder
            .encode(&episode.map, &mut obs[Observation::LATENT]);
        obs[Observation::LAST_ACTION].copy_from_slice(&episode.last_action);
        obs[Observation::IG] = 2.0 * episode.last_ig.clamp(0.0, 1.0) - 1.0;
        obs[Observation::MOTION_COST] =
            2.0 * (episode.last_motion_m / motion_scale(space)).clamp(0.0, 1.0) - 1.0;
        obs[Observation::COLLISION] = if episode.last_collision { 1.0 } else { -1.0 };
        let config = episode.map.config();
        let [x, y] = episode.map.unknown_target_m();
        let norm = |v: f32, r: [f32; 2]| (2.0 * (v - r[0]) / (r[1] - r[0]) - 1.0).clamp(-1.0, 1.0);
        // The reference fixes the target's z at 0.97 m, normalised to the action space's z range.
        let target = [
            norm(x, config.evaluation_x_m),
            norm(y, config.evaluation_y_m),
            norm(0.97, space.z_m),
        ];
        obs[Observation::TARGET].copy_from_slice(&target);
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
