//! A named, ordered set of trainable tensors: the one place weights are created, initialised, saved and loaded.
//!
//! candle's `VarMap` is a hash map and its CPU initialisers draw from an unseeded generator; both break the
//! bit-for-bit reproducibility every vpush result promises, so parameters live here in creation order and are
//! initialised from a seeded generator.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::LearnError;

/// Trainable tensors in creation order, each with a unique name.
#[derive(Clone, Debug, Default)]
pub struct ParamSet {
    entries: Vec<(String, Var)>,
}

impl ParamSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new parameter drawn uniformly from [-bound, bound] (PyTorch's default for linear and conv layers
    /// uses bound = 1 / sqrt(fan_in)).
    pub fn uniform(
        &mut self,
        name: &str,
        shape: &[usize],
        bound: f32,
        rng: &mut ChaCha8Rng,
    ) -> Result<Var, LearnError> {
        let n: usize = shape.iter().product();
        let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..=bound)).collect();
        self.push(name, Tensor::from_vec(values, shape, &Device::Cpu)?)
    }

    /// A new parameter with the given value.
    pub fn push(&mut self, name: &str, value: Tensor) -> Result<Var, LearnError> {
        if self.entries.iter().any(|(n, _)| n == name) {
            return Err(LearnError::InvalidConfig(format!(
                "parameter '{name}' defined twice"
            )));
        }
        let var = Var::from_tensor(&value.to_dtype(DType::F32)?)?;
        self.entries.push((name.to_string(), var.clone()));
        Ok(var)
    }

    /// The parameters, in creation order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Var)> {
        self.entries.iter().map(|(n, v)| (n.as_str(), v))
    }

    /// Number of tensors.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Number of scalar parameters.
    pub fn scalar_count(&self) -> usize {
        self.entries.iter().map(|(_, v)| v.elem_count()).sum()
    }

    /// The tensors under their names with a prefix, for one safetensors file holding several sets.
    pub fn named_tensors(&self, prefix: &str) -> Vec<(String, Tensor)> {
        self.entries
            .iter()
            .map(|(n, v)| (format!("{prefix}{n}"), v.as_tensor().clone()))
            .collect()
    }

    /// Sets every parameter from `tensors[prefix + name]`; every one must be present with the same shape.
    pub fn assign_from(
        &self,
        tensors: &HashMap<String, Tensor>,
        prefix: &str,
        path: &Path,
    ) -> Result<(), LearnError> {
        for (name, var) in &self.entries {
            let key = format!("{prefix}{name}");
            let t = tensors
                .get(&key)
                .ok_or_else(|| LearnError::checkpoint(path, format!("no tensor '{key}'")))?;
            if t.dims() != var.dims() {
                return Err(LearnError::checkpoint(
                    path,
                    format!(
                        "'{key}' has shape {:?}, the model needs {:?}",
                        t.dims(),
                        var.dims()
                    ),
                ));
            }
            let values = t.to_dtype(DType::F32)?;
            let flat: Vec<f32> = values.flatten_all()?.to_vec1()?;
            if let Some(bad) = flat.iter().position(|v| !v.is_finite()) {
                return Err(LearnError::checkpoint(
                    path,
                    format!(
                        "'{key}' holds {} at index {bad}: every weight must be finite",
                        flat[bad]
                    ),
                ));
            }
            var.set(&values)?;
        }
        Ok(())
    }

    /// Copies the values of another set of the same layout (target networks).
    pub fn copy_from(&self, other: &ParamSet) -> Result<(), LearnError> {
        self.blend_from(other, 1.0)
    }

    /// Polyak averaging: self = (1 - tau) self + tau other.
    pub fn blend_from(&self, other: &ParamSet, tau: f64) -> Result<(), LearnError> {
        if self.entries.len() != other.entries.len() {
            return Err(LearnError::InvalidConfig(
                "parameter sets differ in layout".into(),
            ));
        }
        for ((_, dst), (_, src)) in self.entries.iter().zip(&other.entries) {
            let blended = if tau >= 1.0 {
                src.as_tensor().copy()?
            } else {
                ((dst.as_tensor() * (1.0 - tau))? + (src.as_tensor() * tau)?)?
            };
            dst.set(&blended)?;
        }
        Ok(())
    }
}

/// Writes named tensors to a safetensors file, atomically (a partial file never replaces a good one).
pub fn save_tensors(tensors: Vec<(String, Tensor)>, path: &Path) -> Result<(), LearnError> {
    let map: HashMap<String, Tensor> = tensors.into_iter().collect();
    vpush_core::write_atomically_with(path, |temp| {
        candle_core::safetensors::save(&map, temp).map_err(|e| e.to_string())
    })
    .map_err(|e| LearnError::checkpoint(path, e))
}

/// Reads a safetensors file.
pub fn load_tensors(path: &Path) -> Result<HashMap<String, Tensor>, LearnError> {
    if !path.exists() {
        return Err(LearnError::checkpoint(path, "file not found"));
    }
    candle_core::safetensors::load(path, &Device::Cpu).map_err(|e| LearnError::checkpoint(path, e))
}
