//! `vpush/ShelfView-v0`'s engine: the Rust viewpoint environment ([`vpush_env::ViewEnv`]) with the 43-value
//! observation, its info as a dict, the map as arrays, the occupancy picture, and the planners asked for
//! the next view of the running episode.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vpush::config::VpushConfig;
use vpush_env::{MapAccuracy, StepInfo, ViewEnv, OBSERVATION_LEN};
use vpush_views::{plan_next, sample_candidates, Candidate, ViewpointPlanner};

use crate::arrays::values_of;
use crate::error::{env_error, plan_error, state_error, value_error};
use crate::map::Map;

/// The map encoder the observation's 32 latent values come from.
pub fn encoder_for(name: &str) -> PyResult<Option<vpush_learn::VaeEncoder>> {
    let dir = match name {
        "zero" => return Ok(None),
        "paper" => None,
        path => Some(PathBuf::from(path)),
    };
    let dir = vpush::shipped::model_dir(dir.as_deref(), vpush::shipped::Shipped::Paper)
        .map_err(value_error)?;
    let agent = vpush::models::load_learned(&dir, Default::default()).map_err(value_error)?;
    Ok(Some(agent.encoder().clone()))
}

/// A viewpoint environment of `config` with `encoder`.
pub fn make_env(
    config: &VpushConfig,
    encoder: Option<&vpush_learn::VaeEncoder>,
) -> PyResult<ViewEnv> {
    let setup = config.setup().map_err(value_error)?;
    let mut env = ViewEnv::new(&setup);
    if let Some(e) = encoder {
        env.set_encoder(Box::new(e.clone()));
    }
    Ok(env)
}

/// One value of an info dict, typed as Python shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InfoValue {
    /// A measurement.
    Real(f64),
    /// A count or a seed.
    Count(u64),
    /// A flag.
    Flag(bool),
}

impl InfoValue {
    /// As a number, for the vector environment's arrays (a flag is 0 or 1).
    pub fn as_f64(self) -> f64 {
        match self {
            Self::Real(v) => v,
            Self::Count(v) => v as f64,
            Self::Flag(v) => f64::from(u8::from(v)),
        }
    }
}

/// The info of a step or a reset.
#[derive(Clone, Debug, Default)]
pub struct InfoValues {
    /// Name and value.
    pub numbers: Vec<(String, InfoValue)>,
    /// For a step: what a refused pose would have hit (`Some(None)` when nothing); `None` for a reset.
    pub collision_with: Option<Option<String>>,
}

fn named(name: &str, value: InfoValue) -> (String, InfoValue) {
    (name.to_string(), value)
}

impl InfoValues {
    /// A step's info, with the truth metrics when they were computed.
    pub fn of_step(info: &StepInfo, accuracy: Option<&MapAccuracy>) -> Self {
        use InfoValue::{Count, Flag, Real};
        let mut numbers = vec![
            named("entropy", Real(f64::from(info.entropy))),
            named("coverage", Real(f64::from(info.coverage))),
            named("ig", Real(f64::from(info.ig))),
            named("motion_cost_m", Real(f64::from(info.motion_cost_m))),
            named("collision", Flag(info.collision)),
            named("unreachable", Flag(info.unreachable)),
            named("joint_path_rad", Real(info.joint_path_rad)),
            named("steps", Count(info.steps as u64)),
        ];
        numbers.extend(accuracy_numbers(accuracy));
        Self {
            numbers,
            collision_with: Some(info.collision_with.clone()),
        }
    }

    /// A reset's info.
    pub fn of_reset(env: &ViewEnv, seed: u64, truth: bool) -> Self {
        use InfoValue::{Count, Real};
        let map = env.map();
        let mut numbers = vec![
            named("entropy", Real(map.map_or(1.0, |m| f64::from(m.entropy())))),
            named(
                "coverage",
                Real(map.map_or(0.0, |m| f64::from(m.coverage()))),
            ),
            named("entropy_3p", Real(env.entropy_3p().map_or(1.0, f64::from))),
            named("seed", Count(seed)),
        ];
        if truth {
            numbers.extend(accuracy_numbers(env.accuracy().as_ref()));
        }
        Self {
            numbers,
            collision_with: None,
        }
    }

    /// As a Python dict.
    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (name, value) in &self.numbers {
            match *value {
                InfoValue::Real(v) => dict.set_item(name, v)?,
                InfoValue::Count(v) => dict.set_item(name, v)?,
                InfoValue::Flag(v) => dict.set_item(name, v)?,
            }
        }
        if let Some(what) = &self.collision_with {
            dict.set_item("collision_with", what.clone())?;
        }
        Ok(dict)
    }
}

/// The truth metrics ([`MapAccuracy`]) by their field names: cell counts as counts, the rest as measurements.
fn accuracy_numbers(accuracy: Option<&MapAccuracy>) -> Vec<(String, InfoValue)> {
    let Some(value) = accuracy.and_then(|a| serde_json::to_value(a).ok()) else {
        return Vec::new();
    };
    value
        .as_object()
        .map(|fields| {
            fields
                .iter()
                .filter_map(|(k, v)| {
                    let value = match v.as_u64() {
                        Some(n) if v.is_u64() => InfoValue::Count(n),
                        _ => InfoValue::Real(v.as_f64()?),
                    };
                    Some((k.clone(), value))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The action array of a step, checked for shape.
pub fn action_of(action: &Bound<'_, PyAny>) -> PyResult<[f32; 5]> {
    let (_, values) = values_of("action", action, &[Some(5)])?;
    let mut out = [0.0; 5];
    out.copy_from_slice(&values);
    Ok(out)
}

/// The occupancy picture of a map as an RGB array (rows, columns, 3).
pub fn picture_array<'py>(
    py: Python<'py>,
    map: &vpush_map::OccupancyHeightMap,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let image = vpush_plot::map_pictures::occupancy_picture(map).into_image();
    let (w, h) = (image.width() as usize, image.height() as usize);
    PyArray1::from_vec(py, image.into_raw()).reshape([h, w, 3])
}

/// The dict observation's map layers: states and heights.
type Layers<'py> = (
    Bound<'py, numpy::PyArray2<i8>>,
    Bound<'py, numpy::PyArray2<f32>>,
);

/// The planners and candidate views of the running episode, for `plan`.
struct Planning {
    planners: HashMap<String, Box<dyn ViewpointPlanner>>,
    candidates: Option<Vec<Candidate>>,
    visited: Vec<bool>,
    step: usize,
}

struct State {
    env: ViewEnv,
    config: VpushConfig,
    seed: Option<u64>,
    truth_metrics: bool,
    planning: Planning,
    /// Wall time of the Rust work of the last reset or step, seconds: beside the results, for measuring what
    /// the Python layer adds.
    last_call_s: f64,
}

/// The native viewpoint environment behind `vpush.ShelfViewEnv`.
#[pyclass(module = "vpush._native")]
pub struct ViewEnvCore {
    state: Mutex<State>,
}

impl State {
    /// The episode's map, or the error of a call before the first reset.
    fn map(&self) -> PyResult<&vpush_map::OccupancyHeightMap> {
        self.env
            .map()
            .ok_or_else(|| state_error("environment: no episode; call reset"))
    }
}

impl ViewEnvCore {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, State>> {
        self.state
            .lock()
            .map_err(|_| state_error("the environment failed in another thread; make a new one"))
    }
}

#[pymethods]
impl ViewEnvCore {
    /// An environment of the configuration `config` (a TOML path) with `settings` (JSON) over it; the
    /// observation's map latent from `encoder` ("paper": the shipped VAE, "zero", or a model directory).
    #[new]
    #[pyo3(signature = (config=None, settings=None, encoder="paper", truth_metrics=true))]
    fn new(
        config: Option<PathBuf>,
        settings: Option<&str>,
        encoder: &str,
        truth_metrics: bool,
    ) -> PyResult<Self> {
        let config = crate::settings::load(config, settings)?;
        let env = make_env(&config, encoder_for(encoder)?.as_ref())?;
        Ok(Self {
            state: Mutex::new(State {
                env,
                config,
                seed: None,
                truth_metrics,
                last_call_s: 0.0,
                planning: Planning {
                    planners: HashMap::new(),
                    candidates: None,
                    visited: Vec::new(),
                    step: 0,
                },
            }),
        })
    }

    /// Samples and settles the scene of `seed`, maps it from 3P: `(observation, info)`.
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let mut guard = self.lock()?;
        let state = &mut *guard;
        let (obs, info) = py.detach(|| {
            let start = Instant::now();
            let obs = state.env.reset_seed(seed).map_err(env_error)?;
            let info = InfoValues::of_reset(&state.env, seed, state.truth_metrics);
            state.seed = Some(seed);
            state.planning.planners.clear();
            state.planning.candidates = None;
            state.planning.step = 0;
            state.last_call_s = start.elapsed().as_secs_f64();
            Ok::<_, PyErr>((obs, info))
        })?;
        Ok((PyArray1::from_slice(py, &obs), info.to_dict(py)?))
    }

    /// Moves to a normalised action: `(observation, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f32,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let action = action_of(action)?;
        let mut guard = self.lock()?;
        let state = &mut *guard;
        let (result, info) = py.detach(|| {
            let start = Instant::now();
            let result = state.env.step(&action).map_err(env_error)?;
            let accuracy = state.truth_metrics.then(|| state.env.accuracy()).flatten();
            let info = InfoValues::of_step(&result.info, accuracy.as_ref());
            state.last_call_s = start.elapsed().as_secs_f64();
            Ok::<_, PyErr>((result, info))
        })?;
        let dict = info.to_dict(py)?;
        dict.set_item("pose", result.info.pose.to_array().to_vec())?;
        dict.set_item("joints", result.info.joints.to_vec())?;
        Ok((
            PyArray1::from_slice(py, &result.observation),
            result.reward,
            result.terminated,
            result.truncated,
            dict,
        ))
    }

    /// The observation now.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = self.lock()?.env.observation().map_err(env_error)?;
        Ok(PyArray1::from_slice(py, &obs))
    }

    /// The map's layers as the dict observation holds them: cell states (see `Map.state`) and heights above the
    /// board (clamped to [0, `MAX_HEIGHT_M`], 0 where unobserved), each (rows, cols), computed without copying
    /// the map.
    fn layers<'py>(&self, py: Python<'py>) -> PyResult<Layers<'py>> {
        let state = self.lock()?;
        let map = state.map()?;
        let g = map.grid();
        let heights: Vec<f32> = (0..g.cell_count())
            .map(|i| crate::map::observed_height(map, i))
            .collect();
        Ok((
            PyArray1::from_vec(py, crate::map::state_codes(map)).reshape([g.rows, g.cols])?,
            PyArray1::from_vec(py, heights).reshape([g.rows, g.cols])?,
        ))
    }

    /// A copy of the map now.
    fn map(&self) -> PyResult<Map> {
        Ok(Map::from_map(self.lock()?.map()?.clone()))
    }

    /// The occupancy picture of the map, (rows, columns, 3) RGB.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        picture_array(py, self.lock()?.map()?)
    }

    /// The scene as it is now, as JSON (what `vpush scene` prints).
    fn scene_json(&self) -> PyResult<String> {
        let state = self.lock()?;
        let scene = state
            .env
            .scene()
            .ok_or_else(|| state_error("environment: no episode; call reset"))?;
        serde_json::to_string(scene).map_err(value_error)
    }

    /// The next view `planner` chooses for the running episode, as an action; candidates are sampled as the
    /// evaluation samples them (`eval.candidates` from the episode's seed), each visited once.
    fn plan<'py>(&self, py: Python<'py>, planner: &str) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let mut guard = self.lock()?;
        let state = &mut *guard;
        let action = py.detach(|| {
            let seed = state
                .seed
                .ok_or_else(|| state_error("environment: no episode; call reset"))?;
            if state.planning.candidates.is_none() {
                let arm = state
                    .env
                    .arm()
                    .ok_or_else(|| state_error("environment: no episode; call reset"))?;
                let eval = &state.config.eval;
                let candidates = sample_candidates(
                    eval.candidates,
                    seed,
                    state.env.action_space(),
                    state.env.setup().camera(),
                    &eval.gain,
                    arm,
                )
                .map_err(plan_error)?;
                state.planning.visited = vec![false; candidates.len()];
                state.planning.candidates = Some(candidates);
            }
            if !state.planning.planners.contains_key(planner) {
                let mut made = crate::world::planner_named(planner, &state.config)?;
                made.reset(seed);
                state.planning.planners.insert(planner.to_string(), made);
            }
            let planning = &mut state.planning;
            let (Some(candidates), Some(chosen)) = (
                planning.candidates.as_ref(),
                planning.planners.get_mut(planner),
            ) else {
                return Err(state_error("no planner"));
            };
            let planned = plan_next(
                &state.env,
                chosen.as_mut(),
                candidates,
                &mut planning.visited,
                planning.step,
            )
            .map_err(plan_error)?;
            planning.step += 1;
            Ok::<_, PyErr>(state.env.action_space().to_action(&planned.pose))
        })?;
        Ok(PyArray1::from_slice(py, &action))
    }

    /// The map's grid (rows, cols).
    fn map_shape(&self) -> PyResult<(usize, usize)> {
        crate::map::grid_shape(self.lock()?.env.setup())
    }

    /// The effective configuration as TOML.
    fn config_toml(&self) -> PyResult<String> {
        self.lock()?.config.to_toml().map_err(value_error)
    }

    /// Milliseconds the last reset or step spent in Rust (rendering, integration, the arm, the metrics).
    #[getter]
    fn last_call_ms(&self) -> PyResult<f64> {
        Ok(self.lock()?.last_call_s * 1e3)
    }

    /// Views at most per episode (the environment truncates there).
    #[getter]
    fn max_steps(&self) -> PyResult<usize> {
        Ok(self.lock()?.env.termination().max_steps)
    }

    /// The length of the observation.
    #[getter]
    fn observation_len(&self) -> usize {
        OBSERVATION_LEN
    }
}
