//! The map and the camera as ROS messages, and back: the map as `grid_map_msgs/GridMap` and
//! `nav_msgs/OccupancyGrid`, depth frames as `sensor_msgs/Image`, intrinsics as `sensor_msgs/CameraInfo`, poses as
//! `geometry_msgs/Pose`.
//!
//! grid_map's conventions (grid_map_core): the map's position is its centre; the buffer's index (0, 0) is the
//! (+x, +y) corner, the row index grows towards -x and the column index towards -y; each layer is an Eigen
//! matrix stored column-major, so the message's layout is `column_index` (outer) then `row_index`, and the
//! value of buffer cell (i, j) is `data[j * size_x + i]`. NaN is an unknown cell.

use glam::{Affine3A, DQuat, DVec3};
use vpush_map::{DepthImage, OccupancyHeightMap, PinholeIntrinsics, LABEL_NONE};

use crate::msgs::{
    ArrayDimension, CameraInfo, Float32MultiArray, GridMap, Header, Image, OccupancyGrid, Pose,
};
use crate::RosError;

/// The layers of the published grid map.
pub const GRID_MAP_LAYERS: [&str; 3] = ["occupancy", "elevation", "label"];

/// A rigid transform as a ROS pose. The quaternion is computed in double precision, so that the round trip
/// through [`rigid_of_rotation`] changes the rotation matrix by no more than float rounding.
pub fn pose_of(transform: &Affine3A) -> Pose {
    let m = glam::Mat3::from(transform.matrix3).as_dmat3();
    let q = DQuat::from_mat3(&m).normalize();
    let t = transform.translation;
    Pose {
        position: [f64::from(t.x), f64::from(t.y), f64::from(t.z)],
        orientation: [q.x, q.y, q.z, q.w],
    }
}

/// A rotation and translation in double precision as the single-precision affine the map takes, the matrix
/// built in double precision.
pub fn rigid_of_rotation(rotation: DQuat, translation: DVec3) -> Affine3A {
    Affine3A::from_mat3_translation(
        glam::DMat3::from_quat(rotation.normalize()).as_mat3(),
        translation.as_vec3(),
    )
}

/// A ROS pose as a rigid transform; the quaternion is normalised, and one that is zero or not finite is an
/// error.
pub fn transform_of(pose: &Pose, what: &str) -> Result<Affine3A, RosError> {
    let [x, y, z, w] = pose.orientation;
    let q = DQuat::from_xyzw(x, y, z, w);
    let t = DVec3::from_array(pose.position);
    if !(q.is_finite() && t.is_finite()) || q.length() < 1e-6 {
        return Err(RosError::Recording(format!(
            "{what}: a pose with a zero or non-finite rotation or translation"
        )));
    }
    Ok(rigid_of_rotation(q, t))
}

/// The buffer index of grid_map for a map cell.
fn buffer_index(map: &OccupancyHeightMap, row: usize, col: usize) -> usize {
    let g = map.grid();
    let (i, j) = (g.cols - 1 - col, g.rows - 1 - row);
    j * g.cols + i
}

/// The map as a grid map in `frame` (the world frame of the map): layers `occupancy` (probability, NaN where
/// unknown), `elevation` (the top of what was seen, metres in the frame: board top plus height) and `label`.
pub fn grid_map_of(map: &OccupancyHeightMap, header: Header) -> GridMap {
    let g = map.grid();
    let n = g.cell_count();
    let mut layers = vec![vec![f32::NAN; n]; GRID_MAP_LAYERS.len()];
    let board = map.config().board_top_z_m;
    for row in 0..g.rows {
        for col in 0..g.cols {
            let cell = g.index(row, col);
            if map.counts_as_unknown(cell) {
                continue;
            }
            let b = buffer_index(map, row, col);
            layers[0][b] = map.probability_at(cell);
            let h = map.height_m()[cell];
            if h.is_finite() {
                layers[1][b] = board + h;
            }
            let label = map.labels()[cell];
            if label != LABEL_NONE {
                layers[2][b] = f32::from(label);
            }
        }
    }
    let (size_x, size_y) = (g.cols as u32, g.rows as u32);
    let dim = vec![
        ArrayDimension {
            label: "column_index".into(),
            size: size_y,
            stride: size_x * size_y,
        },
        ArrayDimension {
            label: "row_index".into(),
            size: size_x,
            stride: size_x,
        },
    ];
    let cell = f64::from(g.cell_size_m);
    let (length_x, length_y) = (cell * g.cols as f64, cell * g.rows as f64);
    GridMap {
        header,
        resolution: cell,
        length_x,
        length_y,
        pose: Pose {
            position: [
                f64::from(g.x_min_m) + 0.5 * length_x,
                f64::from(g.y_min_m) + 0.5 * length_y,
                0.0,
            ],
            ..Pose::default()
        },
        layers: GRID_MAP_LAYERS.iter().map(|s| s.to_string()).collect(),
        basic_layers: vec!["occupancy".into()],
        data: layers
            .into_iter()
            .map(|data| Float32MultiArray {
                dim: dim.clone(),
                data_offset: 0,
                data,
            })
            .collect(),
        outer_start_index: 0,
        inner_start_index: 0,
    }
}

/// The map as an occupancy grid: cell (row, col) at `data[row * cols + col]` from the corner at the grid's
/// (x min, y min), percent occupied, -1 where unknown.
pub fn occupancy_grid_of(map: &OccupancyHeightMap, header: Header) -> OccupancyGrid {
    let g = map.grid();
    let data = (0..g.cell_count())
        .map(|i| {
            if map.counts_as_unknown(i) {
                -1
            } else {
                (100.0 * map.probability_at(i)).round().clamp(0.0, 100.0) as i8
            }
        })
        .collect();
    OccupancyGrid {
        map_load_time: header.stamp,
        header,
        resolution: g.cell_size_m,
        width: g.cols as u32,
        height: g.rows as u32,
        origin: Pose {
            position: [f64::from(g.x_min_m), f64::from(g.y_min_m), 0.0],
            ..Pose::default()
        },
        data,
    }
}

/// How depth is encoded in an image message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthEncoding {
    /// `32FC1`: metres as float32 (NaN: no measurement).
    Metres32F,
    /// `16UC1`: millimetres (0: no measurement), as a RealSense publishes depth.
    Millimetres16U,
}

/// A depth frame as an image message.
pub fn image_of(image: &DepthImage, header: Header, encoding: DepthEncoding) -> Image {
    let (w, h) = (image.width(), image.height());
    let (name, bytes_per_pixel, data): (&str, u32, Vec<u8>) = match encoding {
        DepthEncoding::Metres32F => (
            "32FC1",
            4,
            image
                .depth_m()
                .iter()
                .flat_map(|d| {
                    let v = if DepthImage::is_valid_depth(*d) {
                        *d
                    } else {
                        f32::NAN
                    };
                    v.to_le_bytes()
                })
                .collect(),
        ),
        DepthEncoding::Millimetres16U => (
            "16UC1",
            2,
            image
                .depth_m()
                .iter()
                .flat_map(|d| {
                    let mm = if DepthImage::is_valid_depth(*d) {
                        (d * 1000.0).round().clamp(0.0, 65535.0) as u16
                    } else {
                        0
                    };
                    mm.to_le_bytes()
                })
                .collect(),
        ),
    };
    Image {
        header,
        height: h,
        width: w,
        encoding: name.into(),
        is_bigendian: 0,
        step: w * bytes_per_pixel,
        data,
    }
}

/// The depth of an image message in metres: `16UC1` (or `mono16`) times `depth_scale_m`, `32FC1` as it is.
pub fn depth_of(image: &Image, depth_scale_m: f32, topic: &str) -> Result<DepthImage, RosError> {
    let bad = |why: String| RosError::Topic {
        topic: topic.to_string(),
        why,
    };
    let bytes_per_pixel = match image.encoding.as_str() {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        other => {
            return Err(bad(format!(
                "image encoding '{other}' is not depth (16UC1 millimetres or 32FC1 metres)"
            )))
        }
    };
    let (w, h) = (image.width as usize, image.height as usize);
    let row = w * bytes_per_pixel;
    if (image.step as usize) < row {
        return Err(bad(format!(
            "step {} is shorter than a row of {row} bytes",
            image.step
        )));
    }
    let step = image.step as usize;
    if h == 0 || w == 0 || image.data.len() < step * (h - 1) + row {
        return Err(bad(format!(
            "{w} x {h} image with step {step} needs {} bytes, has {}",
            step * h.saturating_sub(1) + row,
            image.data.len()
        )));
    }
    let mut depth = Vec::with_capacity(w * h);
    for r in 0..h {
        let pixels = &image.data[r * step..r * step + row];
        for p in pixels.chunks_exact(bytes_per_pixel) {
            let value = match (bytes_per_pixel, image.is_bigendian != 0) {
                (2, false) => f32::from(u16::from_le_bytes([p[0], p[1]])) * depth_scale_m,
                (2, true) => f32::from(u16::from_be_bytes([p[0], p[1]])) * depth_scale_m,
                (_, false) => f32::from_le_bytes([p[0], p[1], p[2], p[3]]),
                (_, true) => f32::from_be_bytes([p[0], p[1], p[2], p[3]]),
            };
            depth.push(if value > 0.0 { value } else { f32::NAN });
        }
    }
    Ok(DepthImage::new(image.width, image.height, depth, None)?)
}

/// ROS puts pixel centres at whole coordinates (OpenCV's convention), vpush at half ones (pixel u covers
/// [u, u + 1)): the principal point differs by half a pixel between the two.
const PIXEL_CENTRE: f64 = 0.5;

/// Intrinsics as a camera info without distortion.
pub fn camera_info_of(k: &PinholeIntrinsics, header: Header) -> CameraInfo {
    let (fx, fy, cx, cy) = (
        f64::from(k.fx),
        f64::from(k.fy),
        f64::from(k.cx) - PIXEL_CENTRE,
        f64::from(k.cy) - PIXEL_CENTRE,
    );
    CameraInfo {
        header,
        height: k.height,
        width: k.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..CameraInfo::default()
    }
}

/// The pinhole intrinsics of a camera info. vpush integrates rectified depth: distortion coefficients other
/// than zero are an error.
pub fn intrinsics_of(info: &CameraInfo, topic: &str) -> Result<PinholeIntrinsics, RosError> {
    if let Some(d) = info.d.iter().find(|d| d.abs() > 1e-9) {
        return Err(RosError::Topic {
            topic: topic.to_string(),
            why: format!(
                "distortion coefficient {d} ({}): vpush integrates rectified depth (publish image_rect)",
                info.distortion_model
            ),
        });
    }
    let k = PinholeIntrinsics {
        width: info.width,
        height: info.height,
        fx: info.k[0] as f32,
        fy: info.k[4] as f32,
        cx: (info.k[2] + PIXEL_CENTRE) as f32,
        cy: (info.k[5] + PIXEL_CENTRE) as f32,
    };
    k.validate().map_err(|e| RosError::Topic {
        topic: topic.to_string(),
        why: e.to_string(),
    })?;
    Ok(k)
}
