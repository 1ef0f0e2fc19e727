//! Conversions at the boundary: core errors to Python exceptions, NumPy views to slices,
//! faer matrices to NumPy arrays.
use crate::c64;
use crate::error::CoreError;
use faer::Mat;
use numpy::ndarray::Array2;
use numpy::{Element, IntoPyArray, PyArray2, PyReadonlyArray, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _core,
    InvalidInputError,
    PyValueError,
    "Bad input to an irslc kernel; the message names the argument."
);

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        match e {
            CoreError::Interrupted => PyKeyboardInterrupt::new_err("interrupted"),
            e => InvalidInputError::new_err(e.to_string()),
        }
    }
}

/// A C-contiguous NumPy array as a slice, or a ValueError naming the argument.
pub fn slice<'a, T: Element, D: numpy::ndarray::Dimension>(
    name: &str,
    a: &'a PyReadonlyArray<'_, T, D>,
) -> PyResult<&'a [T]> {
    // as_slice() also accepts Fortran order, which would be read in the wrong element order
    if !a.is_c_contiguous() {
        return Err(InvalidInputError::new_err(format!(
            "{name}: array must be C-contiguous"
        )));
    }
    a.as_slice()
        .map_err(|_| InvalidInputError::new_err(format!("{name}: array must be C-contiguous")))
}

/// A faer matrix as a new NumPy array of the same shape.
pub fn mat_to_numpy<'py>(py: Python<'py>, m: &Mat<c64>) -> Bound<'py, PyArray2<c64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}
