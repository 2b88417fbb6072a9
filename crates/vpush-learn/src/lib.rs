//! # vpush-learn: the learned planners, on candle
//!
//! The VAE that encodes a map into the observation's 32 latent values ([`Vae`], [`VaeEncoder`]), the TQC agent
//! ([`Tqc`]: actor, truncated quantile critics, replay buffer), the training loop against the viewpoint
//! environment ([`AgentTrainer`]) and the planner that uses the trained actor ([`Learned`]); the push network
//! ([`PushNet`]), its training on measured pushes ([`PushTrainer`]) and the push scorer that uses it
//! ([`LearnedPushScorer`]). Parameters are
//! created from seeded generators and saved as safetensors, so training is reproducible and resumable.

#![warn(missing_docs)]

mod actor;
mod adam;
mod agent_train;
pub mod conv;
mod dense;
mod encoder;
mod error;
mod learned;
pub mod map_input;
mod mlp;
pub mod noise;
mod params;
mod push_net;
mod push_scorer;
mod push_train;
pub mod quantile;
mod replay;
mod simd;
mod tqc;
mod training;
mod vae;
mod vae_train;
pub mod view_gain_input;
mod view_gain_net;
mod view_gain_planner;
mod view_gain_train;
mod view_ranker;
mod walk_scores;

pub use actor::{Actor, FrozenActor};
pub use adam::Adam;
pub use agent_train::{
    AgentTrainConfig, AgentTrainer, EpisodeSummary, IterationReport, ACTION_LEN,
    EVALUATION_SEED_START,
};
pub use encoder::{VaeEncoder, VaeEncoderWeights};
pub use error::LearnError;
pub use learned::{read_manifest, Learned, LearnedManifest, ACTOR_FILE, MANIFEST_FILE, VAE_FILE};
pub use mlp::{Mlp, MlpWeights};
pub use params::{load_tensors, save_tensors, ParamSet};
pub use push_net::{
    bce_with_logits, objective_loss, PushNet, PushNetConfig, PushNetWeights, PushObjective,
    PUSH_NET_BLOCKS, UTILITY_TARGET_SCALE,
};
pub use push_scorer::{
    read_push_manifest, LearnedPushScorer, PushManifest, PUSH_MANIFEST_FILE, PUSH_NET_FILE,
};
pub use push_train::{
    load_push_examples, roc_auc, validate_push_net, ChoiceValidation, PushExamples, PushTrainer,
    PushValidation,
};
pub use replay::{Batch, ReplayBuffer};
pub use tqc::{Tqc, TqcConfig, UpdateStats};
pub use vae::{Vae, VaeConfig, VaeLoss};
pub use vae_train::{
    is_validation_seed, load_map_inputs, validation_reconstructions, MapInputs, VaeTrainer,
};
pub use view_gain_net::{ViewGainBatch, ViewGainConfig, ViewGainNet, ViewGainWeights};
pub use view_gain_planner::{
    ViewGainManifest, ViewGainPlanner, VIEW_GAIN_MANIFEST_FILE, VIEW_GAIN_NET_FILE,
};
pub use view_gain_train::{
    load_view_gain_examples, spearman, validate_view_gain_net, ViewGainExamples, ViewGainTrainer,
    ViewGainValidation,
};
pub use view_ranker::{
    ranker_inputs, ranker_steps, validate_ranker, validation_ranker_steps, Ranker, RankerConfig,
    RankerInput, RankerManifest, RankerStep, RankerTrainer, RankerValidation, RANKER_FILE,
    RANKER_INPUTS,
};
pub use walk_scores::WalkScorer;
