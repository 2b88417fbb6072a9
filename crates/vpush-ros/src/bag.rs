//! rosbag2 recordings in MCAP: the depth frames of a recording, each with its camera's intrinsics and its
//! `world_from_camera` pose from the transforms at its stamp, ready to integrate.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use glam::Affine3A;
use serde::{Deserialize, Serialize};
use vpush_map::{DepthImage, PinholeIntrinsics};

use crate::convert::{depth_of, intrinsics_of, rigid_of_rotation};
use crate::msgs::{CameraInfo, Image, RosMessage, TfMessage, Time};
use crate::tf::TfBuffer;
use crate::RosError;

/// Largest recording read into memory.
const MAX_BAG_BYTES: u64 = 8 << 30;

/// Where a robot's depth frames and poses are, in a recording or live (`[ros]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BagTopics {
    /// The `sensor_msgs/Image` depth topic (16UC1 millimetres or 32FC1 metres, rectified).
    pub depth_topic: String,
    /// The `sensor_msgs/CameraInfo` of the depth camera.
    pub camera_info_topic: String,
    /// The frame the map is in: the root of the arm's transform tree, or any frame in it.
    pub world_frame: String,
    /// Largest gap between a frame's stamp and a transform when it cannot be interpolated, seconds.
    pub tf_tolerance_s: f64,
    /// Metres per unit of a 16-bit depth image.
    pub depth_scale_m: f32,
}

impl Default for BagTopics {
    /// The topics of the RealSense ROS 2 driver's depth stream, in a tree rooted at `world`.
    fn default() -> Self {
        Self {
            depth_topic: "/camera/depth/image_rect_raw".into(),
            camera_info_topic: "/camera/depth/camera_info".into(),
            world_frame: "world".into(),
            tf_tolerance_s: 0.02,
            depth_scale_m: 0.001,
        }
    }
}

impl BagTopics {
    /// Checks the values: topics and the frame are names, the tolerance and the scale are positive.
    pub fn validate(&self) -> Result<(), RosError> {
        for (name, value) in [
            ("ros.depth_topic", &self.depth_topic),
            ("ros.camera_info_topic", &self.camera_info_topic),
            ("ros.world_frame", &self.world_frame),
        ] {
            if value.trim().is_empty() {
                return Err(RosError::Recording(format!("{name} is empty")));
            }
        }
        vpush_core::setting::check("ros.tf_tolerance_s", self.tf_tolerance_s, 0.0, 10.0)?;
        vpush_core::setting::check("ros.depth_scale_m", self.depth_scale_m, 1e-6, 1.0)?;
        Ok(())
    }
}

/// One depth frame of a recording.
#[derive(Clone, Debug)]
pub struct BagFrame {
    /// Its stamp.
    pub stamp: Time,
    /// The camera's optical frame.
    pub frame_id: String,
    /// Depth, metres.
    pub image: DepthImage,
    /// The camera's intrinsics.
    pub intrinsics: PinholeIntrinsics,
    /// The camera's pose in the world frame at the stamp.
    pub world_from_camera: Affine3A,
}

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
/// at or before it on `topics.camera_info_topic`, the first one for frames before any) and pose.
pub fn read_depth_frames(bytes: &[u8], topics: &BagTopics) -> Result<Vec<BagFrame>, RosError> {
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
        } else if topic == topics.camera_info_topic {
            check_type(topic, schema, CameraInfo::TYPE)?;
            infos.push(CameraInfo::from_cdr(&message.data)?);
        } else if topic == topics.depth_topic {
            check_type(topic, schema, Image::TYPE)?;
            images.push(Image::from_cdr(&message.data)?);
        }
    }
    let listed = seen.iter().cloned().collect::<Vec<_>>().join(", ");
    for want in [&topics.depth_topic, &topics.camera_info_topic] {
        if !seen.contains(want.as_str()) {
            return Err(RosError::Recording(format!(
                "the recording has no topic {want} (its topics: {listed})"
            )));
        }
    }
    let tolerance = (topics.tf_tolerance_s.max(0.0) * 1e9) as u64;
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
                    topic: topics.camera_info_topic.clone(),
                    why: "no camera info".into(),
                })?;
            let intrinsics = intrinsics_of(info, &topics.camera_info_topic)?;
            if (intrinsics.width, intrinsics.height) != (image.width, image.height) {
                return Err(RosError::Topic {
                    topic: topics.depth_topic.clone(),
                    why: format!(
                        "a {} x {} frame, but the camera info is {} x {}",
                        image.width, image.height, intrinsics.width, intrinsics.height
                    ),
                });
            }
            let pose = tf.lookup(
                &topics.world_frame,
                &image.header.frame_id,
                stamp,
                tolerance,
            )?;
            Ok(BagFrame {
                stamp: image.header.stamp,
                frame_id: image.header.frame_id.clone(),
                image: depth_of(image, topics.depth_scale_m, &topics.depth_topic)?,
                intrinsics,
                world_from_camera: rigid_of_rotation(pose.rotation, pose.translation),
            })
        })
        .collect()
}
