//! # vpush-ros: ROS 2 without a ROS installation
//!
//! What a robot's ROS 2 stack and vpush exchange, in pure Rust: the CDR encoding of ROS 2 messages
//! ([`cdr`]), the messages themselves with their `ros2msg` definitions ([`msgs`]), the map as
//! `grid_map_msgs/GridMap` and `nav_msgs/OccupancyGrid` and depth frames, intrinsics and poses as their messages
//! ([`convert`]), a tf2-style transform buffer ([`tf`]), rosbag2 MCAP recordings read into depth frames with
//! their poses ([`bag`]) and written for Foxglove, RViz and the Python readers ([`record`]).

#![warn(missing_docs)]

pub mod bag;
pub mod cdr;
pub mod convert;
mod error;
pub mod msgs;
pub mod record;
pub mod tf;

pub use error::RosError;
