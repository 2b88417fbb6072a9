//! # vpush-env: one consistent world, and the environment a viewpoint planner acts in
//!
//! [`Setup`] builds shelf, scene sampling, physics, camera, map and arm from one [`SetupConfig`] and checks it
//! once: the map's board height and evaluation region come from the shelf, so they cannot disagree. On it:
//! the arm among a scene ([`ArmInScene`]), scanning views into a map ([`scan_view_with_robot`]), the one 3P
//! loop ([`run_three_p`]), the 5D action ([`ActionSpace`]), the 43-value observation ([`Observation`]) and the
//! gym-style environment ([`ViewEnv`]: `reset` maps a scene from 3P, `step` moves the camera, renders,
//! integrates and rewards).

#![warn(missing_docs)]

mod accuracy;
mod action;
mod config;
mod env;
mod error;
mod observation;
mod reach;
mod scan;
mod setup;
mod three_p;
mod truth;

pub use accuracy::{
    map_accuracy, score_map, MapAccuracy, ReliabilityBin, ScoredMap, CALIBRATION_BINS,
};
pub use action::ActionSpace;
pub use config::{EnvConfig, RewardConfig, TerminationConfig, TerminationRule};
pub use env::{EpisodeEvent, StepInfo, StepResult, ViewEnv, World, HOME_POSE};
pub use error::EnvError;
pub use observation::{MapEncoder, Observation, ZeroEncoder, LATENT_LEN, OBSERVATION_LEN};
pub use reach::{scene_obstacles, tool_boxes, world_from_tip, ArmInScene, MoveOutcome};
pub use scan::{
    frame_seed, scan_view, scan_view_into, scan_view_with_robot, scan_views, ViewRecord, ViewScan,
    ViewTimings,
};
pub use setup::{Setup, SetupConfig, ThreePConfig};
pub use three_p::{run_three_p, run_three_p_with, TakenView, ThreePRun, ThreePView};
pub use truth::TrueMap;
