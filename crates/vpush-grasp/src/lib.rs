//! # vpush-grasp: object reasoning and grasping from the map
//!
//! What the map is worth to a robot that must pick something up: the objects in it ([`find_objects`]: clusters
//! of the label layer, or of the occupied cells by connectivity for a map without labels, each with its
//! centre, footprint, height, oriented box and observed share), a grasp of one ([`plan_grasp`]: the paper's
//! rule, the cluster centre 10 cm above the board approached from the front; or the box rule, across the
//! object's narrow side at a height from its observed top), and the grasp checked with the UR5
//! ([`check_grasp`]: inverse kinematics, the approach free of the shelf and the other objects, the fingers'
//! opening against the object's width), and simulated in rapier ([`simulate_grasp`]: the finger pads close
//! with a limited squeeze, lift and hold; success is the object risen and upright).

#![warn(missing_docs)]

mod error;
mod grasp;
mod objects;
mod simulate;

pub use error::GraspError;
pub use grasp::{
    check_grasp, plan_grasp, GraspCheck, GraspConfig, GraspPlan, GraspRule, GRASP_BELOW_TOP_M,
};
pub use objects::{find_objects, MapObject, ObjectSource, OrientedBox, WIDTH_DIRECTIONS};
pub use simulate::{simulate_grasp, GraspOutcome, GraspSimConfig};
