//! Checked numpy input: any array-like is converted to the dtype as numpy converts it, and the shapes and
//! values are checked here, so a wrong shape or a NaN is a `ValueError` naming the argument.

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The values in C order of any array-like (a numpy array of any dtype, a list), converted to `T` as
/// `numpy.ascontiguousarray(x, dtype)` converts (what cannot be converted is numpy's own `ValueError` or
/// `TypeError`), when its shape is `shape` (`None` in `shape`: any length there).
pub fn values_of<T: numpy::Element + Copy>(
    name: &str,
    value: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<usize>, Vec<T>)> {
    let py = value.py();
    let converted = py
        .import("numpy")?
        .call_method1("ascontiguousarray", (value, T::get_dtype(py)))?;
    let array: PyReadonlyArrayDyn<'_, T> = converted.cast_into::<PyArrayDyn<T>>()?.readonly();
    let dims = array.shape().to_vec();
    let fits = dims.len() == shape.len()
        && dims
            .iter()
            .zip(shape)
            .all(|(d, want)| want.is_none_or(|w| w == *d));
    if !fits {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or_else(|| "N".to_string(), |n| n.to_string()))
            .collect();
        return Err(PyValueError::new_err(format!(
            "{name}: shape {dims:?}, expected ({})",
            want.join(", ")
        )));
    }
    let values = array.as_slice().map_or_else(
        |_| array.as_array().iter().copied().collect(),
        <[T]>::to_vec,
    );
    Ok((dims, values))
}

/// Checks that every value is finite.
pub fn all_finite(name: &str, values: &[f32]) -> PyResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(PyValueError::new_err(format!(
            "{name}: value {i} is {}, not a finite number",
            values[i]
        ))),
    }
}

/// A 4 x 4 rigid transform (rotation and translation, last row 0 0 0 1) as glam's affine.
pub fn rigid_transform(name: &str, values: &[f32]) -> PyResult<glam::Affine3A> {
    all_finite(name, values)?;
    let m = glam::Mat4::from_cols_slice(values).transpose();
    let last = m.row(3);
    if (last - glam::Vec4::new(0.0, 0.0, 0.0, 1.0))
        .abs()
        .max_element()
        > 1e-5
    {
        return Err(PyValueError::new_err(format!(
            "{name}: the last row is {:?}, not [0, 0, 0, 1]",
            last.to_array()
        )));
    }
    let rotation = glam::Mat3::from_mat4(m);
    let orthonormal = (rotation.transpose() * rotation - glam::Mat3::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|v| v.abs() < 1e-3)
        && (rotation.determinant() - 1.0).abs() < 1e-3;
    if !orthonormal {
        return Err(PyValueError::new_err(format!(
            "{name}: the upper-left 3 x 3 block is not a rotation (orthonormal, determinant 1)"
        )));
    }
    Ok(glam::Affine3A::from_mat4(m))
}

/// glam's affine as a row-major 4 x 4 list, what numpy reads as the matrix.
pub fn transform_rows(transform: &glam::Affine3A) -> [[f32; 4]; 4] {
    let m = glam::Mat4::from(*transform);
    std::array::from_fn(|r| m.row(r).to_array())
}
