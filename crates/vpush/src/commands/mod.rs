//! One module per subcommand.

pub mod arm;
pub mod dataset;
pub mod eval;
pub mod map;
pub mod push_eval;
pub mod scene;
pub mod survey;
pub mod train;
pub mod train_agent;
pub mod train_push;
