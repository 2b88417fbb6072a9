//! `vpush map --bag`: the map of a robot's recording. A rosbag2 recording in MCAP (a directory or its `.mcap`)
//! with depth images, the camera's info and the transforms; every depth frame is integrated with the camera's
//! pose at its stamp, and the outputs are those of `vpush map` (but for what only a simulation knows: the
//! scene, the labels of objects, the truth).

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use vpush_map::{StateCounts, UnknownRegion};
use vpush_ros::bag::{read_bag_bytes, read_depth_frames};
use vpush_ros::RosConfig;

use crate::commands::map_files::{write_map_formats, MAP_FORMAT_FILES};
use crate::config::VpushConfig;
use crate::output::{claim_output, write_config_and_report};
use crate::GIT_REV;

/// What `report.json` holds for a recording.
#[derive(Serialize)]
struct BagReport<'a> {
    bag: String,
    git_rev: &'static str,
    config: &'a VpushConfig,
    topics: &'a RosConfig,
    frames: usize,
    coverage: f32,
    entropy: f32,
    state_counts: StateCounts,
    largest_unknown_region: Option<UnknownRegion>,
    /// Per frame: its stamp (seconds), frame, valid pixels and cells observed.
    per_frame: Vec<FrameReport>,
    surface_points: usize,
}

#[derive(Serialize)]
struct FrameReport {
    stamp_s: f64,
    frame_id: String,
    valid_pixels: usize,
    observed_cells: usize,
}

/// Maps the recording at `bag` with the topics and frames of `config.ros`, into `out`.
pub fn run(bag: &Path, config: &VpushConfig, out: &Path) -> Result<()> {
    let topics = &config.ros;
    let bytes = read_bag_bytes(bag).with_context(|| format!("--bag {}", bag.display()))?;
    let frames =
        read_depth_frames(&bytes, topics).with_context(|| format!("--bag {}", bag.display()))?;
    if frames.is_empty() {
        bail!(
            "--bag {}: no depth frames on {}",
            bag.display(),
            topics.depth_topic
        );
    }
    let _claim = claim_output(out)?;
    let mut map = config.setup()?.new_map()?;
    let mut per_frame = Vec::with_capacity(frames.len());
    for f in &frames {
        let stats = map
            .integrate(&f.image, &f.intrinsics, &f.world_from_camera)
            .with_context(|| format!("frame at {:.6} s", f.stamp.seconds()))?;
        per_frame.push(FrameReport {
            stamp_s: f.stamp.seconds(),
            frame_id: f.frame_id.clone(),
            valid_pixels: stats.valid_pixels,
            observed_cells: stats.observed_cells,
        });
    }
    let surface_points = write_map_formats(out, &map, topics)?;
    let report = BagReport {
        bag: bag.display().to_string(),
        git_rev: GIT_REV,
        config,
        topics,
        frames: frames.len(),
        coverage: map.coverage(),
        entropy: map.entropy(),
        state_counts: map.state_counts(),
        largest_unknown_region: map.largest_unknown_region(),
        per_frame,
        surface_points,
    };
    write_config_and_report(out, config, &report)?;
    println!(
        "vpush map --bag {}: {} depth frames on {}: coverage {:.1} %, h(M) {:.4}",
        bag.display(),
        frames.len(),
        topics.depth_topic,
        100.0 * report.coverage,
        report.entropy
    );
    println!(
        "wrote {}: {MAP_FORMAT_FILES}, config.toml, report.json",
        out.display()
    );
    Ok(())
}
