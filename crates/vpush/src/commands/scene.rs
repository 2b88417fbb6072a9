//! `vpush scene`: sample a scene and print it as JSON.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::config::VpushConfig;
use crate::scenes::prepare_scene;

/// Arguments of `vpush scene`.
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// Scene seed.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed: u64,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Prints the scene of a seed (settled, validated) as JSON on stdout.
pub fn run(args: &SceneArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let prepared = prepare_scene(&config.setup()?, args.seed, None)?;
    println!("{}", prepared.scene.to_json());
    Ok(())
}
