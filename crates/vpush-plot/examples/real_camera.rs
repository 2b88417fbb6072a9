//! Feeding a map from a real depth camera: a 16-bit millimetre PNG (the format RealSense tools write), the
//! camera's intrinsics and its pose, and no simulator.
//!
//! ```text
//! cargo run -p vpush-plot --example real_camera -- depth_mm.png   # or no argument for a synthetic frame
//! ```

use glam::{Affine3A, Mat3, Vec3};
use vpush_map::{DepthImage, MapConfig, OccupancyHeightMap, PinholeIntrinsics};
use vpush_plot::map_pictures;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let intrinsics = PinholeIntrinsics::from_vertical_fov(640, 480, 58f32.to_radians())?;
    let depth = match std::env::args().nth(1) {
        Some(path) => {
            let png = image::open(&path)?.into_luma16();
            if png.width() != intrinsics.width || png.height() != intrinsics.height {
                return Err(format!(
                    "{path} is {} x {}, the intrinsics are 640 x 480",
                    png.width(),
                    png.height()
                )
                .into());
            }
            // 0 means "no measurement", as the camera writes it; integration skips it.
            png.pixels().map(|p| f32::from(p.0[0]) / 1000.0).collect()
        }
        // A synthetic frame: the board 36.5 cm below a downward-looking camera.
        None => vec![0.365; intrinsics.pixel_count()],
    };
    let frame = DepthImage::new(intrinsics.width, intrinsics.height, depth, None)?;
    // The camera 28 cm above the middle of the board, looking straight down (optical x along world +x).
    let world_from_camera = Affine3A::from_mat3_translation(
        Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z),
        Vec3::new(0.0, 0.9, 1.28),
    );
    let mut map = OccupancyHeightMap::new(MapConfig::default())?;
    let stats = map.integrate(&frame, &intrinsics, &world_from_camera)?;
    println!(
        "{} valid pixels, {} cells observed, coverage {:.1} %",
        stats.valid_pixels,
        stats.observed_cells,
        100.0 * map.coverage()
    );
    let out = std::env::temp_dir().join("vpush-real-camera-occupancy.png");
    map_pictures::occupancy_picture(&map).save_png(&out)?;
    println!("wrote {}", out.display());
    Ok(())
}
