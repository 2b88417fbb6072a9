//! The arm's geometry, collision checks and motion planning against cases whose answer is known.

use glam::{DAffine3, DQuat, DVec3, Vec3};
use parry3d::math::Pose;
use parry3d::shape::SharedShape;
use vpush_arm::{
    plan_motion, urdf_joint_origins, ArmCollisionModel, Joints, MotionConfig, Obstacle, ToolBox,
    Ur5, HOME_JOINTS,
};

/// A tip pose looking along +y (the reference's home orientation) at a position.
fn looking_into_the_shelf(x: f64, y: f64, z: f64) -> DAffine3 {
    let rotation = DQuat::from_rotation_z(std::f64::consts::PI)
        * DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
    DAffine3::from_rotation_translation(rotation, DVec3::new(x, y, z))
}

fn wall(name: &str, centre: [f32; 3], half: [f32; 3]) -> Obstacle {
    Obstacle {
        shape: SharedShape::cuboid(half[0], half[1], half[2]),
        pose: Pose::from_translation(Vec3::from(centre)),
        name: name.into(),
    }
}

fn gripper() -> Vec<ToolBox> {
    vec![ToolBox {
        name: "gripper".into(),
        centre_m: Vec3::new(0.0, 0.0, -0.08),
        size_m: Vec3::new(0.085, 0.056, 0.16),
    }]
}

#[test]
fn the_capsule_chain_ends_at_the_dh_tool_frame() {
    let arm = Ur5::default();
    for q in [HOME_JOINTS, [0.3, -1.0, 1.2, -0.5, 0.7, 2.0], [0.0; 6]] {
        let origins = urdf_joint_origins(&arm, &q);
        let tool0 = arm.world_from_tool0(&q).translation;
        assert!(
            (origins[7] - tool0).length() < 1e-9,
            "{q:?}: {:?} vs {tool0:?}",
            origins[7]
        );
        assert!((origins[0] - DVec3::new(0.0, 0.0, 0.9)).length() < 1e-12);
    }
}

#[test]
fn a_gripper_pushed_into_the_board_is_a_collision_and_above_it_is_not() {
    let arm = Ur5::default();
    let board = wall("board", [0.0, 0.9, 0.905], [0.4, 0.2, 0.01]);
    let model = ArmCollisionModel::new(arm.clone(), vec![board], &gripper());
    let above = arm
        .inverse_nearest(&looking_into_the_shelf(0.0, 0.78, 0.96), &HOME_JOINTS)
        .expect("reachable");
    let into = arm
        .inverse_nearest(&looking_into_the_shelf(0.0, 0.78, 0.925), &HOME_JOINTS)
        .expect("reachable");
    assert_eq!(model.check(&above), None);
    let hit = model
        .check(&into)
        .expect("the gripper's underside is below the board top");
    assert!(hit.contains("gripper") && hit.contains("board"), "{hit}");
}

#[test]
fn a_straight_path_through_a_one_centimetre_wall_is_caught_and_planned_around() {
    let arm = Ur5::default();
    let thin = wall("thin wall", [0.0, 0.55, 1.02], [0.005, 0.25, 0.12]);
    let model = ArmCollisionModel::new(arm.clone(), vec![thin], &gripper());
    let a: Joints = arm
        .inverse_nearest(&looking_into_the_shelf(0.2, 0.55, 1.0), &HOME_JOINTS)
        .expect("reachable");
    let b: Joints = arm
        .inverse_nearest(&looking_into_the_shelf(-0.2, 0.55, 1.0), &a)
        .expect("reachable");
    assert_eq!(model.check(&a), None);
    assert_eq!(model.check(&b), None);
    let (at, what) = model
        .check_path(&a, &b)
        .expect("the tip sweeps through the wall");
    assert!(
        at > 0.0 && at < 1.0 && what.contains("thin wall"),
        "{at} {what}"
    );
    let config = MotionConfig {
        max_iterations: 50_000,
        ..MotionConfig::default()
    };
    let path = plan_motion(&model, &a, &b, &config, 3).expect("a way around exists");
    assert!(!path.straight && path.waypoints.len() >= 3);
    assert_eq!(path.waypoints.first(), Some(&a));
    assert_eq!(path.waypoints.last(), Some(&b));
    for w in path.waypoints.windows(2) {
        assert_eq!(model.check_path(&w[0], &w[1]), None);
    }
    // The same seed plans the same path.
    assert_eq!(
        plan_motion(&model, &a, &b, &config, 3)
            .expect("again")
            .waypoints,
        path.waypoints
    );
    // The budget is a count of iterations, not of milliseconds: too few fail, and fail the same way on a
    // loaded machine as on an idle one.
    let tight = MotionConfig {
        max_iterations: 1,
        ..MotionConfig::default()
    };
    let failed = plan_motion(&model, &a, &b, &tight, 3).expect_err("one iteration is too few");
    assert_eq!(
        failed.to_string(),
        "no collision-free path: none found in 1 iterations"
    );
}
