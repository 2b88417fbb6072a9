//! The arm's collision model: capsules along the links (between the URDF joint origins), boxes for the gripper
//! and the camera housing in the tool-tip frame, checked against static obstacles with parry3d.

use glam::{DAffine3, DVec3, Quat, Vec3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::shape::{Capsule, Cuboid, Shape, SharedShape};

use crate::{Joints, Ur5};

/// An obstacle: a parry shape at a world pose.
#[derive(Clone)]
pub struct Obstacle {
    /// Its shape.
    pub shape: SharedShape,
    /// Its world pose.
    pub pose: Pose,
    /// A name for messages ("board", "object 3 (chips_can)").
    pub name: String,
}

/// A box rigidly attached to the tool tip (gripper parts, camera housing).
#[derive(Clone, Debug, PartialEq)]
pub struct ToolBox {
    /// A name for messages.
    pub name: String,
    /// Centre in the tool-tip frame, metres.
    pub centre_m: Vec3,
    /// Full side lengths along the tool-tip axes, metres.
    pub size_m: Vec3,
}

/// Link radii of the capsules, metres, from the UR5's link diameters.
const LINK_RADII: [f32; 7] = [0.06, 0.06, 0.054, 0.045, 0.04, 0.04, 0.04];
/// Link names for messages.
const LINK_NAMES: [&str; 7] = [
    "base",
    "shoulder",
    "upper arm",
    "forearm",
    "wrist 1",
    "wrist 2",
    "wrist 3",
];

/// World positions of the reference URDF's joint origins: base, shoulder pan, shoulder lift, elbow, wrist 1,
/// wrist 2, wrist 3 and tool0. The DH frames lie on the joint axes; the physical links are offset from them
/// (the shoulder by 13.6 cm), so the capsules follow the URDF.
pub fn urdf_joint_origins(arm: &Ur5, q: &Joints) -> [DVec3; 8] {
    use std::f64::consts::FRAC_PI_2;
    let base = arm.world_from_base * DAffine3::from_rotation_z(std::f64::consts::PI);
    let mut t = base;
    let mut out = [DVec3::ZERO; 8];
    out[0] = t.translation;
    t = t
        * DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.089159))
        * DAffine3::from_rotation_z(q[0]);
    out[1] = t.translation;
    t = t
        * DAffine3::from_translation(DVec3::new(0.0, 0.13585, 0.0))
        * DAffine3::from_rotation_y(FRAC_PI_2)
        * DAffine3::from_rotation_y(q[1]);
    out[2] = t.translation;
    t = t
        * DAffine3::from_translation(DVec3::new(0.0, -0.1197, 0.425))
        * DAffine3::from_rotation_y(q[2]);
    out[3] = t.translation;
    t = t
        * DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.39225))
        * DAffine3::from_rotation_y(FRAC_PI_2)
        * DAffine3::from_rotation_y(q[3]);
    out[4] = t.translation;
    t = t
        * DAffine3::from_translation(DVec3::new(0.0, 0.093, 0.0))
        * DAffine3::from_rotation_z(q[4]);
    out[5] = t.translation;
    t = t
        * DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.09465))
        * DAffine3::from_rotation_y(q[5]);
    out[6] = t.translation;
    t *= DAffine3::from_translation(DVec3::new(0.0, 0.0823, 0.0));
    out[7] = t.translation;
    out
}

/// The link capsules of a configuration: (one end, other end, radius), world frame, base link first.
pub fn link_capsules(arm: &Ur5, q: &Joints) -> Vec<(DVec3, DVec3, f64)> {
    let origins = urdf_joint_origins(arm, q);
    (0..7)
        .map(|k| (origins[k], origins[k + 1], f64::from(LINK_RADII[k])))
        .collect()
}

/// The arm against a fixed set of obstacles.
pub struct ArmCollisionModel {
    arm: Ur5,
    obstacles: Vec<(Obstacle, Aabb)>,
    tool_boxes: Vec<(Cuboid, Vec3, String)>,
}

fn to_f32(v: DVec3) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

impl ArmCollisionModel {
    /// A model of `arm` with boxes at its tool tip, among `obstacles`.
    pub fn new(arm: Ur5, obstacles: Vec<Obstacle>, tool_boxes: &[ToolBox]) -> Self {
        let obstacles = obstacles.into_iter().map(|o| {
            let aabb = o.shape.compute_aabb(&o.pose);
            (o, aabb)
        });
        let tool_boxes = tool_boxes
            .iter()
            .map(|b| (Cuboid::new(0.5 * b.size_m), b.centre_m, b.name.clone()))
            .collect();
        Self {
            arm,
            obstacles: obstacles.collect(),
            tool_boxes,
        }
    }

    /// The arm.
    pub fn arm(&self) -> &Ur5 {
        &self.arm
    }

    fn first_hit(&self, shape: &dyn Shape, pose: &Pose, name: &str) -> Option<String> {
        let aabb = shape.compute_aabb(pose);
        for (o, o_aabb) in &self.obstacles {
            if !aabb.intersects(o_aabb) {
                continue;
            }
            if parry3d::query::intersection_test(pose, shape, &o.pose, o.shape.as_ref())
                .is_ok_and(|r| r.intersecting)
            {
                return Some(format!("{name} hits {}", o.name));
            }
        }
        None
    }

    /// What the arm hits in configuration `q`, if anything ("forearm hits board").
    pub fn check(&self, q: &Joints) -> Option<String> {
        let origins = urdf_joint_origins(&self.arm, q);
        for (k, (&r, name)) in LINK_RADII.iter().zip(LINK_NAMES).enumerate() {
            let (a, b) = (to_f32(origins[k]), to_f32(origins[k + 1]));
            // The base link stands on the table, below the board; it is not checked against the board.
            if k == 0 {
                continue;
            }
            let capsule = Capsule::new(Vec3::ZERO, b - a, r);
            if let Some(hit) = self.first_hit(&capsule, &Pose::from_translation(a), name) {
                return Some(hit);
            }
        }
        let tip = self.arm.world_from_tip(q);
        let rotation = Quat::from_mat3(&glam::Mat3::from_cols(
            to_f32(tip.matrix3.x_axis),
            to_f32(tip.matrix3.y_axis),
            to_f32(tip.matrix3.z_axis),
        ));
        for (cuboid, centre, name) in &self.tool_boxes {
            let centre_world = to_f32(tip.transform_point3(DVec3::new(
                f64::from(centre.x),
                f64::from(centre.y),
                f64::from(centre.z),
            )));
            if let Some(hit) =
                self.first_hit(cuboid, &Pose::from_parts(centre_world, rotation), name)
            {
                return Some(hit);
            }
        }
        None
    }

    /// Checks the straight joint-space path from `a` to `b`, finely enough that no point of the arm moves more
    /// than 1 cm between two checks (so nothing thinner than 1 cm is skipped). Returns what it hits first and
    /// where along the path (0..1).
    pub fn check_path(&self, a: &Joints, b: &Joints) -> Option<(f64, String)> {
        // No point of the arm is farther than 1.1 m from any joint axis it turns about.
        let sweep: f64 = a.iter().zip(b).map(|(x, y)| (y - x).abs()).sum::<f64>() * 1.1;
        let steps = (sweep / 0.01).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let s = i as f64 / steps as f64;
            let q: Joints = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * s);
            if let Some(hit) = self.check(&q) {
                return Some((s, hit));
            }
        }
        None
    }
}
