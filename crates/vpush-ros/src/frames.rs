//! Depth frames with their intrinsics and poses: one frame from its image, its camera info and the transforms
//! ([`depth_frame`], what a recording and the live node share), and the frames of a live stream as their
//! transforms arrive ([`FrameAssembler`]).

use std::collections::VecDeque;

use glam::Affine3A;
use vpush_map::{DepthImage, PinholeIntrinsics};

use crate::config::RosConfig;
use crate::convert::{depth_of, intrinsics_of, rigid_of_rotation};
use crate::msgs::{CameraInfo, Image, TfMessage, Time};
use crate::tf::TfBuffer;
use crate::RosError;

/// One depth frame, ready to integrate.
#[derive(Clone, Debug)]
pub struct DepthFrame {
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

/// The frame of `image` with the intrinsics of `info` and its pose from `tf` at its stamp.
pub fn depth_frame(
    image: &Image,
    info: &CameraInfo,
    tf: &mut TfBuffer,
    config: &RosConfig,
) -> Result<DepthFrame, RosError> {
    let intrinsics = intrinsics_of(info, &config.camera_info_topic)?;
    if (intrinsics.width, intrinsics.height) != (image.width, image.height) {
        return Err(RosError::Topic {
            topic: config.depth_topic.clone(),
            why: format!(
                "a {} x {} frame, but the camera info is {} x {}",
                image.width, image.height, intrinsics.width, intrinsics.height
            ),
        });
    }
    let pose = tf.lookup(
        &config.world_frame,
        &image.header.frame_id,
        image.header.stamp.nanos(),
        config.tf_tolerance_nanos(),
    )?;
    Ok(DepthFrame {
        stamp: image.header.stamp,
        frame_id: image.header.frame_id.clone(),
        image: depth_of(image, config.depth_scale_m, &config.depth_topic)?,
        intrinsics,
        world_from_camera: rigid_of_rotation(pose.rotation, pose.translation),
    })
}

/// How long the transform history is kept behind the newest frame, as tf2 keeps 10 s.
const TF_HISTORY_NANOS: u64 = 10_000_000_000;

/// Most frames waiting for their transforms; older ones are dropped first (a camera faster than its TF).
const MAX_WAITING_FRAMES: usize = 32;

/// The frames of a live stream: images wait until the transforms at their stamps have arrived (every moving
/// link has a transform at or after the stamp, so the pose is interpolated as a recording's would be), or until
/// they have waited `tf_wait_s`, when the pose is what the buffer holds within the tolerance, or an error.
pub struct FrameAssembler<T> {
    config: RosConfig,
    tf: TfBuffer,
    info: Option<CameraInfo>,
    waiting: VecDeque<(Image, T)>,
}

impl<T> FrameAssembler<T> {
    /// An assembler of the frames on `config`'s topics.
    pub fn new(config: &RosConfig) -> Self {
        Self {
            config: config.clone(),
            tf: TfBuffer::new(),
            info: None,
            waiting: VecDeque::new(),
        }
    }

    /// Transforms from `/tf` or (`fixed`) `/tf_static`.
    pub fn add_tf(&mut self, message: &TfMessage, fixed: bool) -> Result<(), RosError> {
        self.tf.add(message, fixed)
    }

    /// The camera's info; the latest is used for the frames that follow.
    pub fn add_info(&mut self, info: CameraInfo) {
        self.info = Some(info);
    }

    /// A depth image, with what the caller keeps about it (its arrival time); an error when too many wait and
    /// the oldest is dropped.
    pub fn add_image(&mut self, image: Image, tag: T) -> Result<(), RosError> {
        self.waiting.push_back((image, tag));
        if self.waiting.len() <= MAX_WAITING_FRAMES {
            return Ok(());
        }
        let stamp_s = self
            .waiting
            .pop_front()
            .map_or(0.0, |(dropped, _)| dropped.header.stamp.seconds());
        Err(RosError::Topic {
            topic: self.config.depth_topic.clone(),
            why: format!(
                "{MAX_WAITING_FRAMES} frames wait for their transforms; dropped the one at {stamp_s:.6} s"
            ),
        })
    }

    /// Frames waiting for their transforms.
    pub fn waiting(&self) -> usize {
        self.waiting.len()
    }

    /// The frames that are ready, in arrival order, each with its tag, or the error that ends its wait;
    /// `waited_s` says how long a frame's tag has waited.
    pub fn ready(
        &mut self,
        mut waited_s: impl FnMut(&T) -> f64,
    ) -> Vec<(Result<DepthFrame, RosError>, T)> {
        let mut out = Vec::new();
        while let Some((image, tag)) = self.waiting.pop_front() {
            let stamp = image.header.stamp.nanos();
            let timed_out = waited_s(&tag) >= self.config.tf_wait_s;
            let covered = self
                .tf
                .covers(&self.config.world_frame, &image.header.frame_id, stamp);
            let frame = match self.info.as_ref() {
                Some(info) if covered || timed_out => {
                    depth_frame(&image, info, &mut self.tf, &self.config)
                }
                None if timed_out => Err(RosError::Topic {
                    topic: self.config.camera_info_topic.clone(),
                    why: "no camera info yet".into(),
                }),
                _ => {
                    self.waiting.push_front((image, tag));
                    break;
                }
            };
            self.tf
                .forget_before(stamp.saturating_sub(TF_HISTORY_NANOS));
            out.push((frame, tag));
        }
        out
    }
}
