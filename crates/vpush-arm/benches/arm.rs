//! Inverse kinematics, one collision check, and a view-to-view motion plan.

use criterion::{criterion_group, criterion_main, Criterion};
use glam::{DAffine3, DQuat, DVec3, Vec3};
use parry3d::math::Pose;
use parry3d::shape::SharedShape;
use vpush_arm::{
    plan_motion, ArmCollisionModel, MotionConfig, Obstacle, ToolBox, Ur5, HOME_JOINTS,
};

fn tip(x: f64, y: f64, z: f64, yaw: f64, pitch: f64) -> DAffine3 {
    let r = DQuat::from_rotation_z(std::f64::consts::PI + yaw.to_radians())
        * DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2 + pitch.to_radians());
    DAffine3::from_rotation_translation(r, DVec3::new(x, y, z))
}

fn shelf() -> Vec<Obstacle> {
    let b = |name: &str, c: [f32; 3], h: [f32; 3]| Obstacle {
        shape: SharedShape::cuboid(h[0], h[1], h[2]),
        pose: Pose::from_translation(Vec3::from(c)),
        name: name.into(),
    };
    vec![
        b("board", [0.0, 0.905, 0.905], [0.41, 0.205, 0.01]),
        b("back wall", [0.0, 1.1, 1.105], [0.41, 0.01, 0.2]),
        b("left wall", [-0.4, 0.905, 1.105], [0.01, 0.205, 0.2]),
        b("right wall", [0.4, 0.905, 1.105], [0.01, 0.205, 0.2]),
        b("upper board", [0.0, 0.905, 1.305], [0.41, 0.205, 0.01]),
        b("box", [0.0, 0.8, 1.02], [0.08, 0.03, 0.105]),
    ]
}

fn arm(c: &mut Criterion) {
    let ur5 = Ur5::default();
    let target = tip(-0.25, 0.45, 1.22, -15.0, 20.0);
    c.bench_function("arm/ik_nearest", |b| {
        b.iter(|| ur5.inverse_nearest(&target, &HOME_JOINTS))
    });
    let gripper = [ToolBox {
        name: "gripper".into(),
        centre_m: Vec3::new(0.0, 0.0, -0.08),
        size_m: Vec3::new(0.085, 0.056, 0.16),
    }];
    let model = ArmCollisionModel::new(ur5.clone(), shelf(), &gripper);
    // Close to the shelf, where the pre-filter lets pairs through.
    let near = ur5
        .inverse_nearest(&tip(0.0, 0.68, 1.0, 0.0, 10.0), &HOME_JOINTS)
        .expect("reachable");
    c.bench_function("arm/check", |b| b.iter(|| model.check(&near)));
    let from = ur5
        .inverse_nearest(&tip(-0.25, 0.45, 1.22, -15.0, 20.0), &HOME_JOINTS)
        .expect("reachable");
    let to = ur5
        .inverse_nearest(&tip(0.25, 0.45, 1.22, 15.0, 20.0), &from)
        .expect("reachable");
    let config = MotionConfig::default();
    c.bench_function("arm/plan_view_to_view", |b| {
        b.iter(|| plan_motion(&model, &from, &to, &config, 1).expect("plans"))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = arm
}
criterion_main!(benches);
