//! # vpush-arm: the UR5 that carries the camera
//!
//! Forward and analytic inverse kinematics ([`Ur5`]), the tool tip 16 cm past tool0, a collision model of the
//! links, gripper and camera housing against the scene ([`ArmCollisionModel`]), checked at a configuration and
//! along joint-space paths, and motion planning ([`plan_motion`]: a straight move when free, else RRT-Connect
//! with shortcutting). The reference code teleports joints after an unchecked IK; here a camera pose is a
//! viewpoint only if the arm reaches it without hitting the shelf or the objects.

#![warn(missing_docs)]

mod collision;
mod error;
mod kinematics;
mod motion;

pub use collision::{link_capsules, urdf_joint_origins, ArmCollisionModel, Obstacle, ToolBox};
pub use error::ArmError;
pub use kinematics::{
    wrap_angle, Joints, Ur5, HOME_JOINTS, TOOL_TIP_OFFSET_M, UR5_A, UR5_ALPHA, UR5_D,
};
pub use motion::{plan_motion, JointPath, MotionConfig};
