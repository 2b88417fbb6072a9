//! # vpush-py: the native module of the `vpush` Python package
//!
//! `vpush._native`, wrapped by the pure-Python package in `python/vpush` (Gymnasium registration, spaces,
//! wrappers). Each concept has its file: the configuration from keyword arguments (`settings.rs`), errors as
//! Python exceptions (`error.rs`), the viewpoint environment (`view_env.rs`) and its native vector form
//! (`vector_env.rs`), the viewpoint-push environment (`push_env.rs`), the map as numpy arrays (`map.rs`) and the
//! simulated world: scenes, depth images, the planners (`world.rs`).
//!
//! Every class holds its Rust state behind a mutex: Python objects may be shared between threads, and the
//! work (rendering, integration, physics) runs with the interpreter released.

// PyO3's macros expand to `unsafe` FFI calls, and handing numpy a view of a map's layer without a copy is an
// unsafe call with a documented contract (see `map.rs`); nothing else here is unsafe.
#![allow(unsafe_code)]

mod arrays;
mod error;
mod map;
mod push_env;
mod settings;
mod vector_env;
mod view_env;
mod world;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GIT_REV", vpush::GIT_REV)?;
    m.add("OBSERVATION_LEN", vpush_env::OBSERVATION_LEN)?;
    m.add("LATENT_LEN", vpush_env::LATENT_LEN)?;
    m.add("MAX_HEIGHT_M", map::MAX_HEIGHT_M)?;
    m.add_class::<view_env::ViewEnvCore>()?;
    m.add_class::<vector_env::VectorViewEnvCore>()?;
    m.add_class::<push_env::PushEnvCore>()?;
    m.add_class::<map::Map>()?;
    m.add_class::<world::World>()?;
    m.add_class::<world::PyScene>()?;
    m.add_function(wrap_pyfunction!(settings::effective_config, m)?)?;
    m.add_function(wrap_pyfunction!(world::planner_names, m)?)?;
    Ok(())
}
