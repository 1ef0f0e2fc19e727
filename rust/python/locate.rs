//! Bindings of the location estimators and the bound.
use super::args::{arg, binding, class_arg, opt_arg};
use super::convert::{slice, InvalidInputError};
use super::echo::frame_arg;
use super::interrupt::interruptible;
use crate::bound;
use crate::c64;
use crate::echo::FrameConfig;
use crate::locate::als_gn::{self, Fit, GnParams, Region};
use crate::locate::init::InitParams;
use crate::locate::{BatchParams, Estimates, Frames, Method};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
    PyReadonlyArray4, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// The initialiser's search settings, from keyword arguments (SI units, rad).
#[pyclass(
    name = "InitParams",
    module = "irslc._core",
    frozen,
    skip_from_py_object
)]
#[derive(Clone)]
pub struct PyInitParams {
    pub inner: InitParams,
}

binding! {
#[pymethods]
impl PyInitParams {
    #[new]
    fn new<'py>(
        ; *, d_min, d_max, angle_min, angle_max, v_min, v_max, extra_length, d_step = None,
        angle_step = None, n_v = None, n_starts = None
    ) -> PyResult<Self> {
        let (d_min, d_max): (f64, f64) = (arg("d_min", d_min)?, arg("d_max", d_max)?);
        let angle_min: f64 = arg("angle_min", angle_min)?;
        let angle_max: f64 = arg("angle_max", angle_max)?;
        let (v_min, v_max): (f64, f64) = (arg("v_min", v_min)?, arg("v_max", v_max)?);
        let extra_length: f64 = arg("extra_length", extra_length)?;
        let d_step: f64 = opt_arg("d_step", d_step, 0.5)?;
        let angle_step: f64 = opt_arg("angle_step", angle_step, 1f64.to_radians())?;
        let n_v: usize = opt_arg("n_v", n_v, 5)?;
        let n_starts: usize = opt_arg("n_starts", n_starts, 3)?;
        let inner = InitParams {
            d_min,
            d_max,
            d_step,
            angle_min,
            angle_max,
            angle_step,
            v_min,
            v_max,
            n_v,
            extra_length,
            n_starts,
        };
        inner.validate()?;
        Ok(PyInitParams { inner })
    }
}
}

fn check_frame_shape(
    name: &str,
    shape: &[usize],
    lead: Option<usize>,
    cfg: &FrameConfig,
    last: usize,
) -> PyResult<()> {
    let want: Vec<usize> = lead
        .into_iter()
        .chain([cfg.n_sub, cfg.n_sym, last])
        .collect();
    if shape != want.as_slice() {
        return Err(InvalidInputError::new_err(format!(
            "{name}: expected shape {want:?}, got {shape:?}"
        )));
    }
    Ok(())
}

/// Checks the echo `y` (…, N_c, M, N_R) and transmit block `x` (…, N_c, M, N_T) of one frame
/// (`lead` None) or of `lead` frames.
fn check_y_x(cfg: &FrameConfig, y: &[usize], x: &[usize], lead: Option<usize>) -> PyResult<()> {
    check_frame_shape("y", y, lead, cfg, cfg.n_rx)?;
    check_frame_shape("x", x, lead, cfg, cfg.n_tx)
}

/// The estimate of one frame by one Gauss–Newton fit: the fields of
/// `irslc.localization.Location` but `aoa` (eq. 37 of the position), `method` and `mode`.
#[pyclass(name = "Fit", module = "irslc._core", frozen, get_all)]
pub struct PyFit {
    position: Py<PyArray1<f64>>,
    speed: f64,
    gains: Py<PyArray1<c64>>,
    idr_angles: Py<PyArray1<f64>>,
    idr_lengths: Py<PyArray1<f64>>,
    iterations: usize,
    converged: bool,
    reason: &'static str,
    cost: f64,
}

impl PyFit {
    fn new(py: Python<'_>, f: Fit, k: usize) -> Self {
        let row = |a: usize, b: usize| PyArray1::from_slice(py, &f.p[a..b]).unbind();
        PyFit {
            position: row(0, 2),
            speed: f.p[2],
            idr_angles: row(3, 3 + k),
            idr_lengths: row(3 + k, 3 + 2 * k),
            gains: PyArray1::from_slice(py, &f.h).unbind(),
            iterations: f.iterations,
            converged: f.reason.converged(),
            reason: f.reason.as_str(),
            cost: f.cost,
        }
    }
}

/// The estimates of T frames: the fields of `irslc.localization.LocationBatch` but `method`
/// (`aoa` None for Algorithm 1, whose θ̂_0 follows from the position by eq. 37).
#[pyclass(name = "Estimates", module = "irslc._core", frozen, get_all)]
pub struct PyEstimates {
    position: Py<PyArray2<f64>>,
    speed: Py<PyArray1<f64>>,
    aoa: Option<Py<PyArray1<f64>>>,
    gains: Py<PyArray2<c64>>,
    idr_angles: Py<PyArray2<f64>>,
    idr_lengths: Py<PyArray2<f64>>,
    iterations: Py<PyArray1<u64>>,
    converged: Py<PyArray1<bool>>,
    reason: Vec<String>,
    cost: Py<PyArray1<f64>>,
}

impl PyEstimates {
    fn new(py: Python<'_>, e: Estimates, t: usize, k: usize) -> Self {
        let rows = |v: Vec<f64>, n: usize| {
            let a = Array2::from_shape_vec((t, n), v).expect("T × n");
            a.into_pyarray(py).unbind()
        };
        let gains = Array2::from_shape_vec((t, k + 1), e.gains).expect("T × (K + 1)");
        PyEstimates {
            position: rows(e.position, 2),
            speed: e.speed.into_pyarray(py).unbind(),
            aoa: e.aoa.map(|a| a.into_pyarray(py).unbind()),
            gains: gains.into_pyarray(py).unbind(),
            idr_angles: rows(e.idr_angles, k),
            idr_lengths: rows(e.idr_lengths, k),
            iterations: e.iterations.into_pyarray(py).unbind(),
            converged: e.converged.into_pyarray(py).unbind(),
            reason: e.reason,
            cost: e.cost.into_pyarray(py).unbind(),
        }
    }
}

/// The CRLB of one frame: the fields of `irslc.bound.Bound`.
#[pyclass(name = "Bound", module = "irslc._core", frozen, get_all)]
pub struct PyBound {
    peb: f64,
    speed: f64,
    aoa: f64,
    fim: Py<PyArray2<f64>>,
}

/// The optional per-sample noise variance σ² of the detection test (docs/model.md §4, *Honest
/// output*): None skips the test.
fn noise_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    let v: Option<f64> = obj.map(|o| arg("noise_variance", o)).transpose()?;
    if let Some(v) = v {
        if !(v.is_finite() && v >= 0.0) {
            return Err(InvalidInputError::new_err(format!(
                "noise_variance: must be finite and >= 0, got {v}"
            )));
        }
    }
    Ok(v)
}

binding! {
/// One estimator over T frames in parallel (GIL released): `locate::locate_batch`.
///
/// y (T, N_c, M, N_R), x (T, N_c, M, N_T); `method` one of `METHODS`; `n_paths` = K; `init`
/// the initialiser of "proposed" (unused by the baselines); priors (T, 3) = (x, y, v) or None;
/// `smoothing` the baselines' (None = only for more than one path, True = always, False =
/// never); `noise_variance` σ² for the detection test (None: only a zero echo fails it).
/// Returns an `Estimates` under the field names of `irslc.localization.LocationBatch`.
#[pyfunction]
fn locate_batch<'py>(
    py: Python<'py>; frame, y, x, method, n_paths, init = None, priors = None,
    max_iter = None, tol = None, smoothing = None, noise_variance = None
) -> PyResult<PyEstimates> {
    let cfg = frame_arg(frame)?.inner.clone();
    let (y, x): (PyReadonlyArray4<c64>, PyReadonlyArray4<c64>) = (arg("y", y)?, arg("x", x)?);
    let method = Method::from_name(&arg::<String>("method", method)?)?;
    let init = init
        .map(|i| class_arg::<PyInitParams>("init", i, "an irslc._core.InitParams"))
        .transpose()?;
    let params = BatchParams {
        n_paths: arg("n_paths", n_paths)?,
        init: init.map(|i| i.get().inner),
        max_iter: opt_arg("max_iter", max_iter, 200)?,
        tol: opt_arg("tol", tol, 1e-12)?,
        smoothing: smoothing.map(|v| arg("smoothing", v)).transpose()?,
        noise_variance: noise_arg(noise_variance)?,
    };
    let priors: Option<PyReadonlyArray2<f64>> = priors.map(|p| arg("priors", p)).transpose()?;
    let t = y.shape()[0];
    check_y_x(&cfg, y.shape(), x.shape(), Some(t))?;
    if let Some(a) = &priors {
        if a.shape() != [t, 3] {
            return Err(InvalidInputError::new_err(format!(
                "priors: expected shape [{t}, 3], got {:?}",
                a.shape()
            )));
        }
    }
    let pr = priors.as_ref().map(|a| slice("priors", a)).transpose()?;
    let frames = Frames::new(&cfg, slice("y", &y)?, slice("x", &x)?, pr);
    let est = interruptible(py, |cancel| {
        crate::locate::locate_batch(&frames, method, &params, cancel)
    })??;
    Ok(PyEstimates::new(py, est, t, params.n_paths))
}
}

binding! {
/// One damped Gauss–Newton fit (Algorithm 1's loop) from a full initial state p0 (3+2K,).
///
/// `region` = (d_min, d_max, angle_min, angle_max) confines it to the scene's UE region and
/// `max_excess_length` bounds the IDR excess lengths, as in `locate_batch`; by default
/// the fit is unconstrained (UE in front of the array, IDR paths no shorter than the DR).
/// `exchanges` = True adds the DR ↔ IDR exchange moves with the paths close to the DR (the
/// tracker's warm fit, `locate::init::fit_with_exchanges`, docs/model.md §10.3).
#[pyfunction]
fn fit_state<'py>(
    py: Python<'py>; frame, y, x, p0, max_iter = None, tol = None, region = None,
    max_excess_length = None, exchanges = None
) -> PyResult<PyFit> {
    let cfg = &frame_arg(frame)?.inner;
    let (y, x): (PyReadonlyArray3<c64>, PyReadonlyArray3<c64>) = (arg("y", y)?, arg("x", x)?);
    let p0: PyReadonlyArray1<f64> = arg("p0", p0)?;
    let max_iter: usize = opt_arg("max_iter", max_iter, 200)?;
    let tol: f64 = opt_arg("tol", tol, 1e-12)?;
    let region: Option<(f64, f64, f64, f64)> = region.map(|r| arg("region", r)).transpose()?;
    let max_excess_length: Option<f64> = max_excess_length
        .map(|v| arg("max_excess_length", v))
        .transpose()?;
    check_y_x(cfg, y.shape(), x.shape(), None)?;
    let gn = GnParams {
        max_iter,
        tol,
        max_excess_length: max_excess_length.unwrap_or(f64::INFINITY),
        region: region.map(|(d_min, d_max, angle_min, angle_max)| Region {
            d_min,
            d_max,
            angle_min,
            angle_max,
        }),
        ..GnParams::default()
    };
    let p0s = slice("p0", &p0)?;
    let k = crate::echo::n_paths(p0s)
        .map_err(|e| InvalidInputError::new_err(e.to_string().replacen("p:", "p0:", 1)))?;
    let exchanges: bool = opt_arg("exchanges", exchanges, false)?;
    let (xs, ys) = (slice("x", &x)?, slice("y", &y)?);
    let f = if exchanges {
        crate::locate::init::fit_exchanging(cfg, xs, ys, p0s, &gn)?
    } else {
        als_gn::fit(cfg, xs, ys, p0s, &gn)?
    };
    Ok(PyFit::new(py, f, k))
}
}

binding! {
/// The CRLB at a true state: peb (m), speed (m/s), aoa (rad) and the FIM (n, n).
#[pyfunction]
fn crlb<'py>(py: Python<'py>; frame, x, p, h, noise_variance) -> PyResult<PyBound> {
    let cfg = &frame_arg(frame)?.inner;
    let x: PyReadonlyArray3<c64> = arg("x", x)?;
    let (p, h): (PyReadonlyArray1<f64>, PyReadonlyArray1<c64>) = (arg("p", p)?, arg("h", h)?);
    let noise_variance: f64 = arg("noise_variance", noise_variance)?;
    check_frame_shape("x", x.shape(), None, cfg, cfg.n_tx)?;
    let b = bound::crlb(
        cfg,
        slice("x", &x)?,
        slice("p", &p)?,
        slice("h", &h)?,
        noise_variance,
    )?;
    let fim = Array2::from_shape_vec((b.n, b.n), b.fim).expect("n × n FIM");
    Ok(PyBound {
        peb: b.peb,
        speed: b.speed,
        aoa: b.aoa,
        fim: fim.into_pyarray(py).unbind(),
    })
}
}

/// The estimator names of `locate_batch`, from the one registry `locate::Method`.
fn method_names() -> Vec<&'static str> {
    Method::ALL.iter().map(|m| m.name()).collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyInitParams>()?;
    m.add_class::<PyFit>()?;
    m.add_class::<PyEstimates>()?;
    m.add_class::<PyBound>()?;
    m.add_function(wrap_pyfunction!(locate_batch, m)?)?;
    m.add("METHODS", PyTuple::new(m.py(), method_names())?)?;
    m.add_function(wrap_pyfunction!(fit_state, m)?)?;
    m.add_function(wrap_pyfunction!(crlb, m)?)?;
    Ok(())
}
