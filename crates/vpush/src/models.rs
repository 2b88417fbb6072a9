//! Loading trained models for the commands: the VAE, the learned viewpoint planner and the push scorer, with
//! errors that say how to make the missing one.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vpush_env::ActionSpace;
use vpush_learn::{Learned, LearnedPushScorer, VaeConfig, ViewGainPlanner};
use vpush_views::{make_planner, GainConfig, PlanError, ViewpointPlanner, PLANNER_NAMES};

use crate::config::VpushConfig;
use crate::shipped::{model_dir, Shipped};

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

/// Loads the learned viewpoint planner (the view-gain predictor) from a model directory.
pub fn load_view_gain(dir: &Path, gain: &GainConfig) -> Result<ViewGainPlanner> {
    ViewGainPlanner::load(dir, gain).with_context(|| {
        format!(
            "cannot load the view-gain model from {} (train one with `vpush train views`)",
            dir.display()
        )
    })
}

/// Loads the paper's VAE + TQC agent from a model directory.
pub fn load_learned(dir: &Path, action_space: ActionSpace) -> Result<Learned> {
    Learned::load(dir, action_space).with_context(|| {
        format!(
            "cannot load the paper's agent from {} (train one with `vpush train agent`)",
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

/// Viewpoint planners by name: the baselines; with a loaded view-gain model `learned` and `learned-blind` (its
/// map input zeroed); with a loaded paper agent `paper` and `paper-blind` (its map latent held at zero).
pub struct ViewPlanners {
    learned: Option<ViewGainPlanner>,
    paper: Option<Learned>,
    gain: GainConfig,
}

/// Where the learned planners' models are (`None`: the shipped one).
#[derive(Clone, Copy, Debug)]
pub struct ModelDirs<'a> {
    /// The view-gain model of `learned`.
    pub learned: Option<&'a Path>,
    /// The VAE + TQC agent of `paper`.
    pub paper: Option<&'a Path>,
}

/// The viewpoint planners that need a trained model, beside `vpush_views::PLANNER_NAMES`: the learned planner
/// and the paper's agent, each with its blind variant.
pub const MODEL_PLANNERS: [&str; 4] = ["learned", "learned-blind", "paper", "paper-blind"];

/// Whether a planner name needs the view-gain model.
pub fn needs_learned(name: &str) -> bool {
    name == "learned" || name == "learned-blind"
}

/// Whether a planner name needs the paper's agent.
pub fn needs_paper(name: &str) -> bool {
    name == "paper" || name == "paper-blind"
}

impl ViewPlanners {
    /// Loads the models that `names` need; checks that every name is known.
    pub fn for_names(names: &[&str], models: ModelDirs<'_>, config: &VpushConfig) -> Result<Self> {
        let known = |n: &str| PLANNER_NAMES.contains(&n) || MODEL_PLANNERS.contains(&n);
        if let Some(unknown) = names.iter().find(|n| !known(n)) {
            anyhow::bail!(
                "unknown planner '{unknown}'; known: {}, {}",
                PLANNER_NAMES.join(", "),
                MODEL_PLANNERS.join(", ")
            );
        }
        let learned = if names.iter().any(|n| needs_learned(n)) {
            Some(load_view_gain(
                &model_dir(models.learned, Shipped::ViewGain)?,
                &config.eval.gain,
            )?)
        } else {
            None
        };
        let paper = if names.iter().any(|n| needs_paper(n)) {
            Some(load_learned(
                &model_dir(models.paper, Shipped::Paper)?,
                config.env.action_space.clone(),
            )?)
        } else {
            None
        };
        let planners = Self {
            learned,
            paper,
            gain: config.eval.gain.clone(),
        };
        for name in names {
            planners.make(name)?;
        }
        Ok(planners)
    }

    /// A fresh planner by name.
    pub fn make(&self, name: &str) -> Result<Box<dyn ViewpointPlanner>, PlanError> {
        match (name, &self.learned, &self.paper) {
            ("learned", Some(model), _) => Ok(Box::new(model.clone())),
            ("learned-blind", Some(model), _) => Ok(Box::new(model.clone().blind())),
            ("paper", _, Some(agent)) => Ok(Box::new(agent.clone())),
            ("paper-blind", _, Some(agent)) => Ok(Box::new(agent.clone().blind())),
            _ => make_planner(name, &self.gain),
        }
    }
}

/// The files of the models an evaluation ran, by planner family: what its result records and what its shards
/// must agree on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UsedModels {
    /// The view-gain model, when `learned` or `learned-blind` ran.
    pub model: Option<ModelFiles>,
    /// The paper's agent, when `paper` or `paper-blind` ran.
    pub paper_model: Option<ModelFiles>,
}

impl UsedModels {
    /// The models that `names` use, from `dirs`.
    pub fn of(names: &[&str], dirs: ModelDirs<'_>) -> Result<Self> {
        Ok(Self {
            model: if names.iter().any(|n| needs_learned(n)) {
                Some(ModelFiles::of_dir(&model_dir(
                    dirs.learned,
                    Shipped::ViewGain,
                )?)?)
            } else {
                None
            },
            paper_model: if names.iter().any(|n| needs_paper(n)) {
                Some(ModelFiles::of_dir(&model_dir(dirs.paper, Shipped::Paper)?)?)
            } else {
                None
            },
        })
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
    /// Every manifest and weight file of `dir` (JSON and safetensors; logs and charts are not the model).
    pub fn of_dir(dir: &Path) -> Result<Self> {
        let mut crc32 = BTreeMap::new();
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))?;
        for entry in entries {
            let path = entry?.path();
            let model_file = matches!(
                path.extension().and_then(|e| e.to_str()),
                Some("json" | "safetensors")
            );
            if path.is_file() && model_file {
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
                let value = vpush_core::checksum::crc32_of_file(&path)?;
                crc32.insert(name.unwrap_or_default(), format!("{value:08x}"));
            }
        }
        Ok(Self { crc32 })
    }
}
