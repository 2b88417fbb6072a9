//! Grasps of a map object and their check with the UR5.
//!
//! The tool-tip frame's conventions are the wrist camera's: yaw 0 and pitch 0 point the gripper along +y, into
//! the shelf, with the fingers closing along x; a yaw of theta points it along (-sin theta, cos theta).

use serde::{Deserialize, Serialize};
use vpush_arm::Joints;
use vpush_core::setting::check;
use vpush_env::ArmInScene;
use vpush_sim::ToolTipPose;

use crate::{GraspError, MapObject};

/// How the grasp is placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspRule {
    /// The paper's: the cluster's centre, `paper_height_m` above the board, approached horizontally from the
    /// front.
    Paper,
    /// From the oriented box: the fingers close across the object's narrow side (the approach along its long
    /// side, from the front, within `max_yaw_deg`; else across the long side when it fits the opening, else
    /// from the front), at a height below the observed top.
    Box,
}

/// The gripper and the grasp's geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraspConfig {
    /// The paper's grasp height above the board, metres.
    pub paper_height_m: f32,
    /// The fingers' largest opening, metres (the Robotiq 2F-85: 85 mm).
    pub max_opening_m: f32,
    /// How far the finger tips pass the grasp point, metres: the pads' centre lies behind the tips.
    pub pad_depth_m: f32,
    /// The approach starts this far back from the grasp, metres.
    pub pre_grasp_m: f32,
    /// The lift after closing, metres.
    pub lift_m: f32,
    /// Box rule: the grasp is this far below the observed top, metres ...
    pub top_margin_m: f32,
    /// ... but at least this high above the board, metres.
    pub min_height_m: f32,
    /// Box rule: the largest turn of the approach from straight into the shelf, degrees.
    pub max_yaw_deg: f32,
    /// The grasp in physics.
    pub sim: crate::GraspSimConfig,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            paper_height_m: 0.10,
            max_opening_m: 0.085,
            pad_depth_m: 0.02,
            pre_grasp_m: 0.10,
            lift_m: 0.05,
            top_margin_m: 0.03,
            min_height_m: 0.02,
            max_yaw_deg: 45.0,
            sim: crate::GraspSimConfig::default(),
        }
    }
}

impl GraspConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), GraspError> {
        check("grasp.paper_height_m", self.paper_height_m, 0.0, 0.5)?;
        check("grasp.max_opening_m", self.max_opening_m, 0.001, 0.5)?;
        check("grasp.pad_depth_m", self.pad_depth_m, 0.0, 0.2)?;
        check("grasp.pre_grasp_m", self.pre_grasp_m, 0.0, 0.5)?;
        check("grasp.lift_m", self.lift_m, 0.0, 0.5)?;
        check("grasp.top_margin_m", self.top_margin_m, 0.0, 0.5)?;
        check("grasp.min_height_m", self.min_height_m, 0.0, 0.5)?;
        check("grasp.max_yaw_deg", self.max_yaw_deg, 0.0, 90.0)?;
        self.sim.validate()
    }
}

/// A planned grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspPlan {
    /// The rule that placed it.
    pub rule: GraspRule,
    /// Where the finger pads close, world, metres.
    pub point_m: [f32; 3],
    /// The approach's turn from straight into the shelf, degrees.
    pub yaw_deg: f32,
    /// The object's width across the fingers, metres (the cluster's extent along the closing direction).
    pub width_m: f32,
    /// The object's observed top, world z, metres: the pads must close below it.
    pub object_top_z_m: f32,
    /// The tool tip at the grasp.
    pub grasp: ToolTipPose,
    /// The tool tip where the approach starts.
    pub pre_grasp: ToolTipPose,
    /// The tool tip after the lift.
    pub lift: ToolTipPose,
}

/// The approach yaw (degrees) that points the gripper along `direction_rad` from world +x, turned to come from
/// the front.
fn yaw_towards(direction_rad: f32) -> f32 {
    let (x, y) = (direction_rad.cos(), direction_rad.sin());
    let (x, y) = if y < 0.0 { (-x, -y) } else { (x, y) };
    (-x).atan2(y).to_degrees()
}

/// A grasp of `object` by `rule` on a board whose top is at `board_top_z_m`.
pub fn plan_grasp(
    object: &MapObject,
    rule: GraspRule,
    config: &GraspConfig,
    board_top_z_m: f32,
) -> GraspPlan {
    let (centre, yaw_deg, width_m, height) = match rule {
        GraspRule::Paper => (
            object.centre_m,
            0.0,
            object.width_across(0.0),
            config.paper_height_m,
        ),
        GraspRule::Box => {
            let major = object.obb.major_axis_rad;
            let along_long = yaw_towards(major);
            let along_short = yaw_towards(major + std::f32::consts::FRAC_PI_2);
            let across_short = object.width_across(major + std::f32::consts::FRAC_PI_2);
            let across_long = object.width_across(major);
            let (yaw, width) = if along_long.abs() <= config.max_yaw_deg {
                (along_long, across_short)
            } else if along_short.abs() <= config.max_yaw_deg && across_long <= config.max_opening_m
            {
                (along_short, across_long)
            } else {
                (0.0, object.width_across(0.0))
            };
            let height = (object.height_m - config.top_margin_m).max(config.min_height_m);
            (object.obb.centre_m, yaw, width, height)
        }
    };
    let theta = yaw_deg.to_radians();
    let forward = [-theta.sin(), theta.cos()];
    let z = board_top_z_m + height;
    let tip = |back_m: f32, up_m: f32| ToolTipPose {
        x_m: centre[0] + forward[0] * (config.pad_depth_m - back_m),
        y_m: centre[1] + forward[1] * (config.pad_depth_m - back_m),
        z_m: z + up_m,
        yaw_deg,
        pitch_deg: 0.0,
    };
    GraspPlan {
        rule,
        point_m: [centre[0], centre[1], z],
        yaw_deg,
        width_m,
        object_top_z_m: board_top_z_m + object.height_m,
        grasp: tip(0.0, 0.0),
        pre_grasp: tip(config.pre_grasp_m, 0.0),
        lift: tip(0.0, config.lift_m),
    }
}

/// How far below the object's observed top the pads must close, metres.
pub const GRASP_BELOW_TOP_M: f32 = 0.01;

/// What the UR5 makes of a grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspCheck {
    /// The object fits between the open fingers.
    pub fits_opening: bool,
    /// The pads close at least `GRASP_BELOW_TOP_M` below the object's observed top (a grasp above it holds
    /// nothing: the paper's 10 cm misses every object lower than that).
    pub below_top: bool,
    /// Inverse kinematics has solutions within the limits for the approach, the grasp and the lift.
    pub reachable: bool,
    /// The approach pose, the straight approach to the grasp and the lift are free of the shelf and the other
    /// objects.
    pub approach_free: bool,
    /// What the arm would hit, or why it cannot get there.
    pub blocked_by: Option<String>,
    /// All four: the grasp can be executed.
    pub feasible: bool,
}

/// Checks a grasp with the arm among the scene without the target (`arm`: the fingers close around the target,
/// so it is not an obstacle), from `current`.
pub fn check_grasp(
    arm: &ArmInScene,
    plan: &GraspPlan,
    config: &GraspConfig,
    current: &Joints,
) -> Result<GraspCheck, GraspError> {
    let fits_opening = plan.width_m <= config.max_opening_m;
    let mut blocked_by = (!fits_opening).then(|| {
        format!(
            "the object is {:.1} mm wide across the fingers, more than their {:.0} mm opening",
            1e3 * plan.width_m,
            1e3 * config.max_opening_m
        )
    });
    let below_top = plan.point_m[2] <= plan.object_top_z_m - GRASP_BELOW_TOP_M;
    if !below_top && blocked_by.is_none() {
        blocked_by = Some(format!(
            "the grasp at z {:.3} m is not {:.0} mm below the object's observed top at z {:.3} m",
            plan.point_m[2],
            1e3 * GRASP_BELOW_TOP_M,
            plan.object_top_z_m
        ));
    }
    // Each pose solved from the one before, as the arm moves through them; the first unsolvable one ends it.
    let mut solved = Vec::with_capacity(3);
    for pose in [&plan.pre_grasp, &plan.grasp, &plan.lift] {
        match arm.solve(pose, solved.last().unwrap_or(current))? {
            Some(q) => solved.push(q),
            None => break,
        }
    }
    let reachable = solved.len() == 3;
    if !reachable && blocked_by.is_none() {
        blocked_by = Some("no joint solution within the limits".into());
    }
    let mut approach_free = reachable;
    if reachable {
        let model = arm.model();
        let hit = model
            .check(&solved[0])
            .or_else(|| {
                model
                    .check_path(&solved[0], &solved[1])
                    .map(|(_, what)| what)
            })
            .or_else(|| {
                model
                    .check_path(&solved[1], &solved[2])
                    .map(|(_, what)| what)
            });
        if let Some(what) = hit {
            approach_free = false;
            blocked_by.get_or_insert(what);
        }
    }
    Ok(GraspCheck {
        fits_opening,
        below_top,
        reachable,
        approach_free,
        blocked_by,
        feasible: fits_opening && below_top && reachable && approach_free,
    })
}
