//! Rigid-body physics with rapier3d: settling a scene until it is at rest.

use glam::{Quat, Vec3};
use rapier3d::prelude::{
    ActiveCollisionTypes, ColliderBuilder, FrictionModel, ImpulseJointHandle, PhysicsWorld, Pose,
    PrismaticJointBuilder, RigidBodyBuilder, RigidBodyHandle,
};
use serde::{Deserialize, Serialize};

use vpush_core::setting::{check, check_positive};

use crate::{Scene, SimError};

/// Physics settings. Gravity is -z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Simulation step, seconds.
    pub timestep_s: f32,
    /// Give up settling after this much simulated time, seconds.
    pub max_settle_s: f32,
    /// An object is at rest below this linear speed, m/s.
    pub rest_linear_mps: f32,
    /// An object is at rest below this angular speed, rad/s.
    pub rest_angular_radps: f32,
    /// Every object must be at rest for this many consecutive steps.
    pub rest_steps: usize,
    /// Friction coefficient of every contact (the reference's lateral friction).
    pub friction: f32,
    /// How contact friction is solved.
    pub friction_model: FrictionChoice,
    /// Restitution of every contact.
    pub restitution: f32,
    /// Linear damping of every object, 1/s (PyBullet's default, which the reference code keeps).
    pub linear_damping: f32,
    /// Angular damping of every object, 1/s (PyBullet's default). Without any, a tall can knocked onto its
    /// rim can roll on it in a precession that grows until the solver throws the can off the shelf.
    pub angular_damping: f32,
    /// An object tilted more than this from upright counts as dropped, degrees.
    pub drop_tilt_deg: f32,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            timestep_s: 1.0 / 240.0,
            max_settle_s: 4.0,
            rest_linear_mps: 0.002,
            rest_angular_radps: 0.02,
            rest_steps: 24,
            friction: 0.5,
            friction_model: FrictionChoice::Coulomb,
            restitution: 0.0,
            linear_damping: 0.04,
            angular_damping: 0.04,
            drop_tilt_deg: 45.0,
        }
    }
}

impl PhysicsConfig {
    /// Most simulation steps one settle may take: `max_settle_s / timestep_s` is bounded so that a tiny
    /// timestep cannot turn settling into an hour of physics.
    pub const MAX_SETTLE_STEPS: f32 = 50_000.0;

    /// Checks every value.
    pub fn validate(&self) -> Result<(), SimError> {
        check("physics.timestep_s", self.timestep_s, 1e-4, 0.05)?;
        check_positive("physics.max_settle_s", self.max_settle_s, 60.0)?;
        let steps = self.max_settle_s / self.timestep_s;
        if steps > Self::MAX_SETTLE_STEPS {
            return Err(SimError::InvalidConfig(format!(
                "physics.max_settle_s / physics.timestep_s = {steps:.0} steps per settle, more than {}",
                Self::MAX_SETTLE_STEPS
            )));
        }
        check_positive("physics.rest_linear_mps", self.rest_linear_mps, 10.0)?;
        check_positive("physics.rest_angular_radps", self.rest_angular_radps, 100.0)?;
        check("physics.rest_steps", self.rest_steps, 1, 10_000)?;
        check("physics.friction", self.friction, 0.0, 10.0)?;
        check("physics.restitution", self.restitution, 0.0, 1.0)?;
        check("physics.linear_damping", self.linear_damping, 0.0, 100.0)?;
        check("physics.angular_damping", self.angular_damping, 0.0, 100.0)?;
        check_positive("physics.drop_tilt_deg", self.drop_tilt_deg, 180.0)?;
        Ok(())
    }
}

/// How contact friction is solved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionChoice {
    /// One Coulomb cone per contact point, as PyBullet solves it. An off-centre push turns an object about
    /// the contact, because sliding and turning share one friction budget.
    #[default]
    Coulomb,
    /// rapier's default: one friction constraint per manifold plus a separate twist constraint. Cheaper, but
    /// it limits sliding and turning apart, so an off-centre push translates an object instead of turning it
    /// (13 % more displacement per push than PyBullet over 800 first pushes).
    Simplified,
}

/// What settling did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettleReport {
    /// Simulation steps taken.
    pub steps: usize,
    /// Whether every object came to rest before `max_settle_s`.
    pub at_rest: bool,
    /// Indices of objects that tipped over or left the board.
    pub dropped: Vec<usize>,
}

/// The shape of a part of a kinematic body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KinematicShape {
    /// A box, by its half side lengths, metres.
    Cuboid {
        /// Half side lengths along the part's axes, metres.
        half_extents_m: Vec3,
    },
    /// A capsule along the part's z axis, centred on its origin.
    CapsuleZ {
        /// Half the length of its axis segment, metres.
        half_length_m: f32,
        /// Radius, metres.
        radius_m: f32,
    },
}

/// A part of a kinematic body: a shape at a pose in the body's frame (`body_from_part`: position, orientation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicPart {
    /// Its shape.
    pub shape: KinematicShape,
    /// Its pose in the body's frame.
    pub body_from_part: (Vec3, Quat),
}

/// A kinematic body added to a [`SceneWorld`] (a robot part that pushes), by handle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KinematicBody(RigidBodyHandle);

/// A gripper finger added to a [`SceneWorld`]: a dynamic body on a prismatic joint of a kinematic palm,
/// driven along the joint by a motor whose force is capped, so that it squeezes what it meets with at most that
/// force and what it holds can slip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ForceFinger {
    body: RigidBodyHandle,
    joint: ImpulseJointHandle,
    palm: RigidBodyHandle,
}

/// The finger motors' velocity gain: stiff, so that the force cap, not the gain, is what limits the squeeze
/// (with rapier's default gain of 1 the fingers closed on a soup can and did not lift it at all).
const FINGER_SERVO_GAIN: f32 = 1e4;

/// How a [`ForceFinger`] hangs on its palm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerMount {
    /// The finger's pad, in the finger's frame.
    pub pad: KinematicPart,
    /// Where the finger is at zero travel, in the palm's frame, metres.
    pub palm_from_finger_m: Vec3,
    /// The direction it closes along, in the palm's frame (unit).
    pub closing_axis: Vec3,
    /// How far it can travel from there, metres.
    pub travel_m: f32,
    /// Its mass, kilograms.
    pub mass_kg: f32,
    /// The motor's largest force, newtons.
    pub max_force_n: f32,
}

/// A rapier world holding a scene: static shelf parts and one dynamic body per object.
pub struct SceneWorld {
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    config: PhysicsConfig,
}

impl SceneWorld {
    /// Builds the world for a scene.
    pub fn new(scene: &Scene, config: &PhysicsConfig) -> Result<Self, SimError> {
        config.validate()?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vec3::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = config.timestep_s;
        world.integration_parameters.friction_model = match config.friction_model {
            FrictionChoice::Coulomb => FrictionModel::Coulomb,
            FrictionChoice::Simplified => FrictionModel::Simplified,
        };
        // rapier 0.36 reuses a contact pair's manifold while the pair's relative pose drifts less than 5 cm
        // (0.05 x length_unit): far more than our 7 cm cans, so a can tipping against a box sank 2.3 cm into
        // it without a contact being generated. Every pair is updated every step instead.
        world.integration_parameters.contact_recycling = false;
        for part in scene.shelf.static_parts() {
            let h = part.half_extents_m;
            let collider = ColliderBuilder::cuboid(h.x, h.y, h.z)
                .translation(part.centre_m)
                .friction(config.friction)
                .restitution(config.restitution);
            world.insert_collider(collider, None);
        }
        let mut bodies = Vec::with_capacity(scene.objects.len());
        for object in &scene.objects {
            let (shape, object_from_shape) = object.shape.parry_shape();
            let body = RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(object.position(), object.orientation()))
                .linear_damping(config.linear_damping)
                .angular_damping(config.angular_damping);
            let collider = ColliderBuilder::new(shape)
                .position(Pose::from_parts(Vec3::ZERO, object_from_shape))
                .mass(object.mass_kg)
                .friction(config.friction)
                .restitution(config.restitution);
            let (handle, _) = world.insert(body, collider);
            bodies.push(handle);
        }
        Ok(Self {
            world,
            bodies,
            config: config.clone(),
        })
    }

    /// Advances one step.
    pub fn step(&mut self) {
        self.world.step();
    }

    /// Adds a kinematic (position-driven) body made of `parts`, placed at `pose` (world position and
    /// orientation): a robot part that pushes. Its contacts with the shelf count too (rapier skips
    /// kinematic-fixed pairs by default), so a gripper driven into a wall shows in [`Self::deepest_contact_m`].
    pub fn add_kinematic(&mut self, parts: &[KinematicPart], pose: (Vec3, Quat)) -> KinematicBody {
        let body = self.world.insert_body(
            RigidBodyBuilder::kinematic_position_based().pose(Pose::from_parts(pose.0, pose.1)),
        );
        for part in parts {
            let collider = self.part_collider(part).active_collision_types(
                ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_FIXED,
            );
            self.world.insert_collider(collider, Some(body));
        }
        KinematicBody(body)
    }

    /// The collider of a robot part: its shape at its pose in the body, with the world's contact settings.
    fn part_collider(&self, part: &KinematicPart) -> ColliderBuilder {
        let builder = match part.shape {
            KinematicShape::Cuboid { half_extents_m: h } => ColliderBuilder::cuboid(h.x, h.y, h.z),
            KinematicShape::CapsuleZ {
                half_length_m,
                radius_m,
            } => ColliderBuilder::capsule_z(half_length_m, radius_m),
        };
        builder
            .position(Pose::from_parts(
                part.body_from_part.0,
                part.body_from_part.1,
            ))
            .friction(self.config.friction)
            .restitution(self.config.restitution)
    }

    /// Adds a finger on `palm` (see [`ForceFinger`]), open (at zero travel) and held there by its motor.
    pub fn add_force_finger(&mut self, palm: KinematicBody, mount: &FingerMount) -> ForceFinger {
        let palm_pose = self
            .world
            .bodies
            .get(palm.0)
            .map_or(Pose::IDENTITY, |b| *b.position());
        let start = palm_pose * Pose::from_translation(mount.palm_from_finger_m);
        let body = self.world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(start)
                .linear_damping(self.config.linear_damping)
                .angular_damping(self.config.angular_damping),
        );
        let collider = self.part_collider(&mount.pad).mass(mount.mass_kg);
        self.world.insert_collider(collider, Some(body));
        let joint = PrismaticJointBuilder::new(mount.closing_axis.normalize_or_zero())
            .local_anchor1(mount.palm_from_finger_m)
            .local_anchor2(Vec3::ZERO)
            .limits([0.0, mount.travel_m])
            .motor_velocity(0.0, FINGER_SERVO_GAIN)
            .motor_max_force(mount.max_force_n)
            .contacts_enabled(false);
        let joint = self.world.insert_impulse_joint(palm.0, body, joint);
        ForceFinger {
            body,
            joint,
            palm: palm.0,
        }
    }

    /// Drives a finger along its axis at `speed_mps` (positive closes), with at most its motor's force.
    pub fn drive_finger(&mut self, finger: ForceFinger, speed_mps: f32) {
        if let Some(joint) = self.world.impulse_joints.get_mut(finger.joint, true) {
            joint.data.set_motor_velocity(
                rapier3d::prelude::JointAxis::LinX,
                speed_mps,
                FINGER_SERVO_GAIN,
            );
        }
    }

    /// How far a finger has closed from its open position, metres.
    pub fn finger_travel_m(&self, finger: ForceFinger, mount: &FingerMount) -> f32 {
        let (Some(palm), Some(body)) = (
            self.world.bodies.get(finger.palm),
            self.world.bodies.get(finger.body),
        ) else {
            return 0.0;
        };
        let open = *palm.position() * mount.palm_from_finger_m;
        let axis = palm.position().rotation * mount.closing_axis.normalize_or_zero();
        (body.translation() - open).dot(axis)
    }

    /// The deepest penetration between a finger and object `index` right now, metres.
    pub fn finger_contact_depth_m(&self, finger: ForceFinger, index: usize) -> f32 {
        self.contact_depth_of(finger.body, index)
    }

    /// Drives a kinematic body to `pose` over the next step, and wakes every object: rapier lets a kinematic
    /// body pass through sleeping ones.
    pub fn move_kinematic(&mut self, handle: KinematicBody, pose: (Vec3, Quat)) {
        if let Some(body) = self.world.bodies.get_mut(handle.0) {
            body.set_next_kinematic_position(Pose::from_parts(pose.0, pose.1));
        }
        self.world.wake_up_all(true);
    }

    /// The deepest penetration of any touching pair right now (objects, shelf parts and kinematic bodies),
    /// metres; 0 when nothing penetrates. Cheap: it reads the narrow phase's contacts of the last step.
    pub fn deepest_contact_m(&self) -> f32 {
        self.world
            .narrow_phase
            .contact_pairs()
            .filter_map(|pair| pair.find_deepest_contact())
            .map(|(_, contact)| -contact.dist)
            .fold(0.0, f32::max)
    }

    /// The deepest penetration between a kinematic body and object `index` right now, metres (0 when they do
    /// not touch): how hard a finger presses on what it holds.
    pub fn contact_depth_m(&self, handle: KinematicBody, index: usize) -> f32 {
        self.contact_depth_of(handle.0, index)
    }

    fn contact_depth_of(&self, handle: RigidBodyHandle, index: usize) -> f32 {
        let (Some(a), Some(b)) = (
            self.world.bodies.get(handle),
            self.bodies
                .get(index)
                .and_then(|h| self.world.bodies.get(*h)),
        ) else {
            return 0.0;
        };
        let mut deepest = 0.0f32;
        for ca in a.colliders() {
            for cb in b.colliders() {
                if let Some((_, c)) = self
                    .world
                    .narrow_phase
                    .contact_pair(*ca, *cb)
                    .and_then(|p| p.find_deepest_contact())
                {
                    deepest = deepest.max(-c.dist);
                }
            }
        }
        deepest
    }

    /// Removes a body added with [`Self::add_kinematic`], with its colliders.
    pub fn remove_body(&mut self, handle: KinematicBody) {
        let _ = self.world.remove_body(handle.0);
    }

    /// The physics settings.
    pub fn config(&self) -> &PhysicsConfig {
        &self.config
    }

    /// Whether every object is slower than the rest thresholds (or asleep).
    pub fn all_at_rest(&self) -> bool {
        self.bodies.iter().all(|h| {
            self.world.bodies.get(*h).is_none_or(|b| {
                b.is_sleeping()
                    || (b.linvel().length() < self.config.rest_linear_mps
                        && b.angvel().length() < self.config.rest_angular_radps)
            })
        })
    }

    /// Steps until every object has been at rest for `rest_steps` steps, or `max_settle_s` has passed.
    pub fn settle(&mut self) -> (usize, bool) {
        let max_steps = (self.config.max_settle_s / self.config.timestep_s).ceil() as usize;
        let mut calm = 0;
        for step in 1..=max_steps {
            self.step();
            calm = if self.all_at_rest() { calm + 1 } else { 0 };
            if calm >= self.config.rest_steps {
                return (step, true);
            }
        }
        (max_steps, false)
    }

    /// World pose (centre, orientation) of object `index`.
    pub fn object_pose(&self, index: usize) -> Option<(Vec3, Quat)> {
        let body = self.world.bodies.get(*self.bodies.get(index)?)?;
        let pose = body.position();
        Some((pose.translation, pose.rotation))
    }

    /// Writes the current object poses back into a scene.
    pub fn write_poses(&self, scene: &mut Scene) {
        for (i, object) in scene.objects.iter_mut().enumerate() {
            if let Some((p, q)) = self.object_pose(i) {
                object.position_m = p.to_array();
                object.orientation_xyzw = q.normalize().to_array();
            }
        }
    }
}

/// Objects that tipped over (tilt above `drop_tilt_deg`) or left the board.
pub fn dropped_objects(scene: &Scene, config: &PhysicsConfig) -> Vec<usize> {
    let max_tilt = config.drop_tilt_deg.to_radians();
    let [x0, x1] = scene.shelf.interior_x_m;
    let [y0, y1] = scene.shelf.interior_y_m;
    scene
        .objects
        .iter()
        .enumerate()
        .filter(|(_, o)| {
            let [x, y, z] = o.position_m;
            o.tilt_rad() > max_tilt
                || !(x0..=x1).contains(&x)
                || !(y0..=y1).contains(&y)
                || z < scene.shelf.board_top_z_m
        })
        .map(|(i, _)| i)
        .collect()
}

/// Lets a scene come to rest under gravity and writes the resting poses into it.
pub fn settle(scene: &mut Scene, config: &PhysicsConfig) -> Result<SettleReport, SimError> {
    let mut world = SceneWorld::new(scene, config)?;
    let (steps, at_rest) = world.settle();
    world.write_poses(scene);
    scene.settled = true;
    Ok(SettleReport {
        steps,
        at_rest,
        dropped: dropped_objects(scene, config),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_object_dropped_from_a_centimetre_comes_to_rest_on_the_board() {
        let mut scene = Scene::from_json(r#"{"objects": [{"name": "cracker_box", "position_m": [0.0, 0.9, 1.03], "yaw_deg": 20}]}"#)
            .expect("valid");
        let report = settle(&mut scene, &PhysicsConfig::default()).expect("settles");
        assert!(report.at_rest, "{report:?}");
        assert!(report.dropped.is_empty());
        let z = scene.objects[0].position_m[2];
        assert!((z - (0.915 + 0.105)).abs() < 0.002, "{z}");
        assert!(scene.objects[0].tilt_rad() < 0.01);
    }

    #[test]
    fn settling_is_deterministic() {
        let text = r#"{"objects": [{"name": "chips_can", "position_m": [0.1, 0.9, 1.04]},
                                   {"name": "sugar_box", "position_m": [-0.1, 0.8, 1.01], "yaw_deg": 50}]}"#;
        let mut a = Scene::from_json(text).expect("valid");
        let mut b = a.clone();
        settle(&mut a, &PhysicsConfig::default()).expect("settles");
        settle(&mut b, &PhysicsConfig::default()).expect("settles");
        assert_eq!(a, b);
    }
}
