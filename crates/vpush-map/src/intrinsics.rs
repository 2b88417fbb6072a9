//! Pinhole camera intrinsics in the optical frame (x right, y down, z forward, metres).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::MapError;

/// A pinhole camera without distortion.
///
/// Pixel `(u, v)` covers `[u, u + 1) x [v, v + 1)` in image coordinates and is sampled at its centre
/// `(u + 0.5, v + 0.5)` (the reference code unprojects pixel edges, a half-pixel bias).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PinholeIntrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels (image coordinates, `width / 2` for a centred sensor).
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
}

impl PinholeIntrinsics {
    /// A centred camera with square pixels from its vertical field of view (what PyBullet's
    /// `computeProjectionMatrixFOV` takes).
    pub fn from_vertical_fov(
        width: u32,
        height: u32,
        vertical_fov_rad: f32,
    ) -> Result<Self, MapError> {
        if width == 0 || height == 0 || width > 16384 || height > 16384 {
            return Err(MapError::InvalidIntrinsics(format!(
                "image size must be between 1 and 16384 pixels per side, got {width} x {height}"
            )));
        }
        if !(vertical_fov_rad.is_finite()
            && vertical_fov_rad > 0.0
            && vertical_fov_rad < std::f32::consts::PI)
        {
            return Err(MapError::InvalidIntrinsics(format!(
                "the vertical field of view must be in (0, 180) degrees, got {} degrees",
                vertical_fov_rad.to_degrees()
            )));
        }
        let f = 0.5 * height as f32 / (0.5 * vertical_fov_rad).tan();
        Ok(Self {
            width,
            height,
            fx: f,
            fy: f,
            cx: 0.5 * width as f32,
            cy: 0.5 * height as f32,
        })
    }

    /// Checks that the values describe a usable camera.
    pub fn validate(&self) -> Result<(), MapError> {
        let finite = [self.fx, self.fy, self.cx, self.cy]
            .iter()
            .all(|v| v.is_finite());
        if !finite || self.fx <= 0.0 || self.fy <= 0.0 || self.width == 0 || self.height == 0 {
            return Err(MapError::InvalidIntrinsics(format!(
                "focal lengths must be positive and finite and the image non-empty, got {self:?}"
            )));
        }
        Ok(())
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The ray through the centre of pixel `(u, v)` in the optical frame, scaled to z = 1, so that
    /// `depth * ray` is the point at that depth.
    #[inline]
    pub fn ray_through_pixel(&self, u: u32, v: u32) -> Vec3 {
        Vec3::new(
            (u as f32 + 0.5 - self.cx) / self.fx,
            (v as f32 + 0.5 - self.cy) / self.fy,
            1.0,
        )
    }

    /// Image coordinates of a point in the optical frame (continuous, pixel centres at `k + 0.5`), or `None`
    /// behind the camera.
    #[inline]
    pub fn project(&self, point_in_camera: Vec3) -> Option<[f32; 2]> {
        if point_in_camera.z <= 0.0 {
            return None;
        }
        Some([
            self.fx * point_in_camera.x / point_in_camera.z + self.cx,
            self.fy * point_in_camera.y / point_in_camera.z + self.cy,
        ])
    }

    /// The same camera at another resolution (the field of view is kept).
    pub fn resized(&self, width: u32, height: u32) -> Self {
        let sx = width as f32 / self.width as f32;
        let sy = height as f32 / self.height as f32;
        Self {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertical_fov_58_gives_the_reference_focal_length() {
        let k = PinholeIntrinsics::from_vertical_fov(640, 480, 58f32.to_radians()).expect("valid");
        // 240 / tan(29 deg) = 432.97 px (docs/reference.md).
        assert!((k.fy - 432.97).abs() < 0.01, "{}", k.fy);
    }

    #[test]
    fn project_inverts_ray_through_pixel() {
        let k = PinholeIntrinsics::from_vertical_fov(320, 240, 1.0).expect("valid");
        let p = k.ray_through_pixel(10, 200) * 0.7;
        let [u, v] = k.project(p).expect("in front");
        assert!((u - 10.5).abs() < 1e-3 && (v - 200.5).abs() < 1e-3);
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        assert!(PinholeIntrinsics::from_vertical_fov(0, 480, 1.0).is_err());
        assert!(PinholeIntrinsics::from_vertical_fov(640, 480, f32::NAN).is_err());
        assert!(PinholeIntrinsics::from_vertical_fov(640, 480, 4.0).is_err());
    }
}
