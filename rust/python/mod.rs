//! The pyo3 binding layer: the only module that names pyo3. Each area registers its functions.
use pyo3::prelude::*;

mod alloc;
mod args;
mod convert;
mod echo;
mod interrupt;
mod locate;
mod track;

pub use convert::InvalidInputError;

#[pymodule(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("InvalidInputError", m.py().get_type::<InvalidInputError>())?;
    m.add("InvalidTypeError", args::invalid_type_class(m.py())?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_DRAWS", crate::alloc::MAX_DRAWS)?;
    echo::register(m)?;
    alloc::register(m)?;
    locate::register(m)?;
    track::register(m)?;
    Ok(())
}
