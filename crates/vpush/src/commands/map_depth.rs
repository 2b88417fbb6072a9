//! `vpush map-depth`: a map from real depth images. A directory of 16-bit depth PNGs, the camera's intrinsics
//! and one pose per image go through the same integration as `vpush map`, into the same pictures and report
//! (without the comparison with a true map, which a real scene does not have).
//!
//! The files, as `vpush map` writes them beside its depth images, so its output maps again:
//! - `intrinsics.json`: `{"width": 640, "height": 480, "fx": .., "fy": .., "cx": .., "cy": .., "depth_scale_m": 0.001}`
//!   (pixel centres at `u + 0.5`; `depth_scale_m` is metres per PNG unit: 0.001 for millimetres, 0.0002 for
//!   TUM RGB-D).
//! - `poses.txt`: one line per image, `IMAGE tx ty tz qx qy qz qw` (TUM RGB-D's trajectory format with the
//!   image's file name, or its timestamp for `TIMESTAMP.png`, first): `world_from_camera` of the optical frame
//!   (x right, y down, z forward), metres; `#` starts a comment.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use glam::{Affine3A, Quat, Vec3};
use serde::{Deserialize, Serialize};
use vpush_map::{export::load_depth_png, PinholeIntrinsics, StateCounts, UnknownRegion};

use crate::config::VpushConfig;
use crate::input::read_bounded;
use crate::output::{claim_output, write_atomically, write_config_and_report};
use crate::GIT_REV;

/// Largest intrinsics or poses file read.
const MAX_TEXT_FILE_BYTES: u64 = 16 << 20;

/// Arguments of `vpush map-depth`.
#[derive(Debug, Args)]
pub struct MapDepthArgs {
    /// Directory of the depth images.
    pub dir: PathBuf,
    /// The camera's intrinsics [default: DIR/intrinsics.json]
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// One pose per image [default: DIR/poses.txt]
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// TOML configuration over the embedded defaults (the map's settings; the shelf sets the board and region).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/map-depth")]
    pub out: PathBuf,
}

/// `intrinsics.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsFile {
    /// The pinhole model.
    #[serde(flatten)]
    pub pinhole: PinholeIntrinsics,
    /// Metres per unit of the depth PNGs.
    pub depth_scale_m: f32,
}

/// One line of `poses.txt`.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseLine {
    /// The depth image, relative to the directory.
    pub image: String,
    /// `world_from_camera` of the optical frame.
    pub world_from_camera: Affine3A,
}

/// Writes `intrinsics.json` and `poses.txt` for images `depth_<i>_mm.png` taken from `world_from_camera[i]`:
/// what `vpush map` leaves beside its depth images.
pub fn write_camera_files(
    dir: &Path,
    pinhole: PinholeIntrinsics,
    world_from_camera: &[Affine3A],
) -> Result<()> {
    let intrinsics = IntrinsicsFile {
        pinhole,
        depth_scale_m: 0.001,
    };
    write_atomically(
        &dir.join("intrinsics.json"),
        &serde_json::to_string_pretty(&intrinsics)?,
    )?;
    let mut poses = String::from("# image tx ty tz qx qy qz qw: world_from_camera of the optical frame (x right, y down, z forward), metres\n");
    for (i, pose) in world_from_camera.iter().enumerate() {
        let (_, q, t) = pose.to_scale_rotation_translation();
        poses.push_str(&format!(
            "depth_{i}_mm.png {} {} {} {} {} {} {}\n",
            t.x, t.y, t.z, q.x, q.y, q.z, q.w
        ));
    }
    write_atomically(&dir.join("poses.txt"), &poses)
}

/// Parses `poses.txt`.
fn read_poses(path: &Path) -> Result<Vec<PoseLine>> {
    let text = read_bounded(path, MAX_TEXT_FILE_BYTES, "poses")?;
    let mut poses = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let bad = || {
            format!(
                "{} line {}: expected 'IMAGE tx ty tz qx qy qz qw', got '{line}'",
                path.display(),
                n + 1
            )
        };
        if fields.len() != 8 {
            bail!(bad());
        }
        let v: Vec<f32> = fields[1..]
            .iter()
            .map(|f| f.parse::<f32>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .with_context(bad)?;
        let q = Quat::from_xyzw(v[3], v[4], v[5], v[6]);
        if (q.length() - 1.0).abs() > 1e-3 {
            bail!(
                "{}: the quaternion is not of unit length ({})",
                bad(),
                q.length()
            );
        }
        let image = if fields[0].ends_with(".png") {
            fields[0].to_string()
        } else {
            format!("{}.png", fields[0])
        };
        poses.push(PoseLine {
            image,
            world_from_camera: Affine3A::from_rotation_translation(
                q.normalize(),
                Vec3::new(v[0], v[1], v[2]),
            ),
        });
    }
    if poses.is_empty() {
        bail!("{}: no poses", path.display());
    }
    Ok(poses)
}

/// What `report.json` holds.
#[derive(Serialize)]
struct DepthMapReport<'a> {
    git_rev: &'static str,
    config: &'a VpushConfig,
    images: Vec<String>,
    coverage: f32,
    entropy: f32,
    state_counts: StateCounts,
    largest_unknown_region: Option<UnknownRegion>,
    /// Valid pixels and cells observed per image.
    valid_pixels: Vec<usize>,
    observed_cells: Vec<usize>,
}

/// Runs `vpush map-depth`.
pub fn run(args: &MapDepthArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let intrinsics_path = args
        .intrinsics
        .clone()
        .unwrap_or_else(|| args.dir.join("intrinsics.json"));
    let intrinsics: IntrinsicsFile = serde_json::from_str(&read_bounded(
        &intrinsics_path,
        MAX_TEXT_FILE_BYTES,
        "intrinsics",
    )?)
    .with_context(|| {
        format!(
            "{}: not an intrinsics file (width, height, fx, fy, cx, cy, depth_scale_m)",
            intrinsics_path.display()
        )
    })?;
    intrinsics
        .pinhole
        .validate()
        .with_context(|| intrinsics_path.display().to_string())?;
    let poses = read_poses(
        &args
            .poses
            .clone()
            .unwrap_or_else(|| args.dir.join("poses.txt")),
    )?;
    let _claim = claim_output(&args.out)?;
    let mut map = config.setup()?.new_map()?;
    let (mut valid_pixels, mut observed_cells) = (Vec::new(), Vec::new());
    for pose in &poses {
        let path = args.dir.join(&pose.image);
        let image = load_depth_png(&path, intrinsics.depth_scale_m)?;
        if (image.width(), image.height()) != (intrinsics.pinhole.width, intrinsics.pinhole.height)
        {
            bail!(
                "{}: {} x {} pixels, the intrinsics say {} x {}",
                path.display(),
                image.width(),
                image.height(),
                intrinsics.pinhole.width,
                intrinsics.pinhole.height
            );
        }
        let stats = map
            .integrate(&image, &intrinsics.pinhole, &pose.world_from_camera)
            .with_context(|| path.display().to_string())?;
        valid_pixels.push(stats.valid_pixels);
        observed_cells.push(stats.observed_cells);
    }
    let report = DepthMapReport {
        git_rev: GIT_REV,
        config: &config,
        images: poses.iter().map(|p| p.image.clone()).collect(),
        coverage: map.coverage(),
        entropy: map.entropy(),
        state_counts: map.state_counts(),
        largest_unknown_region: map.largest_unknown_region(),
        valid_pixels,
        observed_cells,
    };
    write_config_and_report(&args.out, &config, &report)?;
    crate::commands::map_files::write_map_formats(&args.out, &map, &config.ros)?;
    println!(
        "vpush map-depth: {} images from {}: coverage {:.1} %, h(M) {:.4}",
        poses.len(),
        args.dir.display(),
        100.0 * report.coverage,
        report.entropy
    );
    println!(
        "wrote {}: {}, config.toml, report.json",
        args.out.display(),
        crate::commands::map_files::MAP_FORMAT_FILES
    );
    Ok(())
}
