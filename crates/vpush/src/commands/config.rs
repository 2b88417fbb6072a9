//! `vpush config`: the effective configuration, every setting with its doc comment.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::config::VpushConfig;

/// Arguments of `vpush config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// TOML configuration over the embedded defaults (without it, the defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Prints the documented TOML to stdout.
pub fn run(args: &ConfigArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    print!("{}", config.to_documented_toml()?);
    Ok(())
}
