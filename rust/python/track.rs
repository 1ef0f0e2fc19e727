//! The tracker's EKF step (`crate::track`, docs/model.md §10.2) for `irslc.Tracker`.
use super::args::{arg, binding, class_arg};
use super::convert::{slice, InvalidInputError};
use crate::track::{self, Belief, UpdateConfig};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

/// One EKF step: the new ``state`` (4,) and ``covariance`` (4, 4), and for an update the
/// ``nis``, the fix's bias ratio ``kappa`` and the ``status`` ("updated", "maneuver", "gated",
/// "no-fix"; "predicted" after a prediction).
#[pyclass(name = "EkfStep", module = "irslc._core", frozen, skip_from_py_object)]
pub struct EkfStep {
    #[pyo3(get)]
    state: Py<PyArray1<f64>>,
    #[pyo3(get)]
    covariance: Py<PyArray2<f64>>,
    #[pyo3(get)]
    nis: f64,
    #[pyo3(get)]
    kappa: f64,
    #[pyo3(get)]
    status: &'static str,
}

fn step(py: Python<'_>, b: &Belief, nis: f64, kappa: f64, status: &'static str) -> EkfStep {
    let cov = Array2::from_shape_fn((4, 4), |(i, j)| b.p[(i, j)]);
    EkfStep {
        state: PyArray1::from_slice(py, b.x.as_slice()).unbind(),
        covariance: cov.into_pyarray(py).unbind(),
        nis,
        kappa,
        status,
    }
}

fn vector<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    let a: PyReadonlyArray1<f64> = arg(name, obj)?;
    let s = slice(name, &a)?;
    s.try_into().map_err(|_| {
        InvalidInputError::new_err(format!(
            "{name}: expected shape ({N},), got {:?}",
            a.shape()
        ))
    })
}

fn matrix<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let a: PyReadonlyArray2<f64> = arg(name, obj)?;
    if a.shape() != [N, N] {
        return Err(InvalidInputError::new_err(format!(
            "{name}: expected shape ({N}, {N}), got {:?}",
            a.shape()
        )));
    }
    Ok(slice(name, &a)?.to_vec())
}

/// The belief from the arguments ``state`` (4,) and ``covariance`` (4, 4).
fn belief(state: &Bound<'_, PyAny>, covariance: &Bound<'_, PyAny>) -> PyResult<Belief> {
    Ok(Belief {
        x: Vector4::from(vector::<4>("state", state)?),
        p: Matrix4::from_row_slice(&matrix::<4>("covariance", covariance)?),
    })
}

binding! {
/// x ← F x, P ← F P Fᵀ + Q over one frame interval ``dt`` (s) with acceleration density ``q``
/// (m²/s³).
#[pyfunction]
fn ekf_predict<'py>(py: Python<'py>; state, covariance, dt, q) -> PyResult<EkfStep> {
    let b = belief(state, covariance)?;
    let (dt, q): (f64, f64) = (arg("dt", dt)?, arg("q", q)?);
    let next = track::predict(&b, dt, q);
    Ok(step(py, &next, f64::NAN, f64::NAN, "predicted"))
}
}

/// The fixed settings of a tracker's updates: the BS position ``bs`` (m), the χ²₃ ``gate``
/// quantile, the covariance factor ``gate_inflation`` after a gated fix, the bias length
/// ``bias_length`` ℓ₀ (m) and ``maneuver`` = (dt, v_cap) for the second try under the maneuver
/// hypothesis, or None (docs/model.md §10.2).
#[pyclass(
    name = "EkfConfig",
    module = "irslc._core",
    frozen,
    skip_from_py_object
)]
pub struct PyEkfConfig {
    inner: UpdateConfig,
}

binding! {
#[pymethods]
impl PyEkfConfig {
    #[new]
    fn new<'py>(; *, bs, gate, gate_inflation, bias_length, maneuver = None) -> PyResult<Self> {
        let bs: (f64, f64) = arg("bs", bs)?;
        let maneuver: Option<(f64, f64)> = maneuver.map_or(Ok(None), |m| arg("maneuver", m))?;
        let inner = UpdateConfig {
            bs: [bs.0, bs.1],
            gate: arg("gate", gate)?,
            gate_inflation: arg("gate_inflation", gate_inflation)?,
            bias_length: arg("bias_length", bias_length)?,
            maneuver: maneuver.map(|(dt, v_cap)| track::maneuver_noise(dt, v_cap)),
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(inner.gate) && positive(inner.gate_inflation) && positive(inner.bias_length))
        {
            return Err(InvalidInputError::new_err(format!(
                "gate, gate_inflation, bias_length: expected finite positive numbers, got {}, {}, {}",
                inner.gate, inner.gate_inflation, inner.bias_length
            )));
        }
        Ok(PyEkfConfig { inner })
    }
}
}

binding! {
/// Fold in a fix ``z`` = (x̂, ŷ, v̂_r) with covariance ``r`` (3, 3) under the settings
/// ``config`` (an :class:`EkfConfig`), unless the gate rejects it (docs/model.md §10.2).
#[pyfunction]
fn ekf_update<'py>(py: Python<'py>; state, covariance, z, r, config) -> PyResult<EkfStep> {
    let cfg = &class_arg::<PyEkfConfig>("config", config, "an irslc._core.EkfConfig")?
        .get()
        .inner;
    let b = belief(state, covariance)?;
    let z = Vector3::from(vector::<3>("z", z)?);
    let r = Matrix3::from_row_slice(&matrix::<3>("r", r)?);
    let u = track::update(&b, &z, &r, cfg);
    Ok(step(py, &u.belief, u.nis, u.kappa, u.outcome.name()))
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<EkfStep>()?;
    m.add_class::<PyEkfConfig>()?;
    m.add_function(wrap_pyfunction!(ekf_predict, m)?)?;
    m.add_function(wrap_pyfunction!(ekf_update, m)?)?;
    Ok(())
}
