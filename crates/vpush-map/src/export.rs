//! Depth images and maps as files: the 16-bit millimetre PNG depth cameras write, the map as NPZ for numpy and
//! its surfaces as a PLY point cloud, each written atomically. (Pictures of maps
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

/// One array of an NPZ file: its name, shape and little-endian data with numpy's dtype string.
struct NpyArray<'a> {
    name: &'a str,
    shape: Vec<usize>,
    descr: &'static str,
    data: Vec<u8>,
}

/// The `.npy` bytes of an array (format version 1.0: magic, header length, a Python dict literal padded to
/// 64 bytes, the data in C order).
fn npy_bytes(array: &NpyArray<'_>) -> Vec<u8> {
    let shape = match array.shape.as_slice() {
        [n] => format!("({n},)"),
        dims => format!(
            "({})",
            dims.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}",
        array.descr
    );
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.div_ceil(64) * 64 - unpadded));
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    out.extend(&array.data);
    out
}

/// A ZIP archive of stored (uncompressed) files, what `numpy.load` reads as an NPZ.
fn stored_zip(files: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in files {
        let crc = vpush_core::checksum::crc32(data);
        let offset = out.len() as u32;
        let size = data.len() as u32;
        let entry = |signature: u32, central_entry: bool| {
            let mut h = Vec::new();
            h.extend(signature.to_le_bytes());
            if central_entry {
                h.extend(20u16.to_le_bytes()); // made by
            }
            h.extend(20u16.to_le_bytes()); // version needed
            h.extend([0u8; 6]); // flags, method (stored), time
            h.extend(0x21u16.to_le_bytes()); // date: 1980-01-01
            h.extend(crc.to_le_bytes());
            h.extend(size.to_le_bytes());
            h.extend(size.to_le_bytes());
            h.extend((name.len() as u16).to_le_bytes());
            h.extend(0u16.to_le_bytes()); // extra
            if central_entry {
                h.extend([0u8; 6]); // comment length, disk, internal attributes
                h.extend(0u32.to_le_bytes()); // external attributes
                h.extend(offset.to_le_bytes());
            }
            h.extend(name.as_bytes());
            h
        };
        out.extend(entry(0x0403_4b50, false));
        out.extend(data);
        central.extend(entry(0x0201_4b50, true));
    }
    let central_offset = out.len() as u32;
    let count = files.len() as u16;
    out.extend(&central);
    out.extend(0x0605_4b50u32.to_le_bytes());
    out.extend([0u8; 4]);
    out.extend(count.to_le_bytes());
    out.extend(count.to_le_bytes());
    out.extend((central.len() as u32).to_le_bytes());
    out.extend(central_offset.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    out
}

fn bytes_of<T: Copy>(values: &[T], to_le: impl Fn(T) -> Vec<u8>) -> Vec<u8> {
    values.iter().flat_map(|v| to_le(*v)).collect()
}

/// The map as an NPZ file (`numpy.load`): every layer as a (rows, cols) array, rows along world y and columns
/// along world x (`log_odds`, `probability`, `state`: 0 unknown 1 free 2 occupied 3 uncertain, `height_m` above
/// the board with NaN where never observed, `labels`, `observations`), and the geometry (`cell_size_m`,
/// `origin_xy_m`: the outer corner of cell (0, 0), `board_top_z_m`, `evaluation_rows_cols`: first and one
/// past the last row and column of the evaluation region). Written atomically.
pub fn save_map_npz(map: &crate::OccupancyHeightMap, path: &Path) -> Result<(), MapError> {
    use crate::CellState;
    let g = map.grid();
    let shape = vec![g.rows, g.cols];
    let n = g.cell_count();
    let states: Vec<u8> = (0..n)
        .map(|i| match map.state_at(i) {
            CellState::Unknown => 0,
            CellState::Free => 1,
            CellState::Occupied => 2,
            CellState::Uncertain => 3,
        })
        .collect();
    let r = map.evaluation_region();
    let region = [r.row_begin, r.row_end, r.col_begin, r.col_end].map(|v| v as i64);
    let f32s = |v: &[f32]| bytes_of(v, |x: f32| x.to_le_bytes().to_vec());
    let u16s = |v: &[u16]| bytes_of(v, |x: u16| x.to_le_bytes().to_vec());
    let arrays = [
        NpyArray {
            name: "log_odds",
            shape: shape.clone(),
            descr: "<f4",
            data: f32s(map.log_odds()),
        },
        NpyArray {
            name: "probability",
            shape: shape.clone(),
            descr: "<f4",
            data: f32s(&map.probability_layer()),
        },
        NpyArray {
            name: "state",
            shape: shape.clone(),
            descr: "|u1",
            data: states,
        },
        NpyArray {
            name: "height_m",
            shape: shape.clone(),
            descr: "<f4",
            data: f32s(map.height_m()),
        },
        NpyArray {
            name: "labels",
            shape: shape.clone(),
            descr: "<u2",
            data: u16s(map.labels()),
        },
        NpyArray {
            name: "observations",
            shape,
            descr: "<u2",
            data: u16s(map.observation_counts()),
        },
        NpyArray {
            name: "cell_size_m",
            shape: vec![1],
            descr: "<f4",
            data: f32s(&[g.cell_size_m]),
        },
        NpyArray {
            name: "origin_xy_m",
            shape: vec![2],
            descr: "<f4",
            data: f32s(&[g.x_min_m, g.y_min_m]),
        },
        NpyArray {
            name: "board_top_z_m",
            shape: vec![1],
            descr: "<f4",
            data: f32s(&[map.config().board_top_z_m]),
        },
        NpyArray {
            name: "evaluation_rows_cols",
            shape: vec![4],
            descr: "<i8",
            data: bytes_of(&region, |x: i64| x.to_le_bytes().to_vec()),
        },
    ];
    let files: Vec<(String, Vec<u8>)> = arrays
        .iter()
        .map(|a| (format!("{}.npy", a.name), npy_bytes(a)))
        .collect();
    vpush_core::write_atomically(path, &stored_zip(&files)).map_err(|e| MapError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// The observed occupied surfaces as a binary PLY point cloud: one vertex per occupied cell at its centre and
/// the top of what was seen there (world frame, metres), with its label. Returns the number of points.
pub fn save_surface_ply(map: &crate::OccupancyHeightMap, path: &Path) -> Result<usize, MapError> {
    let g = map.grid();
    let board = map.config().board_top_z_m;
    let mut body = Vec::new();
    let mut count = 0usize;
    for row in 0..g.rows {
        for col in 0..g.cols {
            let i = g.index(row, col);
            let h = map.height_m()[i];
            if map.state_at(i) != crate::CellState::Occupied || !h.is_finite() {
                continue;
            }
            let [x, y] = g.cell_centre(row, col);
            for v in [x, y, board + h] {
                body.extend(v.to_le_bytes());
            }
            body.extend(map.labels()[i].to_le_bytes());
            count += 1;
        }
    }
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment vpush: observed occupied cells of the map, world frame, metres\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty ushort label\nend_header\n"
    );
    let mut bytes = header.into_bytes();
    bytes.extend(body);
    vpush_core::write_atomically(path, &bytes).map_err(|e| MapError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(count)
}
