//! # vpush-ros: ROS 2 without a ROS installation
//!
//! What a robot's ROS 2 stack and vpush exchange, in pure Rust: the CDR encoding of ROS 2 messages
//! ([`cdr`]), the messages themselves with their `ros2msg` definitions ([`msgs`]), the map as
//! `grid_map_msgs/GridMap` and `nav_msgs/OccupancyGrid` and depth frames, intrinsics and poses as their messages
//! ([`convert`]), a tf2-style transform buffer ([`tf`]), rosbag2 MCAP recordings read into depth frames with
//! their poses ([`bag`]) and written for Foxglove, RViz and the Python readers ([`record`]); frames paired with
//! their transforms, from a recording or live ([`frames`]); with the feature `live`, a ROS 2 node over RustDDS
//! that needs no ROS installation ([`live`]). `[ros]` configures all of it ([`RosConfig`]).

#![warn(missing_docs)]

pub mod bag;
pub mod cdr;
mod config;
pub mod convert;
mod error;
pub mod frames;
#[cfg(feature = "live")]
pub mod live;
pub mod msgs;
pub mod record;
pub mod tf;

pub use config::RosConfig;
pub use error::RosError;
