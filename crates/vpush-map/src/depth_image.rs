//! A depth image with an optional per-pixel label image.

use crate::MapError;

/// Label of a pixel that hit nothing (or whose source gives no labels).
pub const LABEL_NONE: u16 = 0;

/// A depth image: metres along the optical axis, row-major, with an optional label per pixel.
///
/// Pixels with a depth that is not finite or not positive are invalid: they carry no measurement and are
/// skipped by integration. Renderers write 0 for "no hit", as depth cameras do.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    depth_m: Vec<f32>,
    labels: Option<Vec<u16>>,
}

impl DepthImage {
    /// A depth image from its buffers, checked for size.
    pub fn new(
        width: u32,
        height: u32,
        depth_m: Vec<f32>,
        labels: Option<Vec<u16>>,
    ) -> Result<Self, MapError> {
        let n = width as usize * height as usize;
        if n == 0 {
            return Err(MapError::InvalidDepthImage(
                "the image has no pixels".into(),
            ));
        }
        if depth_m.len() != n {
            return Err(MapError::InvalidDepthImage(format!(
                "{width} x {height} needs {n} depth values, got {}",
                depth_m.len()
            )));
        }
        if let Some(l) = &labels {
            if l.len() != n {
                return Err(MapError::InvalidDepthImage(format!(
                    "{width} x {height} needs {n} labels, got {}",
                    l.len()
                )));
            }
        }
        Ok(Self {
            width,
            height,
            depth_m,
            labels,
        })
    }

    /// A `width x height` image of invalid pixels, with a label image when `labels`: a buffer for renderers
    /// that draw into an image they are given ([`Self::buffers_mut`]).
    pub fn blank(width: u32, height: u32, labels: bool) -> Result<Self, MapError> {
        let n = width as usize * height as usize;
        Self::new(
            width,
            height,
            // Written now: an image is usually drawn into again and again (`filled`).
            vpush_core::filled(0.0, n),
            labels.then(|| vpush_core::filled(LABEL_NONE, n)),
        )
    }

    /// The depth and label buffers, to draw into.
    pub fn buffers_mut(&mut self) -> (&mut [f32], Option<&mut [u16]>) {
        (&mut self.depth_m, self.labels.as_deref_mut())
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Depth values, metres along the optical axis, row-major.
    pub fn depth_m(&self) -> &[f32] {
        &self.depth_m
    }

    /// Mutable depth values (for noise models and masking).
    pub fn depth_m_mut(&mut self) -> &mut [f32] {
        &mut self.depth_m
    }

    /// Labels, row-major, if the source has them.
    pub fn labels(&self) -> Option<&[u16]> {
        self.labels.as_deref()
    }

    /// Whether a depth value is a measurement.
    #[inline]
    pub fn is_valid_depth(d: f32) -> bool {
        d.is_finite() && d > 0.0
    }

    /// Number of valid pixels.
    pub fn valid_pixel_count(&self) -> usize {
        self.depth_m
            .iter()
            .filter(|d| Self::is_valid_depth(**d))
            .count()
    }
}
