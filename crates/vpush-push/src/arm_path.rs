//! The arm's side of a push: the gripper poses a push needs (behind the start, pointing along the push, just
//! above the board; and at the end of the push), whether the UR5 can take them without hitting the shelf or
//! another object, and the collision-free motion to the start.
//!
//! The pusher the physics drives is the closed fingers; this module makes sure an arm could hold them there. A
//! proposal the arm cannot execute is dropped before any scorer sees it, so random and learned scorers choose
//! from the same executable pushes.

use crate::PushConfig;
use serde::{Deserialize, Serialize};
use vpush_arm::Joints;
use vpush_env::{ArmInScene, MoveOutcome};
use vpush_sim::ToolTipPose;

use crate::pusher::tool_pose_along;
use crate::{PushError, PushProposal};

/// How the gripper is held during a push.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushArmConfig {
    /// Check every proposal against the arm (off: the pusher alone, as before the arm existed).
    pub enabled: bool,
    /// Height of the tool tip above the board, metres.
    pub tip_height_m: f32,
    /// Downward tilt of the gripper, degrees: the wrist and camera stay clear of the board while the finger
    /// tips push low.
    pub pitch_deg: f32,
}

impl Default for PushArmConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            tip_height_m: 0.03,
            pitch_deg: 10.0,
        }
    }
}

/// The gripper poses of a push: where the approach ends (behind the start) and where the push ends.
pub fn push_tool_poses(
    proposal: &PushProposal,
    push: &PushConfig,
    arm: &PushArmConfig,
    board_top_z_m: f32,
) -> [ToolTipPose; 2] {
    let command = proposal.command();
    let at = |along_m: f32| tool_pose_along(&command, along_m, arm, board_top_z_m);
    [at(-push.approach_m), at(proposal.length_m)]
}

/// Whether the arm can execute a push from `current`: both poses within reach, and the approach pose free of
/// the shelf and every object (at the end the pushed object has moved, so only reach is checked there).
pub fn arm_can_push(
    arm_in_scene: &ArmInScene,
    current: &Joints,
    proposal: &PushProposal,
    push: &PushConfig,
    arm: &PushArmConfig,
    board_top_z_m: f32,
) -> Result<bool, PushError> {
    let [approach, end] = push_tool_poses(proposal, push, arm, board_top_z_m);
    let Some(q_approach) = arm_in_scene.solve(&approach, current)? else {
        return Ok(false);
    };
    if arm_in_scene.model().check(&q_approach).is_some() {
        return Ok(false);
    }
    Ok(arm_in_scene.solve(&end, &q_approach)?.is_some())
}

/// The proposals the arm can execute from `current`, in their order.
pub fn executable_pushes(
    arm_in_scene: &ArmInScene,
    current: &Joints,
    proposals: Vec<PushProposal>,
    push: &PushConfig,
    arm: &PushArmConfig,
    board_top_z_m: f32,
) -> Result<Vec<PushProposal>, PushError> {
    if !arm.enabled {
        return Ok(proposals);
    }
    let mut out = Vec::with_capacity(proposals.len());
    for p in proposals {
        if arm_can_push(arm_in_scene, current, &p, push, arm, board_top_z_m)? {
            out.push(p);
        }
    }
    Ok(out)
}

/// Plans the arm's motion from `current` to the push's approach pose (the push itself is a straight line
/// of the tool tip from there).
pub fn plan_push_approach(
    arm_in_scene: &ArmInScene,
    current: &Joints,
    proposal: &PushProposal,
    push: &PushConfig,
    arm: &PushArmConfig,
    board_top_z_m: f32,
    seed: u64,
) -> Result<MoveOutcome, PushError> {
    let [approach, _] = push_tool_poses(proposal, push, arm, board_top_z_m);
    Ok(arm_in_scene.move_to(current, &approach, seed)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gripper_points_along_the_push() {
        for k in 0..8 {
            let angle = std::f32::consts::TAU * k as f32 / 8.0;
            let proposal = PushProposal {
                start_m: [0.0, 0.9],
                start_cell: [0, 0],
                direction_rad: angle,
                length_m: 0.05,
                object_label: 3,
            };
            let [approach, end] = push_tool_poses(
                &proposal,
                &PushConfig::default(),
                &PushArmConfig::default(),
                0.915,
            );
            // The tool's approach axis (its z) points along the push, up to the tilt.
            let forward = approach.rotation() * glam::Vec3::Z;
            let flat = glam::Vec2::new(forward.x, forward.y).normalize();
            assert!((flat.x - angle.cos()).abs() < 1e-5 && (flat.y - angle.sin()).abs() < 1e-5);
            assert!(forward.z < 0.0, "tilted down");
            let travel = glam::Vec2::new(end.x_m - approach.x_m, end.y_m - approach.y_m);
            assert!((travel.length() - 0.08).abs() < 1e-5);
        }
    }
}
