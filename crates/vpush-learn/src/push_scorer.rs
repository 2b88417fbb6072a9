//! The learned push scorer: the push network's output for every proposal's push map (a logit of a good push,
//! or a predicted utility), and the best one is pushed (the paper's argmax). The push maps are quantised exactly as the training data was stored.

use std::path::{Path, PathBuf};
use vpush_push::PushError;
use vpush_push::{
    best_value, push_map, LabelRule, PushContext, PushMapConfig, PushProposal, PushScorer,
    PushUtility, PushValue,
};

use serde::{Deserialize, Serialize};
use vpush_map::OccupancyHeightMap;

use crate::{
    LearnError, PushNet, PushNetConfig, PushNetWeights, PushValidation, UTILITY_TARGET_SCALE,
};

/// File name of the push network's weights in a model directory.
pub const PUSH_NET_FILE: &str = "push.safetensors";
/// File name of the push model's manifest.
pub const PUSH_MANIFEST_FILE: &str = "push.json";

/// What a push model directory says about itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushManifest {
    /// The architecture and schedule.
    pub net: PushNetConfig,
    /// The push maps it takes.
    pub push_map: PushMapConfig,
    /// The rule its training labels came from.
    pub label: LabelRule,
    /// The trade-off its utility targets came from (`net.objective = "utility"`).
    #[serde(default)]
    pub utility: PushUtility,
    /// Its validation figures.
    pub validation: PushValidation,
    /// How it was made: command, seed, data, epochs, wall time, git revision.
    pub provenance: serde_json::Value,
}

/// Reads `push.json` of a model directory.
pub fn read_push_manifest(dir: &Path) -> Result<PushManifest, LearnError> {
    let path = dir.join(PUSH_MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
    let manifest: PushManifest =
        serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))?;
    // A manifest is input too: its settings hold the same ranges as the config's.
    let checked = manifest
        .net
        .validate()
        .and_then(|()| Ok(manifest.push_map.validate()?))
        .and_then(|()| Ok(manifest.label.validate()?))
        .and_then(|()| Ok(manifest.utility.validate()?));
    checked.map_err(|e| LearnError::checkpoint(&path, e))?;
    Ok(manifest)
}

/// Scores proposals with a trained push network.
#[derive(Clone, Debug)]
pub struct LearnedPushScorer {
    net: PushNetWeights,
    push_map: PushMapConfig,
}

impl LearnedPushScorer {
    /// A scorer of a network (its weights as they are now) and the push-map geometry it was trained on.
    pub fn new(net: PushNet, push_map: PushMapConfig) -> Result<Self, LearnError> {
        if push_map.size != net.input_size() {
            return Err(LearnError::InvalidConfig(format!(
                "push maps of {} pixels for a network of {}",
                push_map.size,
                net.input_size()
            )));
        }
        Ok(Self {
            net: PushNetWeights::of(&net)?,
            push_map,
        })
    }

    /// Loads a model directory written by `vpush train push` (`push.json`, `push.safetensors`).
    pub fn load(dir: &Path) -> Result<Self, LearnError> {
        let manifest = read_push_manifest(dir)?;
        let net = PushNet::new(manifest.net, manifest.push_map.size, 0)?;
        let weights: PathBuf = dir.join(PUSH_NET_FILE);
        net.load_weights(&weights)?;
        Self::new(net, manifest.push_map)
    }

    /// The push-map geometry.
    pub fn push_map_config(&self) -> &PushMapConfig {
        &self.push_map
    }

    /// Logits of every proposal on a map, in proposal order.
    pub fn logits(
        &self,
        map: &OccupancyHeightMap,
        proposals: &[PushProposal],
    ) -> Result<Vec<f32>, LearnError> {
        if proposals.is_empty() {
            return Ok(Vec::new());
        }
        let mut inputs = Vec::with_capacity(proposals.len() * self.net.input_len());
        for p in proposals {
            inputs.extend(push_map(map, p, &self.push_map)?.quantised().values);
        }
        let logits = self.net.logits(&inputs)?;
        // Finite weights can still overflow: a score that is not a number must not pick a push.
        if let Some(bad) = logits.iter().find(|l| !l.is_finite()) {
            return Err(LearnError::InvalidConfig(format!(
                "the push network scored a proposal {bad}: its weights are out of range"
            )));
        }
        Ok(logits)
    }
}

impl PushValue for LearnedPushScorer {
    /// The network's outputs in the utility's units: a utility-trained network predicts the utility in
    /// percent of the region ([`UTILITY_TARGET_SCALE`]); a label-trained one's logits are divided alike.
    fn values(&mut self, context: &PushContext<'_>) -> Result<Vec<f32>, PushError> {
        let logits = self
            .logits(context.map, context.proposals)
            .map_err(|e| PushError::Scorer(format!("push network: {e}")))?;
        Ok(logits.iter().map(|l| l / UTILITY_TARGET_SCALE).collect())
    }
}

impl PushScorer for LearnedPushScorer {
    fn name(&self) -> &str {
        "learned"
    }

    fn choose(&mut self, context: &PushContext<'_>) -> Result<Option<usize>, PushError> {
        best_value(&self.values(context)?).map(Some)
    }
}
