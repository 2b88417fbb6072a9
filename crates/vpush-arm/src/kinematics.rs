//! UR5 kinematics: forward (the standard DH parameters, placed as the reference URDF places the robot) and
//! the analytic inverse with all up to eight solutions.
//!
//! The reference URDF's `tool0` frame equals `world_from_base * DH(q)` with the robot base at (0, 0, 0.9) and
//! turned half a turn about z (checked numerically against the authors' URDF chain to 1e-15).

use std::f64::consts::PI;

use glam::{DAffine3, DMat3, DVec3};

/// Joint angles, radians, shoulder pan first.
pub type Joints = [f64; 6];

/// The standard UR5 DH parameters.
pub const UR5_D: [f64; 6] = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823];
/// Link lengths a.
pub const UR5_A: [f64; 6] = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0];
/// Link twists alpha.
pub const UR5_ALPHA: [f64; 6] = [PI / 2.0, 0.0, 0.0, PI / 2.0, -PI / 2.0, 0.0];
/// The tool tip is 16 cm along tool0's z (the Robotiq 2F-85's fingertips).
pub const TOOL_TIP_OFFSET_M: f64 = 0.16;
/// The authors' home configuration (docs/reference.md).
pub const HOME_JOINTS: Joints = [
    1.129_786_162_326_812_2,
    -1.471_786_030_035_243_7,
    2.540_078_061_666_403_4,
    -1.068_276_383_927_301,
    1.130_603_800_486_078_3,
    0.001_593_086_478_538_192_2,
];

/// One DH transform: Rz(theta) Tz(d) Tx(a) Rx(alpha).
#[inline]
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> DAffine3 {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    DAffine3 {
        matrix3: DMat3::from_cols(
            DVec3::new(ct, st, 0.0),
            DVec3::new(-st * ca, ct * ca, sa),
            DVec3::new(st * sa, -ct * sa, ca),
        ),
        translation: DVec3::new(a * ct, a * st, d),
    }
}

/// Wraps an angle to (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let mut x = (a + PI).rem_euclid(2.0 * PI) - PI;
    if x <= -PI {
        x += 2.0 * PI;
    }
    x
}

/// A UR5 on its base, with joint limits.
#[derive(Clone, Debug, PartialEq)]
pub struct Ur5 {
    /// `world_from_base`: the DH base frame in the world.
    pub world_from_base: DAffine3,
    /// Lower joint limits, radians.
    pub lower: Joints,
    /// Upper joint limits, radians.
    pub upper: Joints,
}

impl Default for Ur5 {
    fn default() -> Self {
        Self {
            world_from_base: DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.9))
                * DAffine3::from_rotation_z(PI),
            lower: [-PI; 6],
            upper: [PI; 6],
        }
    }
}

impl Ur5 {
    /// World frames of the DH frames 0 (base) to 6 (tool0).
    pub fn frames(&self, q: &Joints) -> [DAffine3; 7] {
        let mut out = [self.world_from_base; 7];
        for i in 0..6 {
            out[i + 1] = out[i] * dh(q[i], UR5_D[i], UR5_A[i], UR5_ALPHA[i]);
        }
        out
    }

    /// `world_from_tool0`.
    pub fn world_from_tool0(&self, q: &Joints) -> DAffine3 {
        self.frames(q)[6]
    }

    /// `world_from_tip`: the tool tip, 16 cm along tool0's z.
    pub fn world_from_tip(&self, q: &Joints) -> DAffine3 {
        self.world_from_tool0(q)
            * DAffine3::from_translation(DVec3::new(0.0, 0.0, TOOL_TIP_OFFSET_M))
    }

    /// Whether every joint is within its limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        q.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(v, (lo, hi))| v.is_finite() && *v >= *lo && *v <= *hi)
    }

    /// Every inverse-kinematics solution for a tool-tip pose, within the joint limits (angles wrapped to
    /// (-pi, pi] first). Empty when the pose is out of reach.
    pub fn inverse(&self, world_from_tip: &DAffine3) -> Vec<Joints> {
        let mut out = Vec::with_capacity(8);
        if !world_from_tip.is_finite() {
            return out;
        }
        let t06 = self.world_from_base.inverse()
            * *world_from_tip
            * DAffine3::from_translation(DVec3::new(0.0, 0.0, -TOOL_TIP_OFFSET_M));
        let (d1, d4, d5, d6) = (UR5_D[0], UR5_D[3], UR5_D[4], UR5_D[5]);
        let (a2, a3) = (UR5_A[1], UR5_A[2]);
        let z6 = t06.matrix3.z_axis;
        let p06 = t06.translation;
        let p05 = p06 - d6 * z6;
        let r = (p05.x * p05.x + p05.y * p05.y).sqrt();
        if r < d4.abs() || r < 1e-9 {
            return out;
        }
        let psi = p05.y.atan2(p05.x);
        let phi = (d4 / r).asin();
        for theta1 in [psi + phi, psi + PI - phi] {
            let t01 = dh(theta1, d1, 0.0, UR5_ALPHA[0]);
            let t16 = t01.inverse() * t06;
            let (r16, p16) = (t16.matrix3, t16.translation);
            let c5 = ((p16.z - d4) / d6).clamp(-1.0, 1.0);
            if ((p16.z - d4) / d6).abs() > 1.0 + 1e-9 {
                continue;
            }
            for sign5 in [1.0, -1.0] {
                let theta5 = sign5 * c5.acos();
                let s5 = theta5.sin();
                // Row 2 of R16 is (s5 c6, -s5 s6, c5); column 2 is (-s5 c234, -s5 s234, c5).
                let (theta6, theta234) = if s5.abs() < 1e-9 {
                    // Wrist singularity: joints 4 and 6 turn about one axis; put it all on joint 4.
                    (0.0, (r16.x_axis.y).atan2(r16.x_axis.x))
                } else {
                    (
                        (-r16.y_axis.z / s5).atan2(r16.x_axis.z / s5),
                        (-r16.z_axis.y / s5).atan2(-r16.z_axis.x / s5),
                    )
                };
                let (s234, c234) = theta234.sin_cos();
                let z4 = DVec3::new(s234, -c234, 0.0);
                let z6_1 = r16.z_axis;
                let p14 = p16 - d6 * z6_1 - d5 * z4;
                let l2 = p14.x * p14.x + p14.y * p14.y;
                let c3 = (l2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + 1e-9 {
                    continue;
                }
                let c3 = c3.clamp(-1.0, 1.0);
                for sign3 in [1.0, -1.0] {
                    let theta3 = sign3 * c3.acos();
                    let theta2 =
                        p14.y.atan2(p14.x) - (a3 * theta3.sin()).atan2(a2 + a3 * theta3.cos());
                    let theta4 = theta234 - theta2 - theta3;
                    let q = [theta1, theta2, theta3, theta4, theta5, theta6].map(wrap_angle);
                    if self.within_limits(&q) {
                        out.push(q);
                    }
                }
            }
        }
        out
    }

    /// The inverse-kinematics solution nearest to `current` (largest joint change smallest), if any.
    pub fn inverse_nearest(&self, world_from_tip: &DAffine3, current: &Joints) -> Option<Joints> {
        let distance = |q: &Joints| {
            q.iter()
                .zip(current)
                .map(|(a, b)| wrap_angle(a - b).abs())
                .fold(0.0, f64::max)
        };
        self.inverse(world_from_tip)
            .into_iter()
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_home_configuration_puts_the_tool_tip_where_the_reference_does() {
        let tip = Ur5::default().world_from_tip(&HOME_JOINTS).translation;
        let expected = DVec3::new(0.0001, 0.4977, 0.9737);
        assert!((tip - expected).abs().max_element() < 1e-3, "{tip:?}");
    }

    #[test]
    fn inverse_kinematics_round_trips_on_ten_thousand_configurations() {
        let arm = Ur5::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut worst_position, mut worst_angle, mut tested) = (0.0f64, 0.0f64, 0);
        for _ in 0..10_000 {
            let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let target = arm.world_from_tip(&q);
            let solutions = arm.inverse(&target);
            // Near singular configurations the analytic solution loses accuracy; skip only those.
            let s5 = q[4].sin().abs();
            if s5 < 1e-3 {
                continue;
            }
            tested += 1;
            assert!(!solutions.is_empty(), "no solution for {q:?}");
            for s in &solutions {
                let reached = arm.world_from_tip(s);
                worst_position =
                    worst_position.max((reached.translation - target.translation).length());
                let r = reached.matrix3.transpose() * target.matrix3;
                let angle = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) * 0.5)
                    .clamp(-1.0, 1.0)
                    .acos();
                worst_angle = worst_angle.max(angle);
            }
            assert!(solutions.iter().any(|s| s
                .iter()
                .zip(&q)
                .all(|(a, b)| wrap_angle(a - b).abs() < 1e-6)));
        }
        eprintln!("IK round trip over {tested} configurations: worst position error {worst_position:.3e} m, worst orientation error {worst_angle:.3e} rad");
        assert!(tested > 9_900, "{tested}");
        assert!(worst_position < 1e-6, "{worst_position}");
        assert!(worst_angle < 1e-6, "{worst_angle}");
    }

    #[test]
    fn an_unreachable_pose_has_no_solution() {
        let far = DAffine3::from_translation(DVec3::new(3.0, 0.0, 1.0));
        assert!(Ur5::default().inverse(&far).is_empty());
        let nan = DAffine3::from_translation(DVec3::new(f64::NAN, 0.0, 1.0));
        assert!(Ur5::default().inverse(&nan).is_empty());
    }
}
