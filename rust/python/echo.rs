//! Bindings of the echo model: the frame configuration, F(p), its Jacobian, batched echoes.
use super::args::{arg, binding, class_arg, opt_arg};
use super::convert::{mat_to_numpy, slice, InvalidInputError};
use super::interrupt::interruptible;
use crate::c64;
use crate::echo::{self, FrameConfig};
use crate::geometry::ArrayFrame;
use numpy::ndarray::Array;
use numpy::{
    IntoPyArray, PyArray2, PyArray4, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
    PyReadonlyArray4, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

/// The fixed configuration of one sensing frame (everything that is not an unknown).
#[pyclass(name = "Frame", module = "irslc._core", frozen, skip_from_py_object)]
#[derive(Clone)]
pub struct PyFrame {
    pub inner: FrameConfig,
}

binding! {
#[pymethods]
impl PyFrame {
    #[new]
    fn new<'py>(
        ; *, carrier_hz, subcarrier_spacing_hz, n_sub, n_sym, n_tx, n_rx, symbol_time_s,
        spacing_m, c, origin = None, axis = None
    ) -> PyResult<Self> {
        let origin: (f64, f64) = opt_arg("origin", origin, (0.0, 0.0))?;
        let axis: (f64, f64) = opt_arg("axis", axis, (1.0, 0.0))?;
        if !(axis.0.is_finite() && axis.1.is_finite()) || axis.0.hypot(axis.1) == 0.0 {
            return Err(InvalidInputError::new_err(format!(
                "axis: must be a finite non-zero vector, got {axis:?}"
            )));
        }
        let inner = FrameConfig {
            carrier_hz: arg("carrier_hz", carrier_hz)?,
            subcarrier_spacing_hz: arg("subcarrier_spacing_hz", subcarrier_spacing_hz)?,
            n_sub: arg("n_sub", n_sub)?,
            n_sym: arg("n_sym", n_sym)?,
            n_tx: arg("n_tx", n_tx)?,
            n_rx: arg("n_rx", n_rx)?,
            symbol_time_s: arg("symbol_time_s", symbol_time_s)?,
            spacing_m: arg("spacing_m", spacing_m)?,
            c: arg("c", c)?,
            frame: ArrayFrame::new([origin.0, origin.1], [axis.0, axis.1]),
        };
        inner.validate()?;
        Ok(PyFrame { inner })
    }

    /// (N_c, M, N_T, N_R)
    #[getter]
    fn shape(&self) -> (usize, usize, usize, usize) {
        let f = &self.inner;
        (f.n_sub, f.n_sym, f.n_tx, f.n_rx)
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}
}

/// The `frame` argument: an `irslc._core.Frame`, or a named InvalidTypeError.
pub fn frame_arg<'a, 'py>(frame: &'a Bound<'py, PyAny>) -> PyResult<&'a PyFrame> {
    Ok(class_arg::<PyFrame>("frame", frame, "an irslc._core.Frame (Scenario.frame())")?.get())
}

fn check_x3(frame: &FrameConfig, x: &PyReadonlyArray3<'_, c64>) -> PyResult<()> {
    let s = x.shape();
    if s != [frame.n_sub, frame.n_sym, frame.n_tx] {
        return Err(InvalidInputError::new_err(format!(
            "x: expected shape ({}, {}, {}), got {:?}",
            frame.n_sub, frame.n_sym, frame.n_tx, s
        )));
    }
    Ok(())
}

binding! {
/// F(p): (N_c·M·N_R, K+1) complex128; rows ordered (n, m, r) row-major.
#[pyfunction]
fn columns<'py>(py: Python<'py>; frame, x, p) -> PyResult<Bound<'py, PyArray2<c64>>> {
    let frame = frame_arg(frame)?;
    let (x, p): (PyReadonlyArray3<c64>, PyReadonlyArray1<f64>) = (arg("x", x)?, arg("p", p)?);
    check_x3(&frame.inner, &x)?;
    let f = echo::columns(&frame.inner, slice("x", &x)?, slice("p", &p)?)?;
    Ok(mat_to_numpy(py, &f))
}
}

binding! {
/// (F(p), J) with J = ∂(F(p) h)/∂p of shape (N_c·M·N_R, 3+2K).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn columns_and_jacobian<'py>(py: Python<'py>; frame, x, p, h)
    -> PyResult<(Bound<'py, PyArray2<c64>>, Bound<'py, PyArray2<c64>>)>
{
    let frame = frame_arg(frame)?;
    let (x, p, h): (
        PyReadonlyArray3<c64>,
        PyReadonlyArray1<f64>,
        PyReadonlyArray1<c64>,
    ) = (arg("x", x)?, arg("p", p)?, arg("h", h)?);
    check_x3(&frame.inner, &x)?;
    let (f, j) = echo::columns_and_jacobian(
        &frame.inner,
        slice("x", &x)?,
        slice("p", &p)?,
        slice("h", &h)?,
    )?;
    Ok((mat_to_numpy(py, &f), mat_to_numpy(py, &j)))
}
}

binding! {
/// Noise-free echoes of T frames: x (T, N_c, M, N_T), p (T, 3+2K), h (T, K+1) →
/// y (T, N_c, M, N_R). Runs in parallel with the GIL released.
#[pyfunction]
fn echo_batch<'py>(py: Python<'py>; frame, x, p, h) -> PyResult<Bound<'py, PyArray4<c64>>> {
    let cfg = frame_arg(frame)?.inner.clone();
    let (x, p, h): (
        PyReadonlyArray4<c64>,
        PyReadonlyArray2<f64>,
        PyReadonlyArray2<c64>,
    ) = (arg("x", x)?, arg("p", p)?, arg("h", h)?);
    let t = p.shape()[0];
    if x.shape()[0] != t || h.shape()[0] != t {
        return Err(InvalidInputError::new_err(format!(
            "x, p, h: leading (trial) dimensions differ: {}, {}, {}",
            x.shape()[0],
            t,
            h.shape()[0]
        )));
    }
    let inner = (cfg.n_sub, cfg.n_sym, cfg.n_tx);
    if (x.shape()[1], x.shape()[2], x.shape()[3]) != inner {
        return Err(InvalidInputError::new_err(format!(
            "x: expected shape (T, {}, {}, {}) (N_c, M, N_T of the frame), got {:?}",
            inner.0,
            inner.1,
            inner.2,
            x.shape()
        )));
    }
    if t == 0 {
        return Ok(Array::<c64, _>::zeros((0, cfg.n_sub, cfg.n_sym, cfg.n_rx)).into_pyarray(py));
    }
    let (xs, ps, hs) = (slice("x", &x)?, slice("p", &p)?, slice("h", &h)?);
    let y = interruptible(py, |c| echo::echo_batch(&cfg, xs, ps, hs, t, c))??;
    let arr = Array::from_shape_vec((t, cfg.n_sub, cfg.n_sym, cfg.n_rx), y)
        .expect("echo_batch returns T·rows values");
    Ok(arr.into_pyarray(py))
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFrame>()?;
    m.add_function(wrap_pyfunction!(columns, m)?)?;
    m.add_function(wrap_pyfunction!(columns_and_jacobian, m)?)?;
    m.add_function(wrap_pyfunction!(echo_batch, m)?)?;
    Ok(())
}
