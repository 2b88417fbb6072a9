//! The flags that override `[ros]`'s topics and frame, shared by `vpush map` (for `--bag` and `--record`) and
//! `vpush ros`.

use clap::Args;
use vpush_ros::RosConfig;

/// Topic and frame flags over `[ros]`.
#[derive(Debug, Args)]
pub struct RosFlags {
    /// The depth image topic (overrides `ros.depth_topic`).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// The camera info topic (overrides `ros.camera_info_topic`).
    #[arg(long)]
    pub camera_info_topic: Option<String>,
    /// The frame the map is in (overrides `ros.world_frame`).
    #[arg(long)]
    pub world_frame: Option<String>,
}

impl RosFlags {
    /// `[ros]` with the flags over it.
    pub fn over(&self, config: &RosConfig) -> RosConfig {
        let mut out = config.clone();
        let pick = |flag: &Option<String>, value: &mut String| {
            if let Some(v) = flag {
                value.clone_from(v);
            }
        };
        pick(&self.depth_topic, &mut out.depth_topic);
        pick(&self.camera_info_topic, &mut out.camera_info_topic);
        pick(&self.world_frame, &mut out.world_frame);
        out
    }
}
