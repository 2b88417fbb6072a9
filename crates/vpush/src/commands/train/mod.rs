//! `vpush train ...`: the VAE map encoder, the TQC agent, the push network and the view-gain predictor, with progress bars, logs,
//! checkpoints and resume. One module per model.

pub mod agent;
pub mod push;
pub mod ranker;
pub mod vae;
pub mod views;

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
    /// Train the view-gain predictor of the learned viewpoint planner on labels from `vpush dataset views`.
    Views(views::ViewsArgs),
    /// Train the view ranker of the learned viewpoint planner on labels with ray-walk scores, over a trained
    /// view-gain network.
    Ranker(ranker::RankerArgs),
}

/// Runs `vpush train ...`.
pub fn run(args: &TrainArgs) -> Result<()> {
    match &args.command {
        TrainCommand::Vae(vae) => vae::run(vae),
        TrainCommand::Agent(agent) => agent::run(agent),
        TrainCommand::Push(push) => push::run(push),
        TrainCommand::Views(views) => views::run(views),
        TrainCommand::Ranker(ranker) => ranker::run(ranker),
    }
}
