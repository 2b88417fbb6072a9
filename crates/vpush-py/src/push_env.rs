//! `vpush/ShelfPush-v0`'s engine: the viewpoint-push pipeline one push at a time ([`vpush_push::PushEnv`]).
//! The observation offers up to `max_proposals` executable pushes (start, direction, length, object label)
//! with a mask, and the map's unknown, occupied and height layers; the action picks a slot. A slot without a
//! push behind it pushes nothing and counts as a step, so a random agent's episode ends too.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vpush_map::OccupancyHeightMap;
use vpush_push::{PushEnv, PushStep};

use crate::error::{push_error, state_error, value_error};
use crate::view_env::{encoder_for, make_env, picture_array};

/// Values per offered push: start x, start y (metres), direction x, direction y (unit), length (metres),
/// object label.
pub const PROPOSAL_FEATURES: usize = 6;

/// Map layers of the observation: unknown (1) or known (0), occupied (1) or not, height above the board
/// (metres, 0 where unobserved).
pub const MAP_LAYERS: usize = 3;

struct State {
    env: PushEnv,
    max_proposals: usize,
    truth_metrics: bool,
}

/// The native viewpoint-push environment behind `vpush.ShelfPushEnv`.
#[pyclass(module = "vpush._native")]
pub struct PushEnvCore {
    state: Mutex<State>,
}

type Observation<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<i8>>,
    Bound<'py, PyArray3<f32>>,
);

/// The map's observation layers, (3, rows, cols).
fn map_layers(map: &OccupancyHeightMap) -> Vec<f32> {
    let n = map.grid().cell_count();
    let mut out = vec![0.0f32; MAP_LAYERS * n];
    for i in 0..n {
        out[i] = f32::from(u8::from(map.counts_as_unknown(i)));
        out[n + i] = f32::from(u8::from(map.state_at(i) == vpush_map::CellState::Occupied));
        out[2 * n + i] = crate::map::observed_height(map, i);
    }
    out
}

impl PushEnvCore {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, State>> {
        self.state
            .lock()
            .map_err(|_| state_error("the environment failed in another thread; make a new one"))
    }
}

fn observation<'py>(py: Python<'py>, state: &State) -> PyResult<Observation<'py>> {
    let k = state.max_proposals;
    let mut features = vec![0.0f32; k * PROPOSAL_FEATURES];
    let mut mask = vec![0i8; k];
    for (slot, p) in state.env.proposals().iter().take(k).enumerate() {
        let [dx, dy] = p.direction();
        let row = [
            p.start_m[0],
            p.start_m[1],
            dx,
            dy,
            p.length_m,
            f32::from(p.object_label),
        ];
        features[slot * PROPOSAL_FEATURES..(slot + 1) * PROPOSAL_FEATURES].copy_from_slice(&row);
        mask[slot] = 1;
    }
    let map = state
        .env
        .view_env()
        .map()
        .ok_or_else(|| state_error("environment: no episode; call reset"))?;
    let grid = map.grid();
    Ok((
        PyArray1::from_vec(py, features).reshape([k, PROPOSAL_FEATURES])?,
        PyArray1::from_vec(py, mask),
        PyArray1::from_vec(py, map_layers(map)).reshape([MAP_LAYERS, grid.rows, grid.cols])?,
    ))
}

fn info<'py>(
    py: Python<'py>,
    state: &State,
    step: Option<&PushStep>,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    let view_env = state.env.view_env();
    if let Some(map) = view_env.map() {
        dict.set_item("entropy", map.entropy())?;
        dict.set_item("coverage", map.coverage())?;
    }
    dict.set_item("proposals", state.env.proposals().len())?;
    if let Some(views) = state.env.views() {
        dict.set_item("entropy_3p", views.entropy_3p)?;
        dict.set_item("views", views.views)?;
    }
    if let Some(step) = step {
        dict.set_item("pushed", step.outcome.is_some())?;
        if let Some(o) = &step.outcome {
            dict.set_item("displacement_m", o.total_displacement_m)?;
            dict.set_item("dropped", o.dropped.len())?;
            dict.set_item("blocked", o.blocked)?;
            dict.set_item("stalled", o.stalled)?;
        }
        dict.set_item("entropy_before", step.entropy_before)?;
    }
    if state.truth_metrics {
        if let Some(a) = view_env.accuracy() {
            dict.set_item("miou", a.miou)?;
            dict.set_item("occupied_iou", a.occupied_iou)?;
            dict.set_item("free_iou", a.free_iou)?;
            dict.set_item("false_free_rate", a.false_free_rate)?;
        }
    }
    Ok(dict)
}

#[pymethods]
impl PushEnvCore {
    /// The pipeline of `config` with `settings` over it, viewing with `planner` between pushes.
    #[new]
    #[pyo3(signature = (config=None, settings=None, planner="gmc", encoder="zero", max_proposals=128, truth_metrics=true))]
    fn new(
        config: Option<PathBuf>,
        settings: Option<&str>,
        planner: &str,
        encoder: &str,
        max_proposals: usize,
        truth_metrics: bool,
    ) -> PyResult<Self> {
        if !(1..=4096).contains(&max_proposals) {
            return Err(value_error(anyhow::anyhow!(
                "max_proposals = {max_proposals}: between 1 and 4096"
            )));
        }
        let config = crate::settings::load(config, settings)?;
        let view_env = make_env(&config, encoder_for(encoder)?.as_ref())?;
        let planner = crate::world::planner_named(planner, &config)?;
        let env = PushEnv::new(
            view_env,
            planner,
            config.push.pipeline.clone(),
            config.eval.gain.clone(),
            config.push.utility.clone(),
        )
        .map_err(push_error)?;
        Ok(Self {
            state: Mutex::new(State {
                env,
                max_proposals,
                truth_metrics,
            }),
        })
    }

    /// Maps the scene of `seed` (3P and the first viewpoint phase): `((proposals, mask, map), info)`.
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Observation<'py>, Bound<'py, PyDict>)> {
        let mut guard = self.lock()?;
        let state = &mut *guard;
        py.detach(|| state.env.reset(seed).map(|_| ()))
            .map_err(push_error)?;
        Ok((observation(py, state)?, info(py, state, None)?))
    }

    /// Pushes the proposal in `slot` (a slot without one pushes nothing): `(observation, reward, terminated,
    /// truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        slot: i64,
    ) -> PyResult<(Observation<'py>, f32, bool, bool, Bound<'py, PyDict>)> {
        let mut guard = self.lock()?;
        let state = &mut *guard;
        let k = state.max_proposals;
        let Some(slot) = usize::try_from(slot).ok().filter(|s| *s < k) else {
            return Err(value_error(anyhow::anyhow!(
                "action {slot}: a slot from 0 to {}",
                k - 1
            )));
        };
        let offered = slot < state.env.proposals().len();
        let step = py
            .detach(|| {
                if offered {
                    state.env.step(slot)
                } else {
                    state.env.pass()
                }
            })
            .map_err(push_error)?;
        Ok((
            observation(py, state)?,
            step.reward,
            step.terminated,
            step.truncated,
            info(py, state, Some(&step))?,
        ))
    }

    /// Which slots hold a push (for maskable agents).
    fn action_mask<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let state = self.lock()?;
        let n = state.env.proposals().len().min(state.max_proposals);
        let mask: Vec<bool> = (0..state.max_proposals).map(|i| i < n).collect();
        Ok(PyArray1::from_vec(py, mask))
    }

    /// The occupancy picture of the map.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let state = self.lock()?;
        let map = state
            .env
            .view_env()
            .map()
            .ok_or_else(|| state_error("environment: no episode; call reset"))?;
        picture_array(py, map)
    }

    /// The map's grid (rows, cols).
    fn map_shape(&self) -> PyResult<(usize, usize)> {
        crate::map::grid_shape(self.lock()?.env.view_env().setup())
    }

    /// Slots of the action.
    #[getter]
    fn max_proposals(&self) -> PyResult<usize> {
        Ok(self.lock()?.max_proposals)
    }
}
