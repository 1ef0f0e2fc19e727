//! Bindings of the location estimators and the bound.
use super::convert::{slice, InvalidInputError};
use super::echo::PyFrame;
use super::interrupt::interruptible;
use crate::bound;
use crate::c64;
use crate::echo::FrameConfig;
use crate::error::CoreError;
use crate::locate::als_gn::{self, Fit, GnParams, Region};
use crate::locate::init::{self, InitParams};
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
    PyReadonlyArray4, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use rayon::prelude::*;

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

#[pymethods]
impl PyInitParams {
    #[new]
    #[pyo3(signature = (*, d_min, d_max, angle_min, angle_max, v_min, v_max, extra_length, d_step = 0.5, angle_step = 1f64.to_radians(), n_v = 5, n_starts = 3))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        d_min: f64,
        d_max: f64,
        angle_min: f64,
        angle_max: f64,
        v_min: f64,
        v_max: f64,
        extra_length: f64,
        d_step: f64,
        angle_step: f64,
        n_v: usize,
        n_starts: usize,
    ) -> PyResult<Self> {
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

/// A path count in [1, max] (the DR counts where `max` includes it).
fn check_paths(name: &str, n: usize, max: usize) -> PyResult<()> {
    if n > max {
        return Err(InvalidInputError::new_err(format!(
            "{name}: at most {max} paths, got {n}"
        )));
    }
    Ok(())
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

type FitArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<c64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<u64>>,
    Vec<&'static str>,
    Bound<'py, PyArray1<bool>>,
);

fn fits_to_numpy<'py>(py: Python<'py>, fits: Vec<Fit>, k: usize) -> FitArrays<'py> {
    let t = fits.len();
    let np = 3 + 2 * k;
    let p = Array2::from_shape_fn((t, np), |(i, j)| fits[i].p[j]);
    let h = Array2::from_shape_fn((t, k + 1), |(i, j)| fits[i].h[j]);
    let cost = Array1::from_shape_fn(t, |i| fits[i].cost);
    let it = Array1::from_shape_fn(t, |i| fits[i].iterations as u64);
    let reasons = fits.iter().map(|f| f.reason.as_str()).collect();
    let conv = Array1::from_shape_fn(t, |i| fits[i].reason.converged());
    (
        p.into_pyarray(py),
        h.into_pyarray(py),
        cost.into_pyarray(py),
        it.into_pyarray(py),
        reasons,
        conv.into_pyarray(py),
    )
}

/// Algorithm 1 over T frames in parallel (GIL released).
///
/// y (T, N_c, M, N_R), x (T, N_c, M, N_T), priors (T, 3) = (x, y, v) or None (automatic
/// initialiser). Returns (p (T, 3+2K), h (T, K+1), cost (T,), iterations (T,), reasons, converged).
#[pyfunction]
#[pyo3(signature = (frame, y, x, n_paths, init, priors = None, max_iter = 200, tol = 1e-12))]
#[allow(clippy::too_many_arguments)]
fn locate_proposed_batch<'py>(
    py: Python<'py>,
    frame: &PyFrame,
    y: PyReadonlyArray4<'py, c64>,
    x: PyReadonlyArray4<'py, c64>,
    n_paths: usize,
    init: &PyInitParams,
    priors: Option<PyReadonlyArray2<'py, f64>>,
    max_iter: usize,
    tol: f64,
) -> PyResult<FitArrays<'py>> {
    let cfg = frame.inner.clone();
    let t = y.shape()[0];
    check_y_x(&cfg, y.shape(), x.shape(), Some(t))?;
    check_paths("n_paths", n_paths, init::MAX_PATHS)?;
    let ip = init.inner;
    // the fit is confined to the region the initialiser searches: the scene's UE region
    let gn = GnParams {
        max_iter,
        tol,
        max_excess_length: ip.extra_length,
        region: Some(Region {
            d_min: ip.d_min,
            d_max: ip.d_max,
            angle_min: ip.angle_min,
            angle_max: ip.angle_max,
        }),
        ..GnParams::default()
    };
    gn.validate()?;
    let (ys, xs) = (slice("y", &y)?, slice("x", &x)?);
    if ys.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return Err(InvalidInputError::new_err("y: contains NaN or inf"));
    }
    let pr: Option<&[f64]> = match &priors {
        Some(a) => {
            if a.shape() != [t, 3] {
                return Err(InvalidInputError::new_err(format!(
                    "priors: expected shape [{t}, 3], got {:?}",
                    a.shape()
                )));
            }
            Some(slice("priors", a)?)
        }
        None => None,
    };
    let (rows, xl) = (cfg.rows(), cfg.x_len());
    let fits: Result<Vec<Fit>, CoreError> = interruptible(py, |cancel| {
        (0..t)
            .into_par_iter()
            .map(|i| {
                cancel.check()?;
                let prior = pr.map(|p| [p[3 * i], p[3 * i + 1], p[3 * i + 2]]);
                init::locate_proposed(
                    &cfg,
                    &xs[i * xl..(i + 1) * xl],
                    &ys[i * rows..(i + 1) * rows],
                    n_paths,
                    prior,
                    &ip,
                    &gn,
                )
            })
            .collect()
    })?;
    Ok(fits_to_numpy(py, fits?, n_paths))
}

/// One damped Gauss–Newton fit (Algorithm 1's loop) from a full initial state p0 (3+2K,).
///
/// `region` = (d_min, d_max, angle_min, angle_max) confines it to the scene's UE region and
/// `max_excess_length` bounds the IDR excess lengths, as in `locate_proposed_batch`; by default
/// the fit is unconstrained (UE in front of the array, IDR paths no shorter than the DR).
#[pyfunction]
#[pyo3(signature = (frame, y, x, p0, max_iter = 200, tol = 1e-12, region = None, max_excess_length = None))]
#[allow(clippy::too_many_arguments)]
fn fit_state<'py>(
    py: Python<'py>,
    frame: &PyFrame,
    y: PyReadonlyArray3<'py, c64>,
    x: PyReadonlyArray3<'py, c64>,
    p0: PyReadonlyArray1<'py, f64>,
    max_iter: usize,
    tol: f64,
    region: Option<(f64, f64, f64, f64)>,
    max_excess_length: Option<f64>,
) -> PyResult<FitArrays<'py>> {
    let cfg = &frame.inner;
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
    let k = crate::echo::n_paths(p0s)?;
    let f = als_gn::fit(cfg, slice("x", &x)?, slice("y", &y)?, p0s, &gn)?;
    Ok(fits_to_numpy(py, vec![f], k))
}

/// The CRLB at a true state: (peb m, speed m/s, aoa rad, FIM (n, n)).
#[pyfunction]
fn crlb<'py>(
    py: Python<'py>,
    frame: &PyFrame,
    x: PyReadonlyArray3<'py, c64>,
    p: PyReadonlyArray1<'py, f64>,
    h: PyReadonlyArray1<'py, c64>,
    noise_variance: f64,
) -> PyResult<(f64, f64, f64, Bound<'py, PyArray2<f64>>)> {
    let cfg = &frame.inner;
    check_frame_shape("x", x.shape(), None, cfg, cfg.n_tx)?;
    let b = bound::crlb(
        cfg,
        slice("x", &x)?,
        slice("p", &p)?,
        slice("h", &h)?,
        noise_variance,
    )?;
    let fim = Array2::from_shape_vec((b.n, b.n), b.fim).expect("n × n FIM");
    Ok((b.peb, b.speed, b.aoa, fim.into_pyarray(py)))
}

type SubspaceArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<c64>>,
);

/// MUSIC or TLS-ESPRIT over T frames in parallel (GIL released).
///
/// Returns (position (T, 2), speed (T,), aoa (T,), path lengths (T, P), path angles (T, P),
/// gains (T, P)) with P = n_paths_total, the DR first; missing paths are NaN (gains 0).
/// `smoothing`: None = only for more than one path, True = always, False = never.
#[pyfunction]
#[pyo3(signature = (frame, y, x, n_paths_total, method, smoothing = None))]
fn locate_subspace_batch<'py>(
    py: Python<'py>,
    frame: &PyFrame,
    y: PyReadonlyArray4<'py, c64>,
    x: PyReadonlyArray4<'py, c64>,
    n_paths_total: usize,
    method: &str,
    smoothing: Option<bool>,
) -> PyResult<SubspaceArrays<'py>> {
    let cfg = frame.inner.clone();
    let t = y.shape()[0];
    check_y_x(&cfg, y.shape(), x.shape(), Some(t))?;
    check_paths("n_paths_total", n_paths_total, init::MAX_PATHS + 1)?;
    let run: SubspaceFn = match method {
        "music" => crate::locate::music,
        "esprit" => crate::locate::esprit,
        other => {
            return Err(InvalidInputError::new_err(format!(
                "method: unknown subspace method {other:?}; valid: music, esprit"
            )))
        }
    };
    let (ys, xs) = (slice("y", &y)?, slice("x", &x)?);
    let (rows, xl) = (cfg.rows(), cfg.x_len());
    let params = crate::locate::SubspaceParams {
        smoothing,
        ..crate::locate::SubspaceParams::default()
    };
    let est: Result<Vec<crate::locate::SubspaceEstimate>, CoreError> =
        interruptible(py, |cancel| {
            (0..t)
                .into_par_iter()
                .map(|i| {
                    cancel.check()?;
                    run(
                        &cfg,
                        &ys[i * rows..(i + 1) * rows],
                        &xs[i * xl..(i + 1) * xl],
                        n_paths_total,
                        &params,
                    )
                })
                .collect()
        })?;
    let est = est?;
    let np = n_paths_total;
    let get =
        |i: usize, j: usize, f: fn(&(f64, f64)) -> f64| est[i].paths.get(j).map_or(f64::NAN, f);
    Ok((
        Array2::from_shape_fn((t, 2), |(i, j)| est[i].position[j]).into_pyarray(py),
        Array1::from_shape_fn(t, |i| est[i].speed).into_pyarray(py),
        Array1::from_shape_fn(t, |i| est[i].aoa).into_pyarray(py),
        Array2::from_shape_fn((t, np), |(i, j)| get(i, j, |p| p.0)).into_pyarray(py),
        Array2::from_shape_fn((t, np), |(i, j)| get(i, j, |p| p.1)).into_pyarray(py),
        Array2::from_shape_fn((t, np), |(i, j)| {
            est[i].gains.get(j).copied().unwrap_or(c64::new(0.0, 0.0))
        })
        .into_pyarray(py),
    ))
}

type SubspaceFn = fn(
    &FrameConfig,
    &[c64],
    &[c64],
    usize,
    &crate::locate::SubspaceParams,
) -> Result<crate::locate::SubspaceEstimate, CoreError>;
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(locate_subspace_batch, m)?)?;
    m.add_class::<PyInitParams>()?;
    m.add_function(wrap_pyfunction!(locate_proposed_batch, m)?)?;
    m.add_function(wrap_pyfunction!(fit_state, m)?)?;
    m.add_function(wrap_pyfunction!(crlb, m)?)?;
    Ok(())
}
