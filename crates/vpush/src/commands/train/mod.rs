//! `vpush train ...`: the VAE map encoder, the TQC agent and the push network, with progress bars, logs,
//! checkpoints and resume. One module per model.

pub mod agent;
pub mod push;
pub mod vae;

use anyhow::Result;
use clap::{Args, Subcommand};

/// `vpush train ...`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(subcommand)]
    command: TrainCommand,
}

#[derive(Debug, Subcommand)]
enum TrainCommand {
    /// Train the VAE map encoder on maps recorded by `vpush dataset maps`.
    Vae(vae::VaeArgs),
    /// Train the TQC viewpoint agent against the environment.
    Agent(agent::AgentArgs),
    /// Train the push network on pushes measured by `vpush dataset pushes`.
    Push(push::PushArgs),
}

/// Runs `vpush train ...`.
pub fn run(args: &TrainArgs) -> Result<()> {
    match &args.command {
        TrainCommand::Vae(vae) => vae::run(vae),
        TrainCommand::Agent(agent) => agent::run(agent),
        TrainCommand::Push(push) => push::run(push),
    }
}
