//! The configuration a Python caller asks for: the embedded defaults, a TOML file over them, then keyword
//! arguments over that (each a section given as a dict, or a dotted path such as `camera.width`), checked as
//! the command line checks a file.

use std::path::PathBuf;

use pyo3::prelude::*;
use vpush::config::VpushConfig;

use crate::error::value_error;

/// Largest settings text accepted: the full defaults as JSON are about 10 kB.
const MAX_SETTINGS_BYTES: usize = 1 << 20;

/// The configuration of `config` (a TOML path) with `settings` (a JSON object, from the Python layer's
/// keyword arguments) over it.
pub fn load(config: Option<PathBuf>, settings: Option<&str>) -> PyResult<VpushConfig> {
    let table = match settings {
        None => toml::Table::new(),
        Some(text) if text.len() > MAX_SETTINGS_BYTES => {
            return Err(value_error(anyhow::anyhow!(
                "settings: {} bytes, more than {MAX_SETTINGS_BYTES}",
                text.len()
            )))
        }
        Some(text) => {
            let json: serde_json::Value = serde_json::from_str(text)
                .map_err(|e| value_error(anyhow::anyhow!("settings are not JSON: {e}")))?;
            match toml::Value::try_from(json) {
                Ok(toml::Value::Table(table)) => table,
                Ok(_) => {
                    return Err(value_error(anyhow::anyhow!(
                        "settings must be a mapping of names to values"
                    )))
                }
                Err(e) => {
                    return Err(value_error(anyhow::anyhow!(
                        "settings: {e} (None is not a setting value; leave the key out for its default)"
                    )))
                }
            }
        }
    };
    VpushConfig::load_with_settings(config.as_deref(), &table).map_err(value_error)
}

/// The effective configuration as TOML (what `vpush config` prints for the same file and settings), to record
/// beside results.
#[pyfunction]
#[pyo3(signature = (config=None, settings=None))]
pub fn effective_config(config: Option<PathBuf>, settings: Option<&str>) -> PyResult<String> {
    load(config, settings)?.to_toml().map_err(value_error)
}
