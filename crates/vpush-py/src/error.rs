//! Rust errors as Python exceptions: one line each, as the command line prints them. A call out of order (a
//! step before a reset) is a `RuntimeError`; everything the caller handed in wrong is a `ValueError`.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::PyErr;

/// The error's chain of causes on one line.
fn one_line(error: &anyhow::Error) -> String {
    let text = format!("{error:#}");
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A `ValueError` with the error's message.
pub fn value_error(error: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(one_line(&error.into()))
}

/// The environment's error as the exception a Python user expects.
pub fn env_error(error: vpush_env::EnvError) -> PyErr {
    match error {
        vpush_env::EnvError::State(what) => PyRuntimeError::new_err(format!("environment: {what}")),
        other => value_error(other),
    }
}

/// A planner's error: a state error of the environment under it stays a `RuntimeError`.
pub fn plan_error(error: vpush_views::PlanError) -> PyErr {
    match error {
        vpush_views::PlanError::Env(e) => env_error(e),
        other => value_error(other),
    }
}

/// The push stage's error, likewise.
pub fn push_error(error: vpush_push::PushError) -> PyErr {
    match error {
        vpush_push::PushError::Env(e) => env_error(e),
        other => value_error(other),
    }
}

/// A state error of the Python layer itself.
pub fn state_error(what: &str) -> PyErr {
    PyRuntimeError::new_err(what.to_string())
}
