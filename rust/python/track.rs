//! The tracker's EKF step (`crate::track`, docs/model.md §10.2) for `irslc.Tracker`.
use super::args::{arg, binding, class_arg};
use super::convert::{slice, InvalidInputError};
use crate::c64;
use crate::gains::{self, Links, Positions};
use crate::track::{self, Belief, UpdateConfig};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

/// The planner kernels' results: (SINR_com, SINR_rad) of `gains_at`, (rate, MI) of `plan_rates`.
type Gains<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);
type Rates<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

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

binding! {
/// The planner's (SINR_com, SINR_rad) per W, each (S, N), with the UE moved to S positions
/// (docs/model.md §10.4; ``irslc.tracking.gains_at`` computes the arguments): per position
/// ``dcos`` = cos φ − cos θ_w, ``range`` (m) and ``beta``; per subcarrier ``kappa`` (rad),
/// ``idr_power`` and ``scattered`` (complex); ``n_tx``, ``n_rx``, ``sense_noise`` (W), ``los``
/// = (re, im) and ``com_noise`` (W). The GIL is released.
#[pyfunction]
fn gains_at<'py>(
    py: Python<'py>; dcos, range, beta, kappa, idr_power, scattered, *, n_tx, n_rx, sense_noise,
    los, com_noise
) -> PyResult<Gains<'py>> {
    let (dcos, range, beta): (PyReadonlyArray1<f64>, PyReadonlyArray1<f64>, PyReadonlyArray1<f64>) =
        (arg("dcos", dcos)?, arg("range", range)?, arg("beta", beta)?);
    let (kappa, idr_power): (PyReadonlyArray1<f64>, PyReadonlyArray1<f64>) =
        (arg("kappa", kappa)?, arg("idr_power", idr_power)?);
    let scattered: PyReadonlyArray1<c64> = arg("scattered", scattered)?;
    let los: (f64, f64) = arg("los", los)?;
    let links = Links {
        kappa: slice("kappa", &kappa)?,
        n_tx: arg("n_tx", n_tx)?,
        n_rx: arg("n_rx", n_rx)?,
        idr_power: slice("idr_power", &idr_power)?,
        sense_noise: arg("sense_noise", sense_noise)?,
        los: c64::new(los.0, los.1),
        scattered: slice("scattered", &scattered)?,
        com_noise: arg("com_noise", com_noise)?,
    };
    let q = Positions {
        dcos: slice("dcos", &dcos)?,
        range: slice("range", &range)?,
        beta: slice("beta", &beta)?,
    };
    let (s, n) = (q.dcos.len(), links.kappa.len());
    let (sc, sr) = py.detach(|| gains::gains_at(&links, &q))?;
    let shaped = |v: Vec<f64>| {
        Array2::from_shape_vec((s, n), v)
            .expect("gains_at returns S·N values")
            .into_pyarray(py)
    };
    Ok((shaped(sc), shaped(sr)))
}
}

binding! {
/// The planner's rate and sensing mutual information (bit/s/Hz), each (S,), of one plan (split
/// ``gamma`` (N,) bool, ``power`` (N,) W) on S gain draws ``sinr_com``, ``sinr_rad`` (S, N)
/// (docs/model.md §10.4). The GIL is released.
#[pyfunction]
fn plan_rates<'py>(py: Python<'py>; gamma, power, sinr_com, sinr_rad)
    -> PyResult<Rates<'py>>
{
    let gamma: PyReadonlyArray1<bool> = arg("gamma", gamma)?;
    let power: PyReadonlyArray1<f64> = arg("power", power)?;
    let (sc, sr): (PyReadonlyArray2<f64>, PyReadonlyArray2<f64>) =
        (arg("sinr_com", sinr_com)?, arg("sinr_rad", sinr_rad)?);
    let n = gamma.shape()[0];
    for (name, a) in [("sinr_com", &sc), ("sinr_rad", &sr)] {
        if a.shape()[1] != n || a.shape() != sc.shape() {
            return Err(InvalidInputError::new_err(format!(
                "{name}: expected shape (S, {n}) (N of gamma, the same for both), got {:?}",
                a.shape()
            )));
        }
    }
    let (g, p) = (slice("gamma", &gamma)?, slice("power", &power)?);
    let (c, r) = (slice("sinr_com", &sc)?, slice("sinr_rad", &sr)?);
    let (rate, mi) = py.detach(|| gains::plan_rates(g, p, c, r))?;
    Ok((PyArray1::from_vec(py, rate), PyArray1::from_vec(py, mi)))
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(gains_at, m)?)?;
    m.add_function(wrap_pyfunction!(plan_rates, m)?)?;
    m.add_class::<EkfStep>()?;
    m.add_class::<PyEkfConfig>()?;
    m.add_function(wrap_pyfunction!(ekf_predict, m)?)?;
    m.add_function(wrap_pyfunction!(ekf_update, m)?)?;
    Ok(())
}
