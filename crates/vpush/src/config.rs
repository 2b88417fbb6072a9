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
    /// The paper's VAE map encoder: its shape and training schedule (`vpush train vae`).
    pub vae: vpush_learn::VaeConfig,
    /// A robot's ROS 2 topics and frames: what `vpush map --bag` reads and `--record` writes.
    pub ros: vpush_ros::RosConfig,
    /// Grasping from the map (`vpush grasp`): the gripper and the grasp's geometry.
    pub grasp: vpush_grasp::GraspConfig,
}

/// The learned viewpoint planner's settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewsSection {
    /// The view-gain network and its training schedule.
    pub net: vpush_learn::ViewGainConfig,
    /// The view ranker over the ray walk's scores, the network's prediction and the pose.
    pub ranker: vpush_learn::RankerConfig,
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

    /// The embedded defaults, a TOML file over them, then `settings` over that: what a caller that is not the
    /// command line passes (the Python package's keyword arguments). Each key of `settings` is a section
    /// (`camera`, whose value is a table) or a dotted path to one setting (`camera.width`); an unknown name is an
    /// error that names it, as in a file.
    pub fn load_with_settings(path: Option<&Path>, settings: &toml::Table) -> Result<Self> {
        let mut table = match path {
            None => toml::Table::new(),
            Some(p) => {
                let text = crate::input::read_bounded(p, MAX_CONFIG_FILE_BYTES, "config")?;
                text.parse::<toml::Table>()
                    .with_context(|| format!("invalid config {}", p.display()))?
            }
        };
        for (key, value) in settings {
            let mut path: Vec<&str> = key.split('.').collect();
            let last = path.pop().unwrap_or_default();
            if last.is_empty() || path.iter().any(|p| p.is_empty()) {
                anyhow::bail!(
                    "setting '{key}' is not a section or a dotted path such as camera.width"
                );
            }
            let mut at = &mut table;
            for (depth, part) in path.iter().enumerate() {
                let entry = at
                    .entry((*part).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                at = entry.as_table_mut().ok_or_else(|| {
                    anyhow::anyhow!(
                        "setting '{key}': {} is a value, not a section",
                        path[..=depth].join(".")
                    )
                })?;
            }
            merge_value(at, last, value.clone());
        }
        let mut config: Self = toml::Value::Table(table)
            .try_into()
            .context("invalid settings")?;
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
        self.views.ranker.validate()?;
        self.vae.validate()?;
        self.ros.validate()?;
        self.grasp.validate()?;
        Ok(setup)
    }

    /// The effective configuration as TOML with every setting's doc comment (from its definition) above it:
    /// what `vpush config` prints.
    pub fn to_documented_toml(&self) -> Result<String> {
        let value = self.to_value()?;
        let mut out = String::from(
            "# The effective vpush configuration: pass a file with any part of it as --config; missing keys keep\n# these values.\n",
        );
        if let Some(table) = value.as_table() {
            write_documented_table(&mut out, "", "VpushConfig", table);
        }
        Ok(out)
    }

    /// The effective configuration as TOML, each number as it is written in a configuration (0.39, not the
    /// 0.38999998569488525 of an f32 widened to f64).
    pub fn to_toml(&self) -> Result<String> {
        Ok(toml::to_string(&self.to_value()?)?)
    }

    /// The configuration as a TOML value with its numbers as written ([`shorten_floats`]).
    fn to_value(&self) -> Result<toml::Value> {
        let mut value = toml::Value::try_from(self)?;
        shorten_floats(&mut value);
        Ok(value)
    }
}

/// Sets `key` of `table` to `value`; tables merge key by key, so a section given twice keeps both parts.
fn merge_value(table: &mut toml::Table, key: &str, value: toml::Value) {
    match (table.get_mut(key), value) {
        (Some(toml::Value::Table(old)), toml::Value::Table(new)) => {
            for (k, v) in new {
                merge_value(old, &k, v);
            }
        }
        (_, value) => {
            table.insert(key.to_string(), value);
        }
    }
}

include!(concat!(env!("OUT_DIR"), "/config_docs.rs"));

/// The type and doc comment of a field of a configuration struct.
fn field_doc(owner: &str, field: &str) -> Option<(&'static str, &'static str)> {
    FIELD_DOCS
        .iter()
        .find(|(o, f, _, _)| *o == owner && *f == field)
        .map(|(_, _, ty, doc)| (*ty, *doc))
}

/// A doc comment as TOML comment lines of at most 110 characters.
fn write_comment(out: &mut String, doc: &str) {
    let mut line = String::from("#");
    for word in doc.split_whitespace() {
        if line.len() + 1 + word.len() > 110 && line.len() > 1 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("#");
        }
        line.push(' ');
        line.push_str(word);
    }
    if line.len() > 1 {
        out.push_str(&line);
        out.push('\n');
    }
}

/// One table of the configuration: its plain settings, then its sub-tables, each with its doc comment.
fn write_documented_table(out: &mut String, path: &str, owner: &str, table: &toml::Table) {
    for (key, value) in table.iter().filter(|(_, v)| !v.is_table()) {
        if let Some((_, doc)) = field_doc(owner, key) {
            write_comment(out, doc);
        }
        out.push_str(&format!("{key} = {value}\n"));
    }
    for (key, value) in table {
        let Some(sub) = value.as_table() else {
            continue;
        };
        let sub_path = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        out.push('\n');
        let ty = match field_doc(owner, key) {
            Some((ty, doc)) => {
                write_comment(out, doc);
                ty
            }
            None => "",
        };
        out.push_str(&format!("[{sub_path}]\n"));
        write_documented_table(out, &sub_path, ty, sub);
    }
}

/// Rewrites every float that is an f32 widened to f64 as the shortest decimal that reads back as the same f32.
fn shorten_floats(value: &mut toml::Value) {
    match value {
        toml::Value::Float(v) => {
            let narrow = *v as f32;
            if f64::from(narrow) == *v {
                if let Ok(short) = narrow.to_string().parse::<f64>() {
                    *v = short;
                }
            }
        }
        toml::Value::Array(items) => items.iter_mut().for_each(shorten_floats),
        toml::Value::Table(table) => table.iter_mut().for_each(|(_, v)| shorten_floats(v)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_defaults_parse_back_and_carry_each_settings_comment() {
        let text = VpushConfig::default()
            .to_documented_toml()
            .expect("serialises");
        let parsed: VpushConfig = toml::from_str(&text).expect("parses");
        assert_eq!(parsed, VpushConfig::default());
        assert!(text.contains("[push.lookahead]"), "{text}");
        assert!(
            text.contains("\nhidden_surface_per_m = 6.7\n"),
            "as written: {text}"
        );
        assert!(!text.contains("0.38999998"), "{text}");
        // Every setting line has its definition's comment right above it.
        let lines: Vec<&str> = text.lines().collect();
        let bare: Vec<&str> = lines
            .windows(2)
            .filter(|w| !w[1].starts_with('#') && w[1].contains(" = ") && !w[0].starts_with('#'))
            .map(|w| w[1])
            .collect();
        assert!(bare.is_empty(), "settings without a comment: {bare:?}");
    }

    #[test]
    fn settings_go_over_the_defaults_by_section_or_dotted_path_and_unknown_names_are_errors() {
        let settings: toml::Table = toml::from_str(
            "\"camera.width\" = 320\n\"camera.height\" = 240\nenv = { termination = { max_steps = 7 } }\n\"env.termination.min_steps\" = 2\n",
        )
        .expect("table");
        let config = VpushConfig::load_with_settings(None, &settings).expect("valid");
        assert_eq!((config.camera.width, config.camera.height), (320, 240));
        assert_eq!(config.env.termination.max_steps, 7);
        assert_eq!(
            config.env.termination.min_steps, 2,
            "a section and a dotted path merge"
        );
        assert_eq!(config.map, VpushConfig::default().map);
        for bad in [
            "\"camera.widht\" = 3",
            "\"camera.\" = 3",
            "\"camera.width.x\" = 3",
            "camera = 3",
        ] {
            let settings: toml::Table = toml::from_str(bad).expect("table");
            let e = format!(
                "{:#}",
                VpushConfig::load_with_settings(None, &settings).unwrap_err()
            );
            assert!(e.contains("camera") || e.contains("widht"), "{bad}: {e}");
        }
    }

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
