//! # irslc core
//!
//! The numerical core of irslc: the sensing echo model of the paper "Joint Radar Sensing,
//! Location, and Communication Resources Optimization in 6G Network" as fixed by
//! `docs/model.md`, the location estimators (Algorithm 1 and its baselines), the Cramér–Rao
//! bound and the subcarrier/power allocation (Algorithms 2–4).
//!
//! The core knows nothing of Python; the `python` feature adds the thin pyo3 binding layer in
//! the `python` module (the only module that names pyo3).
#![allow(non_snake_case)]
// Index loops mirror the maths (subcarrier n, symbol m, antenna r) in numerical kernels.
#![allow(clippy::needless_range_loop)]

pub mod alloc;
pub mod bound;
pub mod cancel;
pub mod echo;
pub mod error;
pub mod gains;
pub mod geometry;
pub mod kernels;
pub mod locate;
pub mod steering;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod track;

#[cfg(feature = "python")]
mod python;

pub use cancel::Cancel;
pub use error::CoreError;
/// Complex double, the same type as `numpy::Complex64`.
pub use faer::c64;
