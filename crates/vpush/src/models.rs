//! Loading trained models for the commands: the VAE, the learned viewpoint planner and the push scorer, with
//! errors that say how to make the missing one.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vpush_env::ActionSpace;
use vpush_learn::{Learned, LearnedPushScorer, VaeConfig};
use vpush_views::{make_planner, GainConfig, PlanError, ViewpointPlanner};

use crate::config::VpushConfig;

/// Loads the VAE written by `vpush train vae` (its `vae.json` gives the configuration).
pub fn load_vae(dir: &Path) -> Result<vpush_learn::Vae> {
    let meta_path = dir.join("vae.json");
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&meta_path)
            .with_context(|| format!("cannot read {}", meta_path.display()))?,
    )
    .with_context(|| format!("{} is not JSON", meta_path.display()))?;
    let config: VaeConfig = serde_json::from_value(meta["config"].clone())
        .with_context(|| format!("{}: no valid 'config'", meta_path.display()))?;
    let vae = vpush_learn::Vae::new(config, 0)?;
    vae.load_weights(&dir.join("vae.safetensors"))?;
    Ok(vae)
}

/// Loads the learned viewpoint planner from a model directory.
pub fn load_learned(dir: &Path, action_space: ActionSpace) -> Result<Learned> {
    Learned::load(dir, action_space).with_context(|| {
        format!(
            "cannot load the learned planner from {} (train one with `vpush train agent`)",
            dir.display()
        )
    })
}

/// Loads the learned push scorer from a model directory.
pub fn load_push_scorer(dir: &Path) -> Result<LearnedPushScorer> {
    LearnedPushScorer::load(dir).with_context(|| {
        format!(
            "cannot load the push model from {} (train one with `vpush train push`)",
            dir.display()
        )
    })
}

/// Viewpoint planners by name: the baselines, and with a loaded model `learned` and `learned-blind` (the
/// learned actor with its map latent held at zero).
pub struct ViewPlanners {
    learned: Option<Learned>,
    gain: GainConfig,
}

impl ViewPlanners {
    /// Loads the learned model from `model` when one of `names` needs it; checks that every name is known.
    pub fn for_names(names: &[&str], model: &Path, config: &VpushConfig) -> Result<Self> {
        let learned = if names.iter().any(|n| n.starts_with("learned")) {
            Some(load_learned(model, config.env.action_space.clone())?)
        } else {
            None
        };
        let planners = Self {
            learned,
            gain: config.eval.gain.clone(),
        };
        for name in names {
            planners.make(name)?;
        }
        Ok(planners)
    }

    /// A fresh planner by name.
    pub fn make(&self, name: &str) -> Result<Box<dyn ViewpointPlanner>, PlanError> {
        match (name, &self.learned) {
            ("learned", Some(model)) => Ok(Box::new(model.clone())),
            ("learned-blind", Some(model)) => Ok(Box::new(model.clone().blind())),
            _ => make_planner(name, &self.gain),
        }
    }
}

/// The files of a model directory by their CRC-32: what an evaluation records of the model it ran, and what
/// the shards of one evaluation must agree on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFiles {
    /// File name to CRC-32 (hex).
    pub crc32: BTreeMap<String, String>,
}

impl ModelFiles {
    /// Every regular file of `dir`.
    pub fn of_dir(dir: &Path) -> Result<Self> {
        let mut crc32 = BTreeMap::new();
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))?;
        for entry in entries {
            let path = entry?.path();
            if path.is_file() {
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
                let value = vpush_core::checksum::crc32_of_file(&path)?;
                crc32.insert(name.unwrap_or_default(), format!("{value:08x}"));
            }
        }
        Ok(Self { crc32 })
    }
}
