//! `vpush`: map a cluttered shelf with a wrist depth camera.

mod checkpoint;
mod commands;
mod output;
mod scenes;
mod ui;

// The shared half (configuration, shipped models) is the library; the commands reach it as `crate::config`.
use vpush::{config, input, models, shipped, GIT_REV};

use clap::{Parser, Subcommand};

/// Viewpoint and push planning for mapping a cluttered shelf.
#[derive(Debug, Parser)]
#[command(name = "vpush", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Sample (or load) a scene, map it from the three initial views, write pictures and a report.
    Map(commands::map::MapArgs),
    /// Map a directory of real depth images (16-bit PNGs) with the camera's intrinsics and poses.
    MapDepth(commands::map_depth::MapDepthArgs),
    /// Print the effective configuration as TOML, every setting with its doc comment.
    Config(commands::config::ConfigArgs),
    /// Sample the scene of a seed and print it as JSON.
    Scene(commands::scene::SceneArgs),
    /// 3P coverage over many scenes, optionally at several resolutions, as JSON.
    Survey(commands::survey::SurveyArgs),
    /// Record training data: maps from episodes, sharded by seed range.
    Dataset(commands::dataset::DatasetArgs),
    /// The UR5: reachability of the action space, collision checks, timings.
    Arm(commands::arm::ArmArgs),
    /// Compare viewpoint planners (`eval views`) or push scorers (`eval push`) on the same scenes.
    Eval(commands::eval::EvalArgs),
    /// Find the objects in the map of each scene and grasp one: the paper's rule and the box rule, checked with
    /// the UR5.
    Grasp(commands::grasp::GraspArgs),
    /// Train the learned planner: the VAE map encoder, then the TQC agent.
    Train(commands::train::TrainArgs),
    /// A live ROS 2 node (no ROS installation needed): depth frames and TF in, the map and the next view out.
    #[cfg(feature = "ros-live")]
    Ros(commands::ros::RosArgs),
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // Help and version are not errors; clap prints them as usual.
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            // One line, like every other error: clap's first line without its own "error: " prefix.
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("invalid command line");
            eprintln!(
                "vpush: error: {} (see vpush --help)",
                first.trim_start_matches("error: ")
            );
            std::process::exit(2);
        }
    };
    let result = match &cli.command {
        Command::Map(args) => commands::map::run(args),
        Command::Config(args) => commands::config::run(args),
        Command::MapDepth(args) => commands::map_depth::run(args),
        Command::Scene(args) => commands::scene::run(args),
        Command::Survey(args) => commands::survey::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Arm(args) => commands::arm::run(args),
        Command::Dataset(args) => commands::dataset::run(args),
        Command::Train(args) => commands::train::run(args),
        Command::Grasp(args) => commands::grasp::run(args),
        #[cfg(feature = "ros-live")]
        Command::Ros(args) => commands::ros::run(args),
    };
    if let Err(error) = result {
        // One line, whatever the source: a TOML parser's message carries a snippet over several lines.
        eprintln!("vpush: error: {}", ui::error_line(&error));
        std::process::exit(1);
    }
}
