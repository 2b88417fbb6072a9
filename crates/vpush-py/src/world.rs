//! The simulated world as Python objects: scenes from seeds or JSON, depth and label images from any camera
//! pose, the 3P map, and the viewpoint planners asked for the next view of a map.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vpush::config::VpushConfig;
use vpush::models::{ModelDirs, ViewPlanners, MODEL_PLANNERS};
use vpush_env::{run_three_p, Setup, World as SimWorld};
use vpush_sim::Scene;
use vpush_views::{sample_candidates, PlanContext, PLANNER_NAMES};

use crate::arrays::{transform_rows, values_of};
use crate::error::{env_error, plan_error, value_error};
use crate::map::{intrinsics_dict, pose_of, Map};

/// A scene: the shelf and its objects' shapes and poses.
#[pyclass(module = "vpush._native", name = "Scene")]
#[derive(Clone)]
pub struct PyScene {
    pub(crate) scene: Scene,
}

#[pymethods]
impl PyScene {
    /// A scene from its JSON (what `vpush scene` and `Scene.to_json` write).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let scene: Scene = serde_json::from_str(text).map_err(value_error)?;
        Ok(Self { scene })
    }

    /// The scene as JSON.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.scene).map_err(value_error)
    }

    /// The seed it was sampled from, if any.
    #[getter]
    fn seed(&self) -> Option<u64> {
        self.scene.seed
    }

    /// Its objects: name, label, position (metres) and orientation (quaternion x, y, z, w) of each.
    fn objects<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.scene
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let dict = PyDict::new(py);
                dict.set_item("name", o.name.clone())?;
                dict.set_item("label", vpush_sim::FIRST_OBJECT_LABEL + i as u16)?;
                dict.set_item("position_m", o.position().to_array().to_vec())?;
                dict.set_item("orientation_xyzw", o.orientation().to_array().to_vec())?;
                Ok(dict)
            })
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene(seed={:?}, {} objects)",
            self.scene.seed,
            self.scene.objects.len()
        )
    }
}

/// A depth image (metres) and its label image.
type DepthAndLabels<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<u16>>);

/// A fresh planner by name, with the shipped models for the learned ones.
pub fn planner_named(
    name: &str,
    config: &VpushConfig,
) -> PyResult<Box<dyn vpush_views::ViewpointPlanner>> {
    let dirs = ModelDirs {
        learned: None,
        paper: None,
    };
    ViewPlanners::for_names(&[name], dirs, config)
        .and_then(|p| Ok(p.make(name)?))
        .map_err(value_error)
}

/// The planners `plan` knows.
#[pyfunction]
pub fn planner_names() -> Vec<&'static str> {
    PLANNER_NAMES
        .iter()
        .chain(&MODEL_PLANNERS)
        .copied()
        .collect()
}

/// The world of a configuration: shelf, scene sampling, physics, camera, map and arm.
#[pyclass(module = "vpush._native")]
pub struct World {
    setup: Setup,
    config: VpushConfig,
}

#[pymethods]
impl World {
    /// The world of `config` (a TOML path) with `settings` (JSON) over it.
    #[new]
    #[pyo3(signature = (config=None, settings=None))]
    fn new(config: Option<PathBuf>, settings: Option<&str>) -> PyResult<Self> {
        let config = crate::settings::load(config, settings)?;
        let setup = config.setup().map_err(value_error)?;
        Ok(Self { setup, config })
    }

    /// Samples and settles the scene of `seed`.
    fn sample_scene(&self, py: Python<'_>, seed: u64) -> PyResult<PyScene> {
        let scene = py
            .detach(|| self.setup.sample_scene(seed))
            .map_err(env_error)?;
        Ok(PyScene { scene })
    }

    /// Settles a scene given by hand (from JSON) in this world's shelf, as `vpush map --scene` does.
    fn adopt_scene(&self, scene: &PyScene) -> PyResult<PyScene> {
        let scene = self
            .setup
            .adopt_scene(scene.scene.clone())
            .map_err(env_error)?;
        Ok(PyScene { scene })
    }

    /// The camera's intrinsics.
    fn intrinsics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let k = self.setup.camera().intrinsics().map_err(value_error)?;
        intrinsics_dict(py, &k)
    }

    /// The camera pose (4 x 4 `world_from_camera`, optical frame) of a tool-tip pose (x, y, z metres, yaw,
    /// pitch degrees).
    fn world_from_camera<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let pose = pose_of(&values_of("pose", pose, &[Some(5)])?.1)?;
        let transform = self
            .setup
            .camera()
            .world_from_camera(&pose)
            .map_err(value_error)?;
        let rows = transform_rows(&transform);
        PyArray1::from_vec(py, rows.concat()).reshape([4, 4])
    }

    /// The depth (float32 metres, NaN where nothing is measured) and label (uint16) images of `scene` from a
    /// tool-tip pose, with the sensor noise of `noise_seed` when the camera's noise model is on.
    #[pyo3(signature = (scene, pose, noise_seed=0))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        scene: &PyScene,
        pose: &Bound<'py, PyAny>,
        noise_seed: u64,
    ) -> PyResult<DepthAndLabels<'py>> {
        let pose = pose_of(&values_of("pose", pose, &[Some(5)])?.1)?;
        let image = py.detach(|| {
            let renderer = self.setup.renderer(&scene.scene).map_err(env_error)?;
            let world_from_camera = self
                .setup
                .camera()
                .world_from_camera(&pose)
                .map_err(value_error)?;
            renderer
                .capture(&world_from_camera, noise_seed)
                .map_err(value_error)
        })?;
        let (w, h) = (image.width() as usize, image.height() as usize);
        let depth = PyArray1::from_slice(py, image.depth_m()).reshape([h, w])?;
        let labels = image
            .labels()
            .map(<[u16]>::to_vec)
            .unwrap_or_else(|| vec![0; w * h]);
        Ok((depth, PyArray1::from_vec(py, labels).reshape([h, w])?))
    }

    /// The map of `scene` after the three initial views (3P), the arm moving there from home.
    #[pyo3(signature = (scene, seed=0))]
    fn three_p(&self, py: Python<'_>, scene: &PyScene, seed: u64) -> PyResult<Map> {
        let run = py.detach(|| {
            let renderer = self.setup.renderer(&scene.scene)?;
            let arm = self.setup.arm(&scene.scene);
            run_three_p(&self.setup, &renderer, &arm, seed)
        });
        Ok(Map::from_map(run.map_err(env_error)?.map))
    }

    /// An empty map of this world.
    fn new_map(&self) -> PyResult<Map> {
        Ok(Map::from_map(self.setup.new_map().map_err(env_error)?))
    }

    /// The next view `planner` chooses on `map` of `scene` with the camera at `pose` (default: home): the
    /// tool-tip pose (x, y, z, yaw, pitch) and the candidate's index. Candidates are sampled from `seed` as an
    /// evaluation samples them; `visited` lists candidates to leave out. The scene gives the arm's obstacles
    /// (and the oracle's truth).
    #[pyo3(signature = (planner, map, scene, pose=None, seed=0, visited=None, step=0))]
    #[allow(clippy::too_many_arguments)]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        planner: &str,
        map: &Map,
        scene: &PyScene,
        pose: Option<&Bound<'py, PyAny>>,
        seed: u64,
        visited: Option<Vec<usize>>,
        step: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Option<usize>)> {
        let current = match &pose {
            Some(p) => pose_of(&values_of("pose", p, &[Some(5)])?.1)?,
            None => vpush_env::HOME_POSE,
        };
        let mut chosen = planner_named(planner, &self.config)?;
        let planned = py.detach(|| {
            let renderer = self.setup.renderer(&scene.scene).map_err(env_error)?;
            let arm = self.setup.arm(&scene.scene);
            let eval = &self.config.eval;
            let candidates = sample_candidates(
                eval.candidates,
                seed,
                &self.setup.env().action_space,
                self.setup.camera(),
                &eval.gain,
                &arm,
            )
            .map_err(plan_error)?;
            let mut open = vec![false; candidates.len()];
            for i in visited.iter().flatten() {
                if let Some(v) = open.get_mut(*i) {
                    *v = true;
                }
            }
            chosen.reset(seed);
            let context = PlanContext {
                map: map.inner(),
                current: &current,
                camera: self.setup.camera(),
                candidates: &candidates,
                visited: &open,
                step,
                observation: None,
                world: Some(SimWorld {
                    renderer: &renderer,
                    arm: &arm,
                    joints: vpush_arm::HOME_JOINTS,
                }),
            };
            chosen.plan(&context).map_err(plan_error)
        })?;
        Ok((
            PyArray1::from_slice(py, &planned.pose.to_array()),
            planned.candidate,
        ))
    }

    /// The effective configuration as TOML.
    fn config_toml(&self) -> PyResult<String> {
        self.config.to_toml().map_err(value_error)
    }
}
