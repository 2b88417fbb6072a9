//! The native vector environment behind `vpush.VectorShelfViewEnv`: N viewpoint environments stepped on
//! rayon's threads with the interpreter released, with Gymnasium's next-step autoreset (the step after an
//! episode ends resets that environment: its action is ignored, reward 0, neither flag set).
//!
//! Seeds: `reset(seed)` gives environment i the scene `seed + i`; each later episode of environment i takes
//! the seed N above its last, so the episodes of one run never share a scene and a run is reproducible.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use vpush_env::{ViewEnv, OBSERVATION_LEN};

use crate::arrays::values_of;
use crate::error::{env_error, state_error, value_error};
use crate::view_env::{encoder_for, make_env, InfoValues};

struct Slot {
    env: ViewEnv,
    seed: u64,
    /// The last step ended the episode: the next step resets.
    ended: bool,
}

/// One environment's part of a vector step.
struct SlotStep {
    obs: [f32; OBSERVATION_LEN],
    reward: f32,
    terminated: bool,
    truncated: bool,
    info: InfoValues,
}

/// N viewpoint environments.
#[pyclass(module = "vpush._native")]
pub struct VectorViewEnvCore {
    slots: Mutex<Vec<Slot>>,
    truth_metrics: bool,
}

type VectorStep<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

impl VectorViewEnvCore {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Vec<Slot>>> {
        self.slots.lock().map_err(|_| {
            state_error("the vector environment failed in another thread; make a new one")
        })
    }
}

/// Observations (N, 43) and the infos as Gymnasium's vector info: one array per key, and `_key` saying which
/// environments have it.
fn batch<'py>(
    py: Python<'py>,
    steps: &[SlotStep],
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
    let flat: Vec<f32> = steps.iter().flat_map(|s| s.obs).collect();
    let obs = PyArray1::from_vec(py, flat).reshape([steps.len(), OBSERVATION_LEN])?;
    let infos = PyDict::new(py);
    let mut keys: Vec<&str> = Vec::new();
    for s in steps {
        for (k, _) in &s.info.numbers {
            if !keys.contains(&k.as_str()) {
                keys.push(k);
            }
        }
    }
    for key in keys {
        let found: Vec<Option<f64>> = steps
            .iter()
            .map(|s| {
                s.info
                    .numbers
                    .iter()
                    .find(|(k, _)| k == key)
                    .map(|(_, v)| v.as_f64())
            })
            .collect();
        let values: Vec<f64> = found.iter().map(|v| v.unwrap_or(0.0)).collect();
        let present: Vec<bool> = found.iter().map(Option::is_some).collect();
        infos.set_item(key, PyArray1::from_vec(py, values))?;
        infos.set_item(format!("_{key}"), PyArray1::from_vec(py, present))?;
    }
    Ok((obs, infos))
}

fn reset_slot(slot: &mut Slot, truth: bool) -> PyResult<SlotStep> {
    let obs = slot.env.reset_seed(slot.seed).map_err(env_error)?;
    slot.ended = false;
    Ok(SlotStep {
        obs,
        reward: 0.0,
        terminated: false,
        truncated: false,
        info: InfoValues::of_reset(&slot.env, slot.seed, truth),
    })
}

#[pymethods]
impl VectorViewEnvCore {
    /// `num_envs` environments of one configuration (as [`crate::view_env::ViewEnvCore`] takes it).
    #[new]
    #[pyo3(signature = (num_envs, config=None, settings=None, encoder="paper", truth_metrics=false))]
    fn new(
        num_envs: usize,
        config: Option<PathBuf>,
        settings: Option<&str>,
        encoder: &str,
        truth_metrics: bool,
    ) -> PyResult<Self> {
        if !(1..=1024).contains(&num_envs) {
            return Err(value_error(anyhow::anyhow!(
                "num_envs = {num_envs}: between 1 and 1024 environments"
            )));
        }
        let config = crate::settings::load(config, settings)?;
        let encoder = encoder_for(encoder)?;
        let slots = (0..num_envs)
            .map(|i| {
                Ok(Slot {
                    env: make_env(&config, encoder.as_ref())?,
                    seed: i as u64,
                    ended: false,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            slots: Mutex::new(slots),
            truth_metrics,
        })
    }

    /// Resets every environment, environment i on the scene `seeds[i]`: `(observations, infos)`.
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seeds: Vec<u64>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let mut guard = self.lock()?;
        let slots = &mut *guard;
        if seeds.len() != slots.len() {
            return Err(value_error(anyhow::anyhow!(
                "reset: {} seeds for {} environments",
                seeds.len(),
                slots.len()
            )));
        }
        let truth = self.truth_metrics;
        let steps = py.detach(|| {
            slots
                .par_iter_mut()
                .zip(&seeds)
                .map(|(slot, seed)| {
                    slot.seed = *seed;
                    reset_slot(slot, truth)
                })
                .collect::<PyResult<Vec<_>>>()
        })?;
        batch(py, &steps)
    }

    /// Steps every environment with its row of `actions` (N, 5): observations, rewards, terminated,
    /// truncated, infos.
    fn step<'py>(&self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<VectorStep<'py>> {
        let mut guard = self.lock()?;
        let slots = &mut *guard;
        let n = slots.len();
        let (_, values) = values_of::<f32>("actions", actions, &[Some(n), Some(5)])?;
        // Checked before any environment steps, so a bad row changes none of them.
        if let Some((i, v)) = values
            .iter()
            .enumerate()
            .find(|(_, v)| v.is_nan() || v.abs() > 1.0)
        {
            return Err(value_error(anyhow::anyhow!(
                "actions: row {}, value {} is {v}, outside [-1, 1]",
                i / 5,
                i % 5
            )));
        }
        let truth = self.truth_metrics;
        let steps = py.detach(|| {
            slots
                .par_iter_mut()
                .zip(values.par_chunks_exact(5))
                .map(|(slot, row)| {
                    if slot.ended {
                        slot.seed = slot.seed.wrapping_add(n as u64);
                        return reset_slot(slot, truth);
                    }
                    let mut action = [0.0f32; 5];
                    action.copy_from_slice(row);
                    let result = slot.env.step(&action).map_err(env_error)?;
                    slot.ended = result.terminated || result.truncated;
                    let accuracy = truth.then(|| slot.env.accuracy()).flatten();
                    Ok(SlotStep {
                        obs: result.observation,
                        reward: result.reward,
                        terminated: result.terminated,
                        truncated: result.truncated,
                        info: InfoValues::of_step(&result.info, accuracy.as_ref()),
                    })
                })
                .collect::<PyResult<Vec<_>>>()
        })?;
        let (obs, infos) = batch(py, &steps)?;
        let rewards: Vec<f32> = steps.iter().map(|s| s.reward).collect();
        let terminated: Vec<bool> = steps.iter().map(|s| s.terminated).collect();
        let truncated: Vec<bool> = steps.iter().map(|s| s.truncated).collect();
        Ok((
            obs,
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
            infos,
        ))
    }

    /// The number of environments.
    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        Ok(self.lock()?.len())
    }

    /// Views at most per episode.
    #[getter]
    fn max_steps(&self) -> PyResult<usize> {
        Ok(self
            .lock()?
            .first()
            .map_or(0, |s| s.env.termination().max_steps))
    }
}
