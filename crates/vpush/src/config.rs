//! The one TOML configuration of vpush: every section with its defaults (docs/reference.md), loaded, checked,
//! printed. The sections that make the world go through [`vpush_env::Setup`], which checks them once and
//! derives what one section implies for another (the map's board and region from the shelf).

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vpush_env::{EnvConfig, Setup, SetupConfig, ThreePConfig};
use vpush_eval::EvalConfig;
use vpush_map::MapConfig;
use vpush_sim::{CameraConfig, PhysicsConfig, SceneSamplerConfig, ShelfGeometry};

/// Largest configuration file read: the full defaults are about 5 kB.
const MAX_CONFIG_FILE_BYTES: u64 = 1 << 20;

/// Everything configurable, one section per stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VpushConfig {
    /// The shelf compartment (the map's board height and evaluation region follow it).
    pub shelf: ShelfGeometry,
    /// Scene sampling.
    pub scene: SceneSamplerConfig,
    /// Physics.
    pub physics: PhysicsConfig,
    /// The wrist camera.
    pub camera: CameraConfig,
    /// The map.
    pub map: MapConfig,
    /// The initial views.
    pub three_p: ThreePConfig,
    /// The viewpoint environment: action space, reward, termination.
    pub env: EnvConfig,
    /// Planner evaluation: views per episode, candidate views, probe rays.
    pub eval: EvalConfig,
    /// Training of the learned viewpoint planner (TQC and its schedule).
    pub train: vpush_learn::AgentTrainConfig,
    /// Pushing: the pipeline, the push maps, the label rule of measured pushes.
    pub push: PushSection,
    /// The learned viewpoint planner: the view-gain predictor.
    pub views: ViewsSection,
}

/// The learned viewpoint planner's settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewsSection {
    /// The view-gain network and its training schedule.
    pub net: vpush_learn::ViewGainConfig,
}

/// The push stage's settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushSection {
    /// The viewpoint-push pipeline: tau_push, pushes at most, views per phase, proposals, the pusher.
    pub pipeline: vpush_push::PipelineConfig,
    /// The push maps push scorers see.
    pub push_map: vpush_push::PushMapConfig,
    /// Which measured pushes are good ones (applied when the data is read: change it without simulating).
    pub label: vpush_push::LabelRule,
    /// What a measured push is worth to the utility-trained scorer (`push.net.objective = "utility"`).
    pub utility: vpush_push::PushUtility,
    /// The one-push-ahead scorer (`--pushers lookahead`): how far it forecasts what a push uncovers.
    pub lookahead: vpush_push::LookaheadConfig,
    /// The push network and its training schedule.
    pub net: vpush_learn::PushNetConfig,
}

impl VpushConfig {
    /// The embedded defaults, or a TOML file over them (missing keys keep their defaults; unknown keys are
    /// errors, so a typo is not silently ignored), checked.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let mut config = match path {
            None => Self::default(),
            Some(p) => {
                let text = crate::input::read_bounded(p, MAX_CONFIG_FILE_BYTES, "config")?;
                toml::from_str(&text).with_context(|| format!("invalid config {}", p.display()))?
            }
        };
        config.map = config.validate()?.map().clone();
        Ok(config)
    }

    /// The world of this configuration, checked: shelf, scene sampling, physics, camera, map, 3P, environment.
    pub fn setup(&self) -> Result<Setup> {
        Ok(Setup::new(SetupConfig {
            shelf: self.shelf.clone(),
            scene: self.scene.clone(),
            physics: self.physics.clone(),
            camera: self.camera.clone(),
            map: self.map.clone(),
            three_p: self.three_p.clone(),
            env: self.env.clone(),
        })?)
    }

    /// Checks every section and that the sections agree with each other, and returns the world of the
    /// configuration (the check of the world's sections). Each error names the setting.
    pub fn validate(&self) -> Result<Setup> {
        let setup = self.setup()?;
        self.eval.validate()?;
        self.train.validate()?;
        self.push.pipeline.validate()?;
        self.push.push_map.validate()?;
        self.push.label.validate()?;
        self.push.utility.validate()?;
        self.push.lookahead.validate()?;
        self.push.net.validate()?;
        self.views.net.validate()?;
        Ok(setup)
    }

    /// The effective configuration as TOML.
    pub fn to_toml(&self) -> Result<String> {
        Ok(toml::to_string(self)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_defaults_parse_back_to_the_defaults() {
        let text = VpushConfig::default().to_toml().expect("serialises");
        let parsed: VpushConfig = toml::from_str(&text).expect("parses");
        assert_eq!(parsed, VpushConfig::default());
    }

    #[test]
    fn a_non_positive_cell_size_is_a_clear_error() {
        let parsed: VpushConfig = toml::from_str("[map]\ncell_size_m = -0.002\n").expect("parses");
        let message = format!("{:#}", parsed.validate().expect_err("invalid"));
        assert!(message.contains("cell_size_m"), "{message}");
    }

    // The same walker as the fuzz campaign's, from the one file that defines it.
    mod settings {
        include!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/common/settings.rs"
        ));
    }
    use settings::{leaf_mut, numeric_leaves};

    fn set(root: &mut toml::Value, path: &str, value: toml::Value) {
        *leaf_mut(root, path).expect("setting exists") = value;
    }

    #[test]
    fn every_numeric_setting_refuses_nan_infinity_and_huge_values_in_one_line_naming_it() {
        let defaults = toml::Value::try_from(VpushConfig::default()).expect("serialises");
        let mut settings = Vec::new();
        numeric_leaves(&defaults, "", &mut settings);
        assert!(settings.len() > 150, "{} settings", settings.len());
        let mut accepted_zero_or_negative = 0;
        for setting in &settings {
            let is_int = matches!(
                leaf_mut(&mut defaults.clone(), setting),
                Some(toml::Value::Integer(_))
            );
            let values: Vec<(toml::Value, bool)> = if is_int {
                vec![
                    (toml::Value::Integer(4_000_000_000), true),
                    (toml::Value::Integer(0), false),
                ]
            } else {
                vec![
                    (toml::Value::Float(f64::NAN), true),
                    (toml::Value::Float(f64::INFINITY), true),
                    (toml::Value::Float(f64::NEG_INFINITY), true),
                    (toml::Value::Float(1e30), true),
                    (toml::Value::Float(0.0), false),
                    (toml::Value::Float(-1.0), false),
                ]
            };
            for (value, must_fail) in values {
                let mut config = defaults.clone();
                set(&mut config, setting, value.clone());
                let text = toml::to_string(&config).expect("serialises");
                let outcome = toml::from_str::<VpushConfig>(&text)
                    .map_err(anyhow::Error::from)
                    .and_then(|c| c.validate());
                match outcome {
                    Err(e) => {
                        let message = format!("{e:#}");
                        let leaf = setting.rsplit('.').next().unwrap_or(setting);
                        let leaf = leaf.split('[').next().unwrap_or(leaf);
                        assert!(
                            message.contains(leaf)
                                || message.contains("parse")
                                || message.contains("invalid value"),
                            "{setting} = {value}: the message does not name it: {message}"
                        );
                    }
                    Ok(_) => {
                        // Seeds may be any 64-bit number.
                        assert!(
                            !must_fail || setting.contains("seed"),
                            "{setting} = {value} was accepted"
                        );
                        accepted_zero_or_negative += 1;
                    }
                }
            }
        }
        // Zero and negative values that are meaningful (a friction of 0, a pose at x = 0) pass; the fuzz
        // campaign runs those through the commands.
        assert!(accepted_zero_or_negative > 0);
    }

    #[test]
    fn typos_are_rejected() {
        assert!(toml::from_str::<VpushConfig>("[map]\ncell_size = 0.002\n").is_err());
    }
}
