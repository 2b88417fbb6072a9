//! rosbag2 recordings in MCAP: the depth frames of a recording, each with its camera's intrinsics and its
//! `world_from_camera` pose from the transforms at its stamp, ready to integrate.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::config::RosConfig;
use crate::frames::{depth_frame, DepthFrame};
use crate::msgs::{CameraInfo, Image, RosMessage, TfMessage};
use crate::tf::TfBuffer;
use crate::RosError;

/// Largest recording read into memory.
const MAX_BAG_BYTES: u64 = 8 << 30;

/// The MCAP file of a rosbag2 directory (its single `.mcap`), or the file itself.
pub fn mcap_path(path: &Path) -> Result<PathBuf, RosError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir(path)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    found.sort();
    match found.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(RosError::Recording(format!(
            "{}: a directory without an .mcap file (vpush reads rosbag2's MCAP storage)",
            path.display()
        ))),
        many => Err(RosError::Recording(format!(
            "{}: {} .mcap files; pass the one to read",
            path.display(),
            many.len()
        ))),
    }
}

/// Reads a recording (a file or a rosbag2 directory) into memory, bounded.
pub fn read_bag_bytes(path: &Path) -> Result<Vec<u8>, RosError> {
    let file = mcap_path(path)?;
    let len = std::fs::metadata(&file)
        .map_err(|e| RosError::Recording(format!("cannot read {}: {e}", file.display())))?
        .len();
    if len > MAX_BAG_BYTES {
        return Err(RosError::Recording(format!(
            "{} has {len} bytes, more than the {MAX_BAG_BYTES} read at once",
            file.display()
        )));
    }
    Ok(std::fs::read(&file)?)
}

fn check_type(topic: &str, schema: Option<&str>, want: &str) -> Result<(), RosError> {
    match schema {
        Some(s) if s == want || s.replace("/msg/", "/") == want.replace("/msg/", "/") => Ok(()),
        other => Err(RosError::Topic {
            topic: topic.to_string(),
            why: format!("type {}, expected {want}", other.unwrap_or("unknown")),
        }),
    }
}

/// The depth frames of an MCAP recording, in log order, each with its intrinsics (the latest camera info stamped
/// at or before it on `config.camera_info_topic`, the first one for frames before any) and pose.
pub fn read_depth_frames(bytes: &[u8], config: &RosConfig) -> Result<Vec<DepthFrame>, RosError> {
    let mut tf = TfBuffer::new();
    let mut infos: Vec<CameraInfo> = Vec::new();
    let mut images: Vec<Image> = Vec::new();
    let mut seen = BTreeSet::new();
    for message in mcap::MessageStream::new(bytes)? {
        let message = message?;
        let topic = message.channel.topic.as_str();
        seen.insert(topic.to_string());
        let schema = message.channel.schema.as_ref().map(|s| s.name.as_str());
        if topic == "/tf" || topic == "/tf_static" {
            check_type(topic, schema, TfMessage::TYPE)?;
            tf.add(&TfMessage::from_cdr(&message.data)?, topic == "/tf_static")?;
        } else if topic == config.camera_info_topic {
            check_type(topic, schema, CameraInfo::TYPE)?;
            infos.push(CameraInfo::from_cdr(&message.data)?);
        } else if topic == config.depth_topic {
            check_type(topic, schema, Image::TYPE)?;
            images.push(Image::from_cdr(&message.data)?);
        }
    }
    let listed = seen.iter().cloned().collect::<Vec<_>>().join(", ");
    for want in [&config.depth_topic, &config.camera_info_topic] {
        if !seen.contains(want.as_str()) {
            return Err(RosError::Recording(format!(
                "the recording has no topic {want} (its topics: {listed})"
            )));
        }
    }
    images
        .iter()
        .map(|image| {
            let stamp = image.header.stamp.nanos();
            let info = infos
                .iter()
                .rev()
                .find(|i| i.header.stamp.nanos() <= stamp)
                .or(infos.first())
                .ok_or_else(|| RosError::Topic {
                    topic: config.camera_info_topic.clone(),
                    why: "no camera info".into(),
                })?;
            depth_frame(image, info, &mut tf, config)
        })
        .collect()
}
