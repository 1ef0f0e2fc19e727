//! Bindings of the allocation kernels (filled in with `crate::alloc`).
use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
