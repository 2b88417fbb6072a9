//! The wrist camera: tool-tip poses, the camera mounting, and the camera's configuration.

use std::f32::consts::PI;
use vpush_core::setting::{check, check_each, check_positive};

use glam::{Affine3A, Quat, Vec3};
use serde::{Deserialize, Serialize};
use vpush_map::PinholeIntrinsics;

use crate::SimError;

/// A tool-tip pose in the physical units of the 5D action: position and the view's yaw and pitch.
///
/// The orientation is the reference code's: at yaw = pitch = 0 the tool's approach axis (z) points along +y into
/// the shelf, its y axis up; positive `pitch_deg` tilts the view down, positive `yaw_deg` turns it toward -x.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolTipPose {
    /// World x of the tool tip, metres.
    pub x_m: f32,
    /// World y of the tool tip, metres.
    pub y_m: f32,
    /// World z of the tool tip, metres.
    pub z_m: f32,
    /// Turn of the view about world z, degrees.
    pub yaw_deg: f32,
    /// Downward tilt of the view, degrees.
    pub pitch_deg: f32,
}

impl ToolTipPose {
    /// `[x_m, y_m, z_m, yaw_deg, pitch_deg]`.
    pub const fn to_array(&self) -> [f32; 5] {
        [self.x_m, self.y_m, self.z_m, self.yaw_deg, self.pitch_deg]
    }

    /// A pose from `[x, y, z, yaw_deg, pitch_deg]`, the order the reference code writes its views in.
    pub const fn from_array(v: [f32; 5]) -> Self {
        Self {
            x_m: v[0],
            y_m: v[1],
            z_m: v[2],
            yaw_deg: v[3],
            pitch_deg: v[4],
        }
    }

    /// World rotation of the tool frame.
    pub fn rotation(&self) -> Quat {
        // The same as `rotation_f64`, in the f32 the renderer uses.
        Quat::from_rotation_z(PI + self.yaw_deg.to_radians())
            * Quat::from_rotation_x(std::f32::consts::FRAC_PI_2 + self.pitch_deg.to_radians())
    }

    /// World rotation of the tool frame in double precision (for inverse kinematics).
    pub fn rotation_f64(&self) -> glam::DQuat {
        use std::f64::consts::{FRAC_PI_2, PI};
        // PyBullet's euler (roll, pitch, yaw) = init_ori + (pitch, 0, yaw) with init_ori = (pi/2, 0, pi),
        // applied as Rz(yaw) * Ry * Rx(roll).
        glam::DQuat::from_rotation_z(PI + f64::from(self.yaw_deg).to_radians())
            * glam::DQuat::from_rotation_x(FRAC_PI_2 + f64::from(self.pitch_deg).to_radians())
    }

    /// `world_from_tool`, or an error for non-finite values.
    pub fn world_from_tool(&self) -> Result<Affine3A, SimError> {
        let values = [self.x_m, self.y_m, self.z_m, self.yaw_deg, self.pitch_deg];
        if !values.iter().all(|v| v.is_finite()) {
            return Err(SimError::InvalidPose(format!(
                "tool-tip pose has non-finite values: {self:?}"
            )));
        }
        Ok(Affine3A::from_rotation_translation(
            self.rotation(),
            Vec3::new(self.x_m, self.y_m, self.z_m),
        ))
    }
}

/// The three fixed initial views (3P) of the authors' code (docs/reference.md): centre (the home pose),
/// left and right.
pub const THREE_P_VIEWS: [ToolTipPose; 3] = [
    ToolTipPose::from_array([0.0001, 0.4977, 0.9737, 0.0, 0.0]),
    ToolTipPose::from_array([-0.25, 0.45, 1.22, -15.0, 20.0]),
    ToolTipPose::from_array([0.25, 0.45, 1.22, 15.0, 20.0]),
];

/// Which renderer produces depth images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RenderBackend {
    /// Z-buffer rasterisation of the scene's triangles: exact for boxes, cylinders as prisms of
    /// `cylinder_segments` sides. The fast default.
    Raster,
    /// Ray casting against the exact parry shapes, one ray per pixel: the reference the rasteriser is tested
    /// against.
    Raycast,
}

/// An optional depth-noise model: Gaussian noise growing with the square of the depth, plus dropped pixels,
/// as structured-light and stereo cameras show.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthNoiseConfig {
    /// Off by default: the reference simulation has no noise.
    pub enabled: bool,
    /// Standard deviation at zero depth, metres.
    pub sigma_base_m: f32,
    /// Added standard deviation per square metre of depth (sigma = base + k d^2).
    pub sigma_per_m2: f32,
    /// Probability that a valid pixel is dropped (reads as no hit).
    pub dropout_probability: f32,
}

impl Default for DepthNoiseConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            sigma_base_m: 0.0005,
            sigma_per_m2: 0.0025,
            dropout_probability: 0.01,
        }
    }
}

/// The wrist camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Vertical field of view, degrees.
    pub vertical_fov_deg: f32,
    /// Nearest measurable depth, metres; closer surfaces read as no hit.
    pub near_m: f32,
    /// Farthest measurable depth, metres; farther surfaces read as no hit.
    pub far_m: f32,
    /// Camera above the tool tip along the tool's y axis, metres.
    pub mount_up_m: f32,
    /// Camera behind the tool tip along the tool's approach axis, metres.
    pub mount_back_m: f32,
    /// The camera's housing, centred on the optical centre, metres (x, y, z in the tool frame): a RealSense
    /// D405 is 42 x 42 x 23 mm. The arm's collision model carries it at the tool tip.
    pub housing_m: [f32; 3],
    /// Renderer.
    pub backend: RenderBackend,
    /// Sides of the prism that stands for a cylinder in the rasteriser (64: under 0.1 mm from the true surface
    /// for a 10 cm can).
    pub cylinder_segments: u32,
    /// Depth noise.
    pub noise: DepthNoiseConfig,
    /// The gripper in front of the camera, which hides part of every image.
    pub gripper: GripperConfig,
}

/// A box of the gripper in the tool-tip frame (z along the approach axis, tip at z = 0; y toward the camera).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperPart {
    /// What the box stands for.
    pub name: String,
    /// Centre in the tool-tip frame, metres.
    pub centre_m: [f32; 3],
    /// Full side lengths along the tool-tip frame's axes, metres.
    pub size_m: [f32; 3],
}

/// The wrist camera looks past its own gripper: rendered with the scene, its pixels are then masked as
/// invalid (label [`crate::LABEL_ROBOT`]), as a real robot's must be. The reference code does the same with
/// its robot's segmentation id (docs/reference.md). Until the arm model lands, the gripper is a few boxes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GripperConfig {
    /// Render and mask the gripper.
    pub enabled: bool,
    /// Its boxes; the default is a closed Robotiq 2F-85 between tool0 (z = -0.16) and the tip.
    pub parts: Vec<GripperPart>,
}

impl Default for GripperConfig {
    fn default() -> Self {
        let part = |name: &str, centre_m, size_m| GripperPart {
            name: name.into(),
            centre_m,
            size_m,
        };
        Self {
            enabled: true,
            parts: vec![
                // Coupling, housing and knuckles: 85 mm wide, 56 mm thick, from tool0 to the finger roots.
                part("body", [0.0, 0.0, -0.115], [0.085, 0.056, 0.09]),
                // The two closed fingers with their pads.
                part("fingers", [0.0, 0.0, -0.035], [0.05, 0.028, 0.07]),
            ],
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            vertical_fov_deg: 58.0,
            near_m: 0.07,
            far_m: 1.0,
            mount_up_m: 0.06,
            mount_back_m: 0.14,
            housing_m: [0.042, 0.042, 0.023],
            backend: RenderBackend::Raster,
            cylinder_segments: 64,
            noise: DepthNoiseConfig::default(),
            gripper: GripperConfig::default(),
        }
    }
}

impl CameraConfig {
    /// The default camera at another resolution (the field of view stays; the pixels change).
    pub fn sized(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            ..Self::default()
        }
    }

    /// The same camera drawn by another renderer.
    pub fn with_backend(self, backend: RenderBackend) -> Self {
        Self { backend, ..self }
    }

    /// Most pixels of one frame: 4096 x 4096. A frame and the buffers that follow it (depth, labels, the
    /// renderer's z-buffer, the integrator's points) take about 40 bytes a pixel, so this is 640 MB.
    pub const MAX_PIXELS: u64 = 4096 * 4096;

    /// Checks every value.
    pub fn validate(&self) -> Result<(), SimError> {
        check("camera.width", self.width, 1, 8192)?;
        check("camera.height", self.height, 1, 8192)?;
        let pixels = u64::from(self.width) * u64::from(self.height);
        if pixels > Self::MAX_PIXELS {
            return Err(SimError::InvalidConfig(format!(
                "a {} x {} camera has {pixels} pixels, whose frame buffers would need about {}; at most {} pixels",
                self.width,
                self.height,
                vpush_core::memory::human_bytes(pixels * 40),
                Self::MAX_PIXELS
            )));
        }
        check("camera.vertical_fov_deg", self.vertical_fov_deg, 1.0, 170.0)?;
        check_positive("camera.near_m", self.near_m, 10.0)?;
        check_positive("camera.far_m", self.far_m, 20.0)?;
        if self.near_m >= self.far_m {
            return Err(SimError::InvalidConfig(format!(
                "camera needs near_m < far_m, got {} and {}",
                self.near_m, self.far_m
            )));
        }
        check("camera.mount_up_m", self.mount_up_m, -1.0, 1.0)?;
        check("camera.mount_back_m", self.mount_back_m, -1.0, 1.0)?;
        check_each("camera.housing_m", &self.housing_m, 0.0, 0.5)?;
        check("camera.cylinder_segments", self.cylinder_segments, 3, 1024)?;
        check("camera.gripper.parts", self.gripper.parts.len(), 0, 64)?;
        for (k, part) in self.gripper.parts.iter().enumerate() {
            let name = format!("camera.gripper.parts[{k}]");
            check_each(&format!("{name}.centre_m"), &part.centre_m, -1.0, 1.0)?;
            for (i, v) in part.size_m.iter().enumerate() {
                check_positive(&format!("{name}.size_m[{i}]"), *v, 1.0)?;
            }
        }
        let n = &self.noise;
        check("camera.noise.sigma_base_m", n.sigma_base_m, 0.0, 0.1)?;
        check("camera.noise.sigma_per_m2", n.sigma_per_m2, 0.0, 1.0)?;
        check(
            "camera.noise.dropout_probability",
            n.dropout_probability,
            0.0,
            1.0,
        )?;
        self.intrinsics()?;
        Ok(())
    }

    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> Result<PinholeIntrinsics, SimError> {
        Ok(PinholeIntrinsics::from_vertical_fov(
            self.width,
            self.height,
            self.vertical_fov_deg.to_radians(),
        )?)
    }

    /// `tool_from_camera`: the camera sits `mount_up_m` along the tool's y and `mount_back_m` behind the tip,
    /// looking along the approach axis; the optical frame has x right, y down, z forward.
    pub fn tool_from_camera(&self) -> Affine3A {
        // Optical x = -tool x, optical y = -tool y, optical z = tool z: a half turn about z.
        Affine3A::from_rotation_translation(
            Quat::from_rotation_z(PI),
            Vec3::new(0.0, self.mount_up_m, -self.mount_back_m),
        )
    }

    /// `world_from_camera` for a tool-tip pose.
    pub fn world_from_camera(&self, tool: &ToolTipPose) -> Result<Affine3A, SimError> {
        Ok(tool.world_from_tool()? * self.tool_from_camera())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
        (a - b).abs().max_element() < tol
    }

    #[test]
    fn the_home_view_matches_the_reference_camera() {
        // docs/reference.md: camera at (0.000, 0.358, 1.034) looking along +y with up = +z.
        let pose = CameraConfig::default()
            .world_from_camera(&THREE_P_VIEWS[0])
            .expect("finite");
        assert!(
            close(pose.translation.into(), Vec3::new(0.0, 0.358, 1.034), 1e-3),
            "{:?}",
            pose.translation
        );
        assert!(close(pose.transform_vector3(Vec3::Z), Vec3::Y, 1e-3));
        assert!(close(pose.transform_vector3(Vec3::Y), -Vec3::Z, 1e-3));
        assert!(close(pose.transform_vector3(Vec3::X), Vec3::X, 1e-3));
    }

    #[test]
    fn the_side_views_match_the_reference_cameras() {
        // docs/reference.md: the left view's camera about (-0.279, 0.343, 1.324), forward (0.243, 0.908, -0.341).
        let config = CameraConfig::default();
        let left = config.world_from_camera(&THREE_P_VIEWS[1]).expect("finite");
        assert!(
            close(
                left.translation.into(),
                Vec3::new(-0.279, 0.343, 1.324),
                2e-3
            ),
            "{:?}",
            left.translation
        );
        assert!(close(
            left.transform_vector3(Vec3::Z),
            Vec3::new(0.243, 0.908, -0.341),
            2e-3
        ));
        let right = config.world_from_camera(&THREE_P_VIEWS[2]).expect("finite");
        assert!(close(
            right.translation.into(),
            Vec3::new(0.279, 0.343, 1.324),
            2e-3
        ));
        assert!(close(
            right.transform_vector3(Vec3::Z),
            Vec3::new(-0.244, 0.908, -0.341),
            2e-3
        ));
    }

    #[test]
    fn non_finite_poses_and_bad_cameras_are_errors() {
        let bad = ToolTipPose {
            x_m: f32::NAN,
            ..THREE_P_VIEWS[0]
        };
        assert!(CameraConfig::default().world_from_camera(&bad).is_err());
        let camera = CameraConfig {
            near_m: 2.0,
            ..CameraConfig::default()
        };
        assert!(camera.validate().is_err());
        let camera = CameraConfig {
            width: 0,
            ..CameraConfig::default()
        };
        assert!(camera.validate().is_err());
    }
}
