//! # vpush-learn: the learned planners, on candle
//!
//! The VAE that encodes a map into the observation's 32 latent values ([`Vae`], [`VaeEncoder`]), the TQC agent
//! ([`Tqc`]: actor, truncated quantile critics, replay buffer), the training loop against the viewpoint
//! environment ([`AgentTrainer`]) and the planner that uses the trained actor ([`Learned`]). Parameters are
//! created from seeded generators and saved as safetensors, so training is reproducible and resumable.

#![warn(missing_docs)]

mod actor;
mod adam;
mod agent_train;
mod encoder;
mod error;
mod learned;
pub mod map_input;
mod mlp;
pub mod noise;
mod params;
pub mod quantile;
mod replay;
mod tqc;
mod vae;
mod vae_train;

pub use actor::Actor;
pub use adam::Adam;
pub use agent_train::{
    AgentTrainConfig, AgentTrainer, EpisodeSummary, IterationReport, ACTION_LEN,
    EVALUATION_SEED_START,
};
pub use encoder::VaeEncoder;
pub use error::LearnError;
pub use learned::{read_manifest, Learned, LearnedManifest, ACTOR_FILE, MANIFEST_FILE, VAE_FILE};
pub use mlp::Mlp;
pub use params::{load_tensors, save_tensors, ParamSet};
pub use replay::{Batch, ReplayBuffer};
pub use tqc::{Tqc, TqcConfig, UpdateStats};
pub use vae::{Vae, VaeConfig, VaeLoss};
pub use vae_train::{
    is_validation_seed, load_map_inputs, reconstruction_png, MapInputs, VaeTrainer,
};
