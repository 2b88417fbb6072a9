//! Measuring a push without committing to it: simulate it on a copy of the scene, look again from the views
//! the episode already took, and record what it uncovered and what it disturbed. These raw measurements are
//! the self-supervised training data of the push scorer; [`LabelRule`] turns them into labels, so the rule can
//! change without simulating again.
//!
//! Uncovering is measured against a *baseline*: the same views taken again of the unpushed scene, so what the
//! second look alone reveals (the arm was masked in the first look, sensor noise) is not credited to the push.

use serde::{Deserialize, Serialize};
use vpush_arm::{Joints, HOME_JOINTS};
use vpush_core::setting::check;
use vpush_env::{frame_seed, scan_view, EnvError, ViewEnv};
use vpush_map::OccupancyHeightMap;
use vpush_sim::{CameraConfig, PhysicsConfig, Renderer, Scene, ToolTipPose};
use vpush_views::{GainConfig, ViewpointPlanner};

use crate::{
    episode_poses, execute_push, propose_pushes, push_map, run_first_views, PipelineConfig,
    PushError, PushMap, PushMapConfig, PushOutcome, PushProposal, Pusher,
};

/// What one simulated push did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushMeasurement {
    /// Seed of the scene.
    pub seed: u64,
    /// Index of the proposal among the scene's proposals.
    pub index: usize,
    /// The push.
    pub proposal: PushProposal,
    /// h(M) after the views were taken again of the unpushed scene (the baseline).
    pub entropy_before: f32,
    /// h(M) after the same views were taken of the pushed scene.
    pub entropy_after: f32,
    /// Sum over objects of the distance each centre moved, metres.
    pub total_displacement_m: f32,
    /// The largest distance one centre moved, metres.
    pub max_displacement_m: f32,
    /// Objects whose centre moved more than the pusher's threshold.
    pub moved: usize,
    /// Objects that dropped (tilted past the limit or left the board).
    pub dropped: usize,
    /// The pusher could not stand at the start (it overlapped an object): nothing happened.
    pub blocked: bool,
    /// The pusher stopped short of the full length at its force-limit stand-in.
    #[serde(default)]
    pub stalled: bool,
    /// Deepest interpenetration of two objects after the push, metres (physics sanity).
    pub deepest_overlap_m: f32,
    /// Lowest point of any object below the board top after the push, metres (physics sanity).
    pub below_board_m: f32,
}

impl PushMeasurement {
    /// How much the push reduced h(M) (fraction of the evaluation region; negative when it hid space).
    pub fn entropy_gain(&self) -> f32 {
        self.entropy_before - self.entropy_after
    }
}

/// What a set of simulated pushes says about the physics: no object may end inside another or the board.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PushSanity {
    /// Pushes executed.
    pub executed_pushes: usize,
    /// Pushes that could not start (the pusher would overlap an object).
    pub blocked_pushes: usize,
    /// Pushes the pusher stopped short at its penetration limit.
    pub stalled_pushes: usize,
    /// Pushes that dropped an object.
    pub pushes_with_drop: usize,
    /// Deepest interpenetration of two objects after any push, metres.
    pub max_overlap_m: f32,
    /// Deepest point of any object below the board top after any push that dropped nothing, metres (a
    /// dropped object may fall off the board).
    pub max_below_board_m: f32,
}

impl PushSanity {
    /// Counts one push in.
    pub fn add(&mut self, outcome: &PushOutcome) {
        self.add_parts(
            outcome.blocked,
            outcome.stalled,
            !outcome.dropped.is_empty(),
            outcome.deepest_overlap_m,
            outcome.below_board_m,
        );
    }

    /// Counts one measured push in.
    pub fn add_measurement(&mut self, m: &PushMeasurement) {
        self.add_parts(
            m.blocked,
            m.stalled,
            m.dropped > 0,
            m.deepest_overlap_m,
            m.below_board_m,
        );
    }

    fn add_parts(&mut self, blocked: bool, stalled: bool, dropped: bool, overlap: f32, below: f32) {
        if blocked {
            self.blocked_pushes += 1;
            return;
        }
        self.executed_pushes += 1;
        self.stalled_pushes += usize::from(stalled);
        self.pushes_with_drop += usize::from(dropped);
        self.max_overlap_m = self.max_overlap_m.max(overlap);
        if !dropped {
            self.max_below_board_m = self.max_below_board_m.max(below);
        }
    }
}

/// When a measured push counts as a good one: it uncovers enough, disturbs little, drops nothing. The paper's
/// experts judged the same three things by eye (sec. III-D).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabelRule {
    /// The push must reduce h(M) by at least this (fraction of the evaluation region).
    pub min_entropy_gain: f32,
    /// Summed displacement of all object centres at most this, metres.
    pub max_total_displacement_m: f32,
    /// At most this many objects may move.
    pub max_moved: usize,
}

impl Default for LabelRule {
    fn default() -> Self {
        // At least twice the pipeline's tau_push uncovered, and one object moved about the push length. On the
        // 200 scenes of seeds 0..200 a perfect scorer by this rule uncovers 1.7 x what a random choice does per
        // push, for 1.1 x its displacement; 10 % of the proposals qualify.
        Self {
            min_entropy_gain: 0.02,
            max_total_displacement_m: 0.06,
            max_moved: 1,
        }
    }
}

impl LabelRule {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), PushError> {
        check(
            "push.label.min_entropy_gain",
            self.min_entropy_gain,
            -1.0,
            1.0,
        )?;
        check(
            "push.label.max_total_displacement_m",
            self.max_total_displacement_m,
            0.0,
            100.0,
        )?;
        check("push.label.max_moved", self.max_moved, 0, 1000)?;
        Ok(())
    }

    /// 1 for a good push, 0 otherwise. A blocked push or one that drops anything is never good.
    pub fn label(&self, m: &PushMeasurement) -> bool {
        !m.blocked
            && m.dropped == 0
            && m.entropy_gain() >= self.min_entropy_gain
            && m.total_displacement_m <= self.max_total_displacement_m
            && m.moved <= self.max_moved
    }
}

/// What a measured push is worth, as one number: the h(M) it uncovered less what it disturbed. The explicit
/// trade-off the utility-trained scorer learns to predict (`[push.utility]`): a push that uncovers 1 % of the
/// region is worth as much as `0.01 / displacement_weight_per_m` metres of summed displacement, and a drop
/// costs `drop_weight` (fractions of the region). A blocked push is worth nothing: nothing happens.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushUtility {
    /// h(M) given up per metre of summed object displacement.
    pub displacement_weight_per_m: f32,
    /// h(M) given up for a push that drops an object.
    pub drop_weight: f32,
}

impl Default for PushUtility {
    /// On the 400 label scenes of seeds 0..400 (training seeds only), the clairvoyant choice by this utility
    /// uncovers 1.90 x what a random choice does per push for 0.78 x its displacement (0.2 per metre:
    /// 2.47 x for 1.36 x; 1.0: 0.67 x for 0.21 x), and never drops (`push_data_stats` example).
    fn default() -> Self {
        Self {
            displacement_weight_per_m: 0.5,
            drop_weight: 0.1,
        }
    }
}

impl PushUtility {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), PushError> {
        check(
            "push.utility.displacement_weight_per_m",
            self.displacement_weight_per_m,
            0.0,
            100.0,
        )?;
        check("push.utility.drop_weight", self.drop_weight, 0.0, 100.0)?;
        Ok(())
    }

    /// The worth of a measured push (fraction of the evaluation region).
    pub fn of(&self, m: &PushMeasurement) -> f32 {
        if m.blocked {
            return 0.0;
        }
        let dropped = if m.dropped > 0 { self.drop_weight } else { 0.0 };
        m.entropy_gain() - self.displacement_weight_per_m * m.total_displacement_m - dropped
    }
}

/// One measured push and the push map of its proposal: a training example of the push scorer.
#[derive(Clone, Debug, PartialEq)]
pub struct PushSample {
    /// What the push did.
    pub measurement: PushMeasurement,
    /// The push map, as stored.
    pub push_map: PushMap,
}

/// The scene and map a set of pushes is measured on, with the views to look again from.
pub struct PushTrial<'a> {
    /// The scene before any push.
    pub scene: &'a Scene,
    /// The map after viewpoint planning.
    pub map: &'a OccupancyHeightMap,
    /// The views to take again after each push (the episode's: 3P and the planner's).
    pub views: &'a [ToolTipPose],
    /// The camera.
    pub camera: &'a CameraConfig,
    /// Seeds the sensor noise of the second look (the same for the baseline and every push).
    pub seed: u64,
    baseline_entropy: f32,
}

/// Noise seeds of the second look start here, apart from the episode's own views.
const SECOND_LOOK_FRAME: usize = 1 << 16;

fn look_again(
    scene: &Scene,
    map: &OccupancyHeightMap,
    views: &[ToolTipPose],
    camera: &CameraConfig,
    seed: u64,
) -> Result<f32, PushError> {
    let renderer = Renderer::new(scene, camera).map_err(EnvError::from)?;
    let mut map = map.clone();
    for (i, pose) in views.iter().enumerate() {
        scan_view(
            &renderer,
            &mut map,
            pose,
            frame_seed(seed, SECOND_LOOK_FRAME + i),
        )?;
    }
    Ok(map.entropy())
}

impl<'a> PushTrial<'a> {
    /// Prepares the trial: takes the baseline second look of the unpushed scene.
    pub fn new(
        scene: &'a Scene,
        map: &'a OccupancyHeightMap,
        views: &'a [ToolTipPose],
        camera: &'a CameraConfig,
        seed: u64,
    ) -> Result<Self, PushError> {
        let baseline_entropy = look_again(scene, map, views, camera, seed)?;
        Ok(Self {
            scene,
            map,
            views,
            camera,
            seed,
            baseline_entropy,
        })
    }

    /// h(M) of the baseline second look.
    pub fn baseline_entropy(&self) -> f32 {
        self.baseline_entropy
    }

    /// Simulates `proposal` on a copy of the scene and measures it. Nothing of the trial changes.
    pub fn measure(
        &self,
        index: usize,
        proposal: &PushProposal,
        pusher: &Pusher,
        physics: &PhysicsConfig,
        from_joints: &Joints,
    ) -> Result<PushMeasurement, PushError> {
        let (after, outcome) = execute_push(
            self.scene,
            &proposal.command(),
            pusher,
            physics,
            from_joints,
        )?;
        let entropy_after = if outcome.blocked {
            self.baseline_entropy
        } else {
            look_again(&after, self.map, self.views, self.camera, self.seed)?
        };
        Ok(PushMeasurement {
            seed: self.seed,
            index,
            proposal: *proposal,
            entropy_before: self.baseline_entropy,
            entropy_after,
            total_displacement_m: outcome.total_displacement_m,
            max_displacement_m: outcome.displacement_m.iter().copied().fold(0.0, f32::max),
            moved: outcome.moved.len(),
            dropped: outcome.dropped.len(),
            blocked: outcome.blocked,
            stalled: outcome.stalled,
            deepest_overlap_m: outcome.deepest_overlap_m,
            below_board_m: outcome.below_board_m,
        })
    }
}

/// Measures every proposal on `scene` (episode seed `seed`) after the first viewpoint phase of the pipeline: the data
/// `vpush dataset pushes` stores. Each push is simulated on its own copy of the scene, in proposal order, so the
/// result depends only on the seed and the configuration.
pub fn measure_scene_pushes(
    env: &mut ViewEnv,
    scene: &Scene,
    seed: u64,
    planner: &mut dyn ViewpointPlanner,
    config: &PipelineConfig,
    gain: &GainConfig,
    push_map_config: &PushMapConfig,
) -> Result<Vec<PushSample>, PushError> {
    let physics = env.setup().physics().clone();
    let (views, _) = run_first_views(env, scene, seed, planner, config, gain)?;
    let from_joints = env.joints().unwrap_or(HOME_JOINTS);
    let (scene, map) = match (env.scene(), env.map()) {
        (Some(scene), Some(map)) => (scene, map),
        _ => return Err(EnvError::State("no scene or map after reset").into()),
    };
    let setup = env.setup();
    let poses = episode_poses(setup, &views);
    let proposals = propose_pushes(map, &config.proposals, config.push.approach_m)?;
    let trial = PushTrial::new(scene, map, &poses, setup.camera(), seed)?;
    let pusher = Pusher::new(&config.push, &config.arm, setup.camera())?;
    proposals
        .iter()
        .enumerate()
        .map(|(index, proposal)| {
            Ok(PushSample {
                measurement: trial.measure(index, proposal, &pusher, &physics, &from_joints)?,
                push_map: push_map(map, proposal, push_map_config)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measured(gain: f32, displacement: f32, moved: usize, dropped: usize) -> PushMeasurement {
        PushMeasurement {
            seed: 0,
            index: 0,
            proposal: PushProposal {
                start_m: [0.0, 0.9],
                start_cell: [0, 0],
                direction_rad: 0.0,
                length_m: 0.05,
                object_label: 3,
            },
            entropy_before: 0.5,
            entropy_after: 0.5 - gain,
            total_displacement_m: displacement,
            max_displacement_m: displacement,
            moved,
            dropped,
            blocked: false,
            stalled: false,
            deepest_overlap_m: 0.0,
            below_board_m: 0.0,
        }
    }

    #[test]
    fn the_label_rule_wants_gain_little_disturbance_and_no_drop() {
        let rule = LabelRule::default();
        assert!(rule.label(&measured(0.03, 0.05, 1, 0)));
        // Each condition alone makes it a bad push.
        assert!(!rule.label(&measured(0.005, 0.05, 1, 0)), "too little gain");
        assert!(!rule.label(&measured(0.03, 0.2, 1, 0)), "moved too far");
        assert!(!rule.label(&measured(0.03, 0.05, 3, 0)), "moved too many");
        assert!(!rule.label(&measured(0.05, 0.05, 1, 1)), "dropped one");
        let mut blocked = measured(0.03, 0.0, 0, 0);
        blocked.blocked = true;
        assert!(!rule.label(&blocked));
        // The threshold is inclusive and the rule is only a function of the measurement.
        let strict = LabelRule {
            min_entropy_gain: 0.25,
            ..LabelRule::default()
        };
        assert!(!strict.label(&measured(0.125, 0.05, 1, 0)));
        assert!(strict.label(&measured(0.25, 0.05, 1, 0)));
        assert!(LabelRule {
            max_total_displacement_m: f32::NAN,
            ..LabelRule::default()
        }
        .validate()
        .is_err());
    }
}
