//! The 5D viewpoint action: normalised to [-1, 1], scaled to the tool-tip workspace.

use serde::{Deserialize, Serialize};
use vpush_core::setting::check_interval;
use vpush_sim::ToolTipPose;

use crate::EnvError;

/// The workspace of the tool tip, in physical units (the authors' action box, docs/reference.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActionSpace {
    /// Tool-tip x, metres.
    pub x_m: [f32; 2],
    /// Tool-tip y, metres.
    pub y_m: [f32; 2],
    /// Tool-tip z, metres.
    pub z_m: [f32; 2],
    /// View yaw, degrees.
    pub yaw_deg: [f32; 2],
    /// View pitch (downward tilt), degrees.
    pub pitch_deg: [f32; 2],
}

impl Default for ActionSpace {
    fn default() -> Self {
        Self {
            x_m: [-0.34, 0.34],
            y_m: [0.45, 0.70],
            z_m: [0.97, 1.17],
            yaw_deg: [-15.0, 15.0],
            pitch_deg: [0.0, 20.0],
        }
    }
}

/// Normalised actions may exceed [-1, 1] by this much (float round-off from a policy's tanh), no more.
const ACTION_TOLERANCE: f32 = 1e-4;

impl ActionSpace {
    fn ranges(&self) -> [[f32; 2]; 5] {
        [self.x_m, self.y_m, self.z_m, self.yaw_deg, self.pitch_deg]
    }

    /// Checks that every range is finite, of workspace size, with min <= max.
    pub fn validate(&self) -> Result<(), EnvError> {
        check_interval("env.action_space.x_m", self.x_m, -2.0, 2.0, true)?;
        check_interval("env.action_space.y_m", self.y_m, -2.0, 2.0, true)?;
        check_interval("env.action_space.z_m", self.z_m, -2.0, 3.0, true)?;
        check_interval(
            "env.action_space.yaw_deg",
            self.yaw_deg,
            -180.0,
            180.0,
            true,
        )?;
        check_interval(
            "env.action_space.pitch_deg",
            self.pitch_deg,
            -90.0,
            90.0,
            true,
        )?;
        Ok(())
    }

    /// The tool-tip pose of a normalised action; NaN, infinite or out-of-range components are errors.
    pub fn to_pose(&self, action: &[f32; 5]) -> Result<ToolTipPose, EnvError> {
        for (i, a) in action.iter().enumerate() {
            if !a.is_finite() || a.abs() > 1.0 + ACTION_TOLERANCE {
                return Err(EnvError::InvalidAction {
                    index: i,
                    value: *a,
                });
            }
        }
        let v: Vec<f32> = self
            .ranges()
            .iter()
            .zip(action)
            .map(|(r, a)| r[0] + (a.clamp(-1.0, 1.0) + 1.0) * 0.5 * (r[1] - r[0]))
            .collect();
        Ok(ToolTipPose::from_array([v[0], v[1], v[2], v[3], v[4]]))
    }

    /// The normalised action of a pose (clamped to [-1, 1]; a degenerate range maps to 0).
    pub fn to_action(&self, pose: &ToolTipPose) -> [f32; 5] {
        let values = [pose.x_m, pose.y_m, pose.z_m, pose.yaw_deg, pose.pitch_deg];
        let mut out = [0.0; 5];
        for (k, (r, v)) in self.ranges().iter().zip(values).enumerate() {
            let span = r[1] - r[0];
            out[k] = if span > 0.0 {
                (2.0 * (v - r[0]) / span - 1.0).clamp(-1.0, 1.0)
            } else {
                0.0
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_corners_of_the_action_box_are_the_corners_of_the_workspace() {
        let space = ActionSpace::default();
        let low = space.to_pose(&[-1.0; 5]).expect("valid");
        let high = space.to_pose(&[1.0; 5]).expect("valid");
        assert_eq!(
            (low.x_m, low.y_m, low.z_m, low.yaw_deg, low.pitch_deg),
            (-0.34, 0.45, 0.97, -15.0, 0.0)
        );
        assert_eq!(
            (high.x_m, high.y_m, high.z_m, high.yaw_deg, high.pitch_deg),
            (0.34, 0.70, 1.17, 15.0, 20.0)
        );
        let round_trip = space.to_action(
            &space
                .to_pose(&[0.25, -0.5, 0.0, 0.75, -1.0])
                .expect("valid"),
        );
        for (a, b) in round_trip.iter().zip([0.25, -0.5, 0.0, 0.75, -1.0]) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn nan_and_out_of_range_actions_are_rejected() {
        let space = ActionSpace::default();
        for bad in [
            [f32::NAN, 0.0, 0.0, 0.0, 0.0],
            [0.0, 1.5, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, f32::INFINITY, 0.0],
        ] {
            assert!(
                matches!(space.to_pose(&bad), Err(EnvError::InvalidAction { .. })),
                "{bad:?}"
            );
        }
    }
}
