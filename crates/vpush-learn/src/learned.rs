//! The paper's learned viewpoint planner (`paper`): the VAE latent of the map in the observation, the TQC actor's
//! mean action out.

use std::path::Path;
use std::sync::Arc;
use vpush_env::{ActionSpace, MapEncoder, LATENT_LEN, OBSERVATION_LEN};
use vpush_views::{PlanContext, PlanError, PlannedView, ViewpointPlanner};

use serde::{Deserialize, Serialize};

use crate::{Actor, FrozenActor, LearnError, Vae, VaeConfig, VaeEncoder, ACTION_LEN};

/// What `learned.json` beside the weights records: the shapes needed to rebuild the networks, and where the
/// weights came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearnedManifest {
    /// The VAE's configuration.
    pub vae: VaeConfig,
    /// Hidden layers of the actor.
    pub actor_hidden: Vec<usize>,
    /// How the weights were made (command, seeds, git revision, wall time, ...).
    pub provenance: serde_json::Value,
}

/// File names inside a model directory.
pub const MANIFEST_FILE: &str = "learned.json";
/// The VAE's weights.
pub const VAE_FILE: &str = "vae.safetensors";
/// The actor's weights.
pub const ACTOR_FILE: &str = "actor.safetensors";

/// The trained actor and map encoder, acting deterministically (the actor's mean).
#[derive(Clone, Debug)]
pub struct Learned {
    actor: FrozenActor,
    encoder: VaeEncoder,
    action_space: ActionSpace,
    blind: bool,
}

impl Learned {
    /// A planner from networks in memory (it keeps a copy of their weights).
    pub fn new(actor: Actor, vae: Arc<Vae>, action_space: ActionSpace) -> Result<Self, LearnError> {
        if actor.obs_dim() != OBSERVATION_LEN || actor.act_dim() != ACTION_LEN {
            return Err(LearnError::InvalidConfig(format!(
                "the actor maps {} to {} values; the environment needs {OBSERVATION_LEN} to {ACTION_LEN}",
                actor.obs_dim(),
                actor.act_dim()
            )));
        }
        Ok(Self {
            actor: actor.frozen()?,
            encoder: VaeEncoder::new(vae)?,
            action_space,
            blind: false,
        })
    }

    /// The same actor with the map latent held at zero: an ablation that measures how much the policy uses
    /// the map (reported as "paper-blind").
    pub fn blind(mut self) -> Self {
        self.blind = true;
        self
    }

    /// Loads `learned.json`, `vae.safetensors` and `actor.safetensors` from a model directory.
    pub fn load(dir: &Path, action_space: ActionSpace) -> Result<Self, LearnError> {
        let manifest = read_manifest(dir)?;
        let vae = Vae::new(manifest.vae.clone(), 0)?;
        vae.load_weights(&dir.join(VAE_FILE))?;
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let actor = Actor::new(
            OBSERVATION_LEN,
            ACTION_LEN,
            &manifest.actor_hidden,
            &mut rng,
        )?;
        actor.load_weights(&dir.join(ACTOR_FILE))?;
        Self::new(actor, Arc::new(vae), action_space)
    }

    /// The map encoder (the environment of a training run uses the same).
    pub fn encoder(&self) -> &VaeEncoder {
        &self.encoder
    }

    /// The normalised action for an observation whose latent is filled from `map`.
    pub fn action(
        &self,
        map: &vpush_map::OccupancyHeightMap,
        observation: &[f32; OBSERVATION_LEN],
    ) -> Result<[f32; ACTION_LEN], LearnError> {
        let mut obs = *observation;
        if self.blind {
            obs[..LATENT_LEN].fill(0.0);
        } else {
            self.encoder.encode(map, &mut obs[..LATENT_LEN]);
        }
        let a = self.actor.act(&obs)?;
        Ok(std::array::from_fn(|i| a[i].clamp(-1.0, 1.0)))
    }
}

/// Reads a model directory's manifest.
pub fn read_manifest(dir: &Path) -> Result<LearnedManifest, LearnError> {
    let path = dir.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))
}

impl ViewpointPlanner for Learned {
    fn name(&self) -> &str {
        if self.blind {
            "paper-blind"
        } else {
            "paper"
        }
    }

    fn stops_itself(&self) -> bool {
        true
    }

    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError> {
        let observation = context.observation.ok_or_else(|| {
            PlanError::Planner("the learned planner acts on the environment's observation".into())
        })?;
        let action = self
            .action(context.map, &observation)
            .map_err(|e| PlanError::Planner(e.to_string()))?;
        Ok(PlannedView {
            pose: self.action_space.to_pose(&action)?,
            candidate: None,
        })
    }
}
