//! The 2.5D map as a Python object: integrate numpy depth images with intrinsics and a `world_from_camera`
//! pose, and read every layer as a numpy array of (rows along world y, columns along world x).
//!
//! The stored layers (`log_odds`, `height_m`, `labels`, `observations`) are read-only numpy views of the
//! map's own memory, without a copy: the map allocates each layer once and only writes it in place, and a view
//! holds a reference to its `Map`, so the memory outlives the view. Integration keeps the interpreter held,
//! so no Python code reads a view while it changes; a view shows the map as it is now (take `.copy()` to keep
//! a state). The derived layers (`state`, `probability`) are computed, so they are copies.

use std::path::PathBuf;

use numpy::ndarray::ArrayView2;
use numpy::{PyArray2, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vpush_map::{CellState, DepthImage, OccupancyHeightMap, PinholeIntrinsics};

use crate::arrays::{all_finite, rigid_transform, values_of};
use crate::error::value_error;

/// The map behind `vpush.Map`.
#[pyclass(module = "vpush._native")]
pub struct Map {
    inner: OccupancyHeightMap,
}

impl Map {
    /// Wraps a map.
    pub fn from_map(inner: OccupancyHeightMap) -> Self {
        Self { inner }
    }

    /// The map.
    pub fn inner(&self) -> &OccupancyHeightMap {
        &self.inner
    }
}

/// A read-only numpy view of one of `this` map's layers.
fn layer_view<'py, T: numpy::Element>(
    this: Bound<'py, Map>,
    layer: fn(&OccupancyHeightMap) -> &[T],
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let map = this.borrow();
    let grid = map.inner.grid();
    let view = ArrayView2::from_shape((grid.rows, grid.cols), layer(&map.inner))
        .map_err(|e| PyValueError::new_err(format!("layer shape: {e}")))?;
    // SAFETY: the layer is a Vec the map allocated once and never reallocates (it is written only in place),
    // and the array holds `this` as its base object, so the memory lives as long as the array.
    let array = unsafe { PyArray2::borrow_from_array(&view, this.clone().into_any()) };
    drop(map);
    array.readwrite().make_nonwriteable();
    Ok(array)
}

/// A computed layer as a new array.
fn computed<'py, T: numpy::Element>(
    py: Python<'py>,
    map: &OccupancyHeightMap,
    values: Vec<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let grid = map.grid();
    numpy::PyArray1::from_vec(py, values).reshape([grid.rows, grid.cols])
}

/// Intrinsics from a dict with width, height, fx, fy, cx, cy.
fn intrinsics_of(dict: &Bound<'_, PyDict>) -> PyResult<PinholeIntrinsics> {
    let get = |key: &str| -> PyResult<Bound<'_, PyAny>> {
        dict.get_item(key)?.ok_or_else(|| {
            PyValueError::new_err(format!(
                "intrinsics: no '{key}' (need width, height, fx, fy, cx, cy)"
            ))
        })
    };
    let k = PinholeIntrinsics {
        width: get("width")?.extract()?,
        height: get("height")?.extract()?,
        fx: get("fx")?.extract()?,
        fy: get("fy")?.extract()?,
        cx: get("cx")?.extract()?,
        cy: get("cy")?.extract()?,
    };
    k.validate().map_err(value_error)?;
    Ok(k)
}

/// Intrinsics as the dict `intrinsics_of` reads.
pub fn intrinsics_dict<'py>(
    py: Python<'py>,
    k: &PinholeIntrinsics,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("width", k.width)?;
    dict.set_item("height", k.height)?;
    dict.set_item("fx", k.fx)?;
    dict.set_item("fy", k.fy)?;
    dict.set_item("cx", k.cx)?;
    dict.set_item("cy", k.cy)?;
    Ok(dict)
}

/// Cell state codes of the `state` layer (0 unknown, 1 free, 2 occupied, 3 uncertain).
pub const STATE_CODES: [(CellState, i8); 4] = [
    (CellState::Unknown, 0),
    (CellState::Free, 1),
    (CellState::Occupied, 2),
    (CellState::Uncertain, 3),
];

fn code_of(state: CellState) -> i8 {
    STATE_CODES
        .iter()
        .find(|(s, _)| *s == state)
        .map_or(0, |(_, c)| *c)
}

/// Every cell's state code, in cell order.
pub fn state_codes(map: &OccupancyHeightMap) -> Vec<i8> {
    (0..map.grid().cell_count())
        .map(|i| code_of(map.state_at(i)))
        .collect()
}

#[pymethods]
impl Map {
    /// An empty map of the configuration (board height and evaluation region from its shelf).
    #[new]
    #[pyo3(signature = (config=None, settings=None))]
    fn new(config: Option<PathBuf>, settings: Option<&str>) -> PyResult<Self> {
        let config = crate::settings::load(config, settings)?;
        let setup = config.setup().map_err(value_error)?;
        Ok(Self::from_map(setup.new_map().map_err(value_error)?))
    }

    /// Integrates a depth image (float32 metres, (height, width); NaN, 0 or negative: no measurement), with
    /// an optional label image (uint16), taken with `intrinsics` (dict) from `world_from_camera` (4 x 4,
    /// optical frame x right, y down, z forward). Returns what the frame did.
    #[pyo3(signature = (depth, intrinsics, world_from_camera, labels=None))]
    fn integrate<'py>(
        &mut self,
        py: Python<'py>,
        depth: &Bound<'py, PyAny>,
        intrinsics: &Bound<'py, PyDict>,
        world_from_camera: &Bound<'py, PyAny>,
        labels: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let k = intrinsics_of(intrinsics)?;
        let shape = [Some(k.height as usize), Some(k.width as usize)];
        let (_, depth_m) = values_of("depth", depth, &shape)?;
        let labels = match &labels {
            Some(l) => Some(values_of("labels", l, &shape)?.1),
            None => None,
        };
        let (_, pose) = values_of("world_from_camera", world_from_camera, &[Some(4), Some(4)])?;
        let world_from_camera = rigid_transform("world_from_camera", &pose)?;
        let image = DepthImage::new(k.width, k.height, depth_m, labels).map_err(value_error)?;
        let stats = self
            .inner
            .integrate(&image, &k, &world_from_camera)
            .map_err(value_error)?;
        let dict = PyDict::new(py);
        if let Some(fields) = serde_json::to_value(stats)
            .ok()
            .and_then(|v| v.as_object().cloned())
        {
            for (key, value) in fields {
                dict.set_item(key, value.as_u64().unwrap_or(0))?;
            }
        }
        Ok(dict)
    }

    /// Log-odds of occupancy (0 where never observed), a view.
    #[getter]
    fn log_odds(this: Bound<'_, Self>) -> PyResult<Bound<'_, PyArray2<f32>>> {
        layer_view(this, OccupancyHeightMap::log_odds)
    }

    /// Height of the highest hit above the board top, metres (NaN where never observed), a view.
    #[getter]
    fn height_m(this: Bound<'_, Self>) -> PyResult<Bound<'_, PyArray2<f32>>> {
        layer_view(this, OccupancyHeightMap::height_m)
    }

    /// Object label of the highest hit (65535 where none), a view.
    #[getter]
    fn labels(this: Bound<'_, Self>) -> PyResult<Bound<'_, PyArray2<u16>>> {
        layer_view(this, OccupancyHeightMap::labels)
    }

    /// Frames that observed each cell (0: unknown), a view.
    #[getter]
    fn observations(this: Bound<'_, Self>) -> PyResult<Bound<'_, PyArray2<u16>>> {
        layer_view(this, OccupancyHeightMap::observation_counts)
    }

    /// Cell states: 0 unknown, 1 free, 2 occupied, 3 uncertain (a copy).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i8>>> {
        computed(py, &self.inner, state_codes(&self.inner))
    }

    /// Occupancy probability (0.5 where never observed, a copy).
    #[getter]
    fn probability<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        computed(py, &self.inner, self.inner.probability_layer())
    }

    /// h(M): the unknown fraction of the evaluation region.
    fn entropy(&self) -> f32 {
        self.inner.entropy()
    }

    /// The observed fraction of the evaluation region.
    fn coverage(&self) -> f32 {
        self.inner.coverage()
    }

    /// Cells of the evaluation region by state.
    fn state_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.inner.state_counts();
        let dict = PyDict::new(py);
        dict.set_item("unknown", c.unknown)?;
        dict.set_item("free", c.free)?;
        dict.set_item("occupied", c.occupied)?;
        dict.set_item("uncertain", c.uncertain)?;
        Ok(dict)
    }

    /// The grid: rows, cols, cell size, the world x and y of cell (0, 0)'s outer corner, the evaluation region.
    fn geometry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = self.inner.grid();
        let r = self.inner.evaluation_region();
        let dict = PyDict::new(py);
        dict.set_item("rows", g.rows)?;
        dict.set_item("cols", g.cols)?;
        dict.set_item("cell_size_m", g.cell_size_m)?;
        dict.set_item("x_min_m", g.x_min_m)?;
        dict.set_item("y_min_m", g.y_min_m)?;
        dict.set_item("evaluation_rows", (r.row_begin, r.row_end))?;
        dict.set_item("evaluation_cols", (r.col_begin, r.col_end))?;
        dict.set_item("board_top_z_m", self.inner.config().board_top_z_m)?;
        Ok(dict)
    }

    /// The occupancy picture, (rows, columns, 3) RGB.
    fn picture<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        crate::view_env::picture_array(py, &self.inner)
    }

    /// An independent copy.
    fn copy(&self) -> Self {
        Self::from_map(self.inner.clone())
    }

    /// Forgets everything (every cell unknown).
    fn clear(&mut self) {
        self.inner.clear();
    }

    fn __repr__(&self) -> String {
        let g = self.inner.grid();
        format!(
            "Map({} x {} cells of {} m, h(M) = {:.4}, coverage = {:.4})",
            g.rows,
            g.cols,
            g.cell_size_m,
            self.inner.entropy(),
            self.inner.coverage()
        )
    }
}

/// Largest height the observations hold, metres (the Python spaces' bound).
pub const MAX_HEIGHT_M: f32 = 2.0;

/// The height layer as observations show it: metres above the board, clamped to [0, `MAX_HEIGHT_M`] (sensor
/// noise reads a little below the board top), 0 where never observed.
pub fn observed_height(map: &OccupancyHeightMap, index: usize) -> f32 {
    let h = map.height_m()[index];
    if h.is_finite() {
        h.clamp(0.0, MAX_HEIGHT_M)
    } else {
        0.0
    }
}

/// The (rows, cols) of a setup's map, what the observation spaces are sized by before any episode.
pub fn grid_shape(setup: &vpush_env::Setup) -> PyResult<(usize, usize)> {
    let grid = vpush_map::GridGeometry::from_config(setup.map()).map_err(value_error)?;
    Ok((grid.rows, grid.cols))
}

/// Checks a pose array of five values (x, y, z metres, yaw, pitch degrees).
pub fn pose_of(values: &[f32]) -> PyResult<vpush_sim::ToolTipPose> {
    all_finite("pose", values)?;
    let mut v = [0.0; 5];
    v.copy_from_slice(values);
    Ok(vpush_sim::ToolTipPose::from_array(v))
}
