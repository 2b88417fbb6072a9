//! `[ros]`: where a robot's depth frames and poses are, in a recording or live, and where vpush publishes the
//! map and the next view.

use serde::{Deserialize, Serialize};

use crate::RosError;

/// The topics, frames and tolerances of ROS 2 input and output (`[ros]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RosConfig {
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
    /// The map as `grid_map_msgs/GridMap`, in recordings and from `vpush ros`.
    pub map_topic: String,
    /// The map as `nav_msgs/OccupancyGrid`, in recordings and from `vpush ros`.
    pub occupancy_topic: String,
    /// The planner's next camera pose as `geometry_msgs/PoseStamped` (the optical frame in the world frame),
    /// from `vpush ros`.
    pub next_view_topic: String,
    /// The pushes of recorded episodes as `visualization_msgs/MarkerArray` arrows.
    pub push_topic: String,
    /// The viewpoint planner `vpush ros` plans the next view with after each frame (`none`: no planning).
    pub planner: String,
    /// The DDS domain of `vpush ros` (ROS 2's `ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// How long `vpush ros` waits, seconds, for the transforms after a frame's stamp (to interpolate rather
    /// than hold the last one) before it uses what it has within the tolerance.
    pub tf_wait_s: f64,
}

impl Default for RosConfig {
    /// The topics of the RealSense ROS 2 driver's depth stream, in a tree rooted at `world`.
    fn default() -> Self {
        Self {
            depth_topic: "/camera/depth/image_rect_raw".into(),
            camera_info_topic: "/camera/depth/camera_info".into(),
            world_frame: "world".into(),
            tf_tolerance_s: 0.02,
            depth_scale_m: 0.001,
            map_topic: "/vpush/grid_map".into(),
            occupancy_topic: "/vpush/occupancy".into(),
            next_view_topic: "/vpush/next_view".into(),
            push_topic: "/vpush/pushes".into(),
            planner: "gmc".into(),
            domain_id: 0,
            tf_wait_s: 0.2,
        }
    }
}

impl RosConfig {
    /// Checks the values: topics and the frame are ROS names, the times and the scale are in range, the domain
    /// is one DDS's port mapping can reach.
    pub fn validate(&self) -> Result<(), RosError> {
        for (name, value) in [
            ("ros.depth_topic", &self.depth_topic),
            ("ros.camera_info_topic", &self.camera_info_topic),
            ("ros.map_topic", &self.map_topic),
            ("ros.occupancy_topic", &self.occupancy_topic),
            ("ros.next_view_topic", &self.next_view_topic),
            ("ros.push_topic", &self.push_topic),
        ] {
            check_topic(name, value)?;
        }
        if self.world_frame.trim().is_empty() {
            return Err(RosError::Recording("ros.world_frame is empty".into()));
        }
        if self.planner.trim().is_empty() {
            return Err(RosError::Recording("ros.planner is empty".into()));
        }
        vpush_core::setting::check("ros.tf_tolerance_s", self.tf_tolerance_s, 0.0, 10.0)?;
        vpush_core::setting::check("ros.tf_wait_s", self.tf_wait_s, 0.0, 10.0)?;
        vpush_core::setting::check("ros.depth_scale_m", self.depth_scale_m, 1e-6, 1.0)?;
        // RTPS maps a domain to UDP ports 7400 + 250 d and up; above 232 they leave the 16-bit range.
        vpush_core::setting::check("ros.domain_id", f64::from(self.domain_id), 0.0, 232.0)?;
        Ok(())
    }

    /// The tolerance in nanoseconds.
    pub fn tf_tolerance_nanos(&self) -> u64 {
        (self.tf_tolerance_s.max(0.0) * 1e9) as u64
    }
}

/// A topic name as ROS 2 accepts it: not empty, letters, digits, `_` and `/`, no `//`, not ending in `/`.
fn check_topic(name: &str, topic: &str) -> Result<(), RosError> {
    let bad = |why: &str| Err(RosError::Recording(format!("{name} = {topic:?}: {why}")));
    if topic.is_empty() {
        return bad("empty");
    }
    if let Some(c) = topic
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/' || *c == '~'))
    {
        return bad(&format!("{c:?} is not allowed in a ROS topic name"));
    }
    if topic.contains("//") || (topic.len() > 1 && topic.ends_with('/')) {
        return bad("empty name between slashes");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_that_ros_refuses_are_errors_naming_the_setting() {
        assert!(RosConfig::default().validate().is_ok());
        for bad in ["", "/a b", "/a//b", "/a/", "/grid-map"] {
            let config = RosConfig {
                map_topic: bad.into(),
                ..RosConfig::default()
            };
            let e = config.validate().expect_err(bad).to_string();
            assert!(e.contains("ros.map_topic"), "{e}");
        }
    }
}
