//! One module per subcommand; `eval` and `train` have one per sub-subcommand.

pub mod arm;
pub mod config;
pub mod dataset;
pub mod eval;
pub mod grasp;
pub mod map;
pub mod map_bag;
pub mod map_depth;
pub mod map_files;
#[cfg(feature = "ros-live")]
pub mod ros;
pub mod ros_flags;
pub mod scene;
pub mod survey;
pub mod train;
