//! Depth images as files: the 16-bit millimetre PNG depth cameras write, written atomically. (Pictures of maps
//! for people are `vpush-plot`'s.)

use std::path::Path;

use crate::{DepthImage, MapError};

/// Loads a 16-bit depth PNG (a RealSense or TUM RGB-D frame, or one `save_depth_png_mm` wrote) whose unit is
/// `metres_per_unit` (0.001 for millimetres, 0.0002 for TUM's 5000 per metre); 0 is "no measurement".
pub fn load_depth_png(path: &Path, metres_per_unit: f32) -> Result<DepthImage, MapError> {
    let bad = |why: String| MapError::InvalidDepthImage(format!("{}: {why}", path.display()));
    let decoded = image::open(path).map_err(|e| bad(e.to_string()))?;
    let png = match decoded {
        image::DynamicImage::ImageLuma16(png) => png,
        other => {
            return Err(bad(format!(
                "a depth image must be a one-channel 16-bit PNG, not {:?}",
                other.color()
            )))
        }
    };
    if !(metres_per_unit > 0.0 && metres_per_unit.is_finite()) {
        return Err(bad(format!("depth scale {metres_per_unit} m per unit")));
    }
    // 0 means "no measurement", as cameras and `save_depth_png_mm` write it; integration skips it.
    let depth = png
        .pixels()
        .map(|p| f32::from(p.0[0]) * metres_per_unit)
        .collect();
    DepthImage::new(png.width(), png.height(), depth, None)
}

/// Writes a depth image as a 16-bit PNG in millimetres, 0 where invalid (the usual depth-camera format, what
/// `load_depth_png` reads).
pub fn save_depth_png_mm(image: &DepthImage, path: &Path) -> Result<(), MapError> {
    let data: Vec<u16> = image
        .depth_m()
        .iter()
        .map(|d| {
            if DepthImage::is_valid_depth(*d) {
                (d * 1000.0).round().clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    let buffer = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
        image.width(),
        image.height(),
        data,
    )
    .ok_or_else(|| MapError::InvalidDepthImage("buffer size does not match".into()))?;
    write_png_atomically(&buffer, path)
}

/// Encodes an image as PNG in memory, then writes it durably under a unique temporary name and renames it
/// into place: a killed run never leaves a torn or empty picture under the final name.
pub fn write_png_atomically<P, C>(
    image: &image::ImageBuffer<P, C>,
    path: &Path,
) -> Result<(), MapError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let io_error = |message: String| MapError::Io {
        path: path.display().to_string(),
        message,
    };
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| io_error(e.to_string()))?;
    vpush_core::write_atomically(path, bytes.get_ref()).map_err(|e| io_error(e.to_string()))
}
