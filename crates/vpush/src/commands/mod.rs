//! One module per subcommand.

pub mod map;
pub mod scene;
pub mod survey;
