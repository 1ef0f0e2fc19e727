//! Bindings of the allocation kernels (`crate::alloc`). Results cross as dicts of NumPy arrays
//! and floats; `irslc.allocation` turns them into frozen dataclasses. Work runs with the GIL
//! released.
use super::args::arg;
use super::convert::{slice, InvalidInputError};
use crate::alloc::{self, Joint, PowerMethod, Problem, Raca, SubsetPower, WaterFillMethod};
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn power_method(power: &str) -> PyResult<PowerMethod> {
    match power {
        "waterfill" => Ok(PowerMethod::WaterFill(WaterFillMethod::Exact)),
        "waterfill_bisection" => Ok(PowerMethod::WaterFill(WaterFillMethod::Bisection)),
        "uniform" => Ok(PowerMethod::Uniform),
        other => Err(InvalidInputError::new_err(format!(
            "power: unknown method {other:?}; valid: 'waterfill', 'waterfill_bisection', 'uniform'"
        ))),
    }
}

fn subset_dict<'py>(py: Python<'py>, s: &SubsetPower) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("power", s.power.clone().into_pyarray(py))?;
    d.set_item("level", s.level)?;
    d.set_item("total", s.total)?;
    d.set_item("achieved", s.achieved)?;
    d.set_item("target", s.target)?;
    d.set_item("feasible", s.feasible)?;
    d.set_item("shortfall", s.shortfall)?;
    d.set_item("iterations", s.iterations)?;
    Ok(d)
}

fn joint_dict<'py>(py: Python<'py>, j: &Joint) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("gamma", j.gamma.clone().into_pyarray(py))?;
    d.set_item("power", j.power.clone().into_pyarray(py))?;
    d.set_item("p_com", j.com.total)?;
    d.set_item("p_rad", j.rad.total)?;
    d.set_item("rate", j.com.achieved)?;
    d.set_item("mutual_information", j.rad.achieved)?;
    d.set_item("com_feasible", j.com.feasible)?;
    d.set_item("rad_feasible", j.rad.feasible)?;
    d.set_item("shortfall_com", j.com.shortfall)?;
    d.set_item("shortfall_rad", j.rad.shortfall)?;
    d.set_item("level_com", j.com.level)?;
    d.set_item("level_rad", j.rad.level)?;
    Ok(d)
}

fn opt_joint<'py>(py: Python<'py>, j: &Option<Joint>) -> PyResult<Option<Bound<'py, PyDict>>> {
    j.as_ref().map(|j| joint_dict(py, j)).transpose()
}

fn sweep_dict<'py>(py: Python<'py>, s: &alloc::Sweep) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&alloc::SweepPoint) -> f64| s.points.iter().map(f).collect::<Vec<f64>>();
    d.set_item("etas", col(&|q| q.eta).into_pyarray(py))?;
    d.set_item("eta_lo", col(&|q| q.eta_lo).into_pyarray(py))?;
    d.set_item("eta_hi", col(&|q| q.eta_hi).into_pyarray(py))?;
    d.set_item(
        "n_com",
        s.points
            .iter()
            .map(|q| q.n_com as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "n_rad",
        s.points
            .iter()
            .map(|q| q.n_rad as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item("p_com", col(&|q| q.p_com).into_pyarray(py))?;
    d.set_item("p_rad", col(&|q| q.p_rad).into_pyarray(py))?;
    d.set_item("shortfall", col(&|q| q.shortfall).into_pyarray(py))?;
    d.set_item(
        "com_feasible",
        s.points
            .iter()
            .map(|q| q.com_feasible)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "rad_feasible",
        s.points
            .iter()
            .map(|q| q.rad_feasible)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item("best_index", s.best)?;
    d.set_item("best", opt_joint(py, &s.allocation)?)?;
    Ok(d)
}

/// Problem (41) from the two SINR arrays as the bindings receive them (C order checked, then
/// every value and the targets by `Problem::new`).
fn problem<'a>(
    sinr_com: &'a PyReadonlyArray1<'_, f64>,
    sinr_rad: &'a PyReadonlyArray1<'_, f64>,
    c_min: f64,
    i_min: f64,
    p_max: f64,
) -> PyResult<Problem<'a>> {
    Ok(Problem::new(
        slice("sinr_com", sinr_com)?,
        slice("sinr_rad", sinr_rad)?,
        c_min,
        i_min,
        p_max,
    )?)
}

/// One subset: water-filling ("exact" | "bisection") or uniform power ("uniform").
#[pyfunction]
#[pyo3(signature = (g, target, p_max, method = None))]
fn alloc_subset<'py>(
    py: Python<'py>,
    g: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
    method: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let g: PyReadonlyArray1<'py, f64> = arg("g", g)?;
    let target: f64 = arg("target", target)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let method: String = method.map_or(Ok("exact".into()), |m| arg("method", m))?;
    let gs = slice("g", &g)?;
    let out = match method.as_str() {
        "exact" => py.detach(|| alloc::waterfill(gs, target, p_max, WaterFillMethod::Exact))?,
        "bisection" => {
            py.detach(|| alloc::waterfill(gs, target, p_max, WaterFillMethod::Bisection))?
        }
        "uniform" => py.detach(|| alloc::uniform(gs, target, p_max))?,
        other => {
            return Err(InvalidInputError::new_err(format!(
                "method: unknown method {other:?}; valid: 'exact', 'bisection', 'uniform'"
            )))
        }
    };
    subset_dict(py, &out)
}

/// Algorithm 3 on a given split γ (bool, True = communication).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn alloc_split<'py>(
    py: Python<'py>,
    sinr_com: &Bound<'py, PyAny>,
    sinr_rad: &Bound<'py, PyAny>,
    gamma: &Bound<'py, PyAny>,
    c_min: &Bound<'py, PyAny>,
    i_min: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
    power: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let sinr_com: PyReadonlyArray1<'py, f64> = arg("sinr_com", sinr_com)?;
    let sinr_rad: PyReadonlyArray1<'py, f64> = arg("sinr_rad", sinr_rad)?;
    let gamma: PyReadonlyArray1<'py, bool> = arg("gamma", gamma)?;
    let c_min: f64 = arg("c_min", c_min)?;
    let i_min: f64 = arg("i_min", i_min)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let power: String = arg("power", power)?;
    let method = power_method(&power)?;
    let p = problem(&sinr_com, &sinr_rad, c_min, i_min, p_max)?;
    let g = slice("gamma", &gamma)?;
    p.check_split(g)?;
    let j = py.detach(|| p.allocate(g, method));
    joint_dict(py, &j)
}

/// Algorithms 2 + 3 at one η.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn alloc_eta<'py>(
    py: Python<'py>,
    sinr_com: &Bound<'py, PyAny>,
    sinr_rad: &Bound<'py, PyAny>,
    eta: &Bound<'py, PyAny>,
    c_min: &Bound<'py, PyAny>,
    i_min: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
    power: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let sinr_com: PyReadonlyArray1<'py, f64> = arg("sinr_com", sinr_com)?;
    let sinr_rad: PyReadonlyArray1<'py, f64> = arg("sinr_rad", sinr_rad)?;
    let eta: f64 = arg("eta", eta)?;
    let c_min: f64 = arg("c_min", c_min)?;
    let i_min: f64 = arg("i_min", i_min)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let power: String = arg("power", power)?;
    let method = power_method(&power)?;
    let p = problem(&sinr_com, &sinr_rad, c_min, i_min, p_max)?;
    let j = py.detach(|| alloc::allocate_eta(&p, eta, method))?;
    joint_dict(py, &j)
}

/// A seeded random split with `n_com` communication subcarriers, then `power` on each subset.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn alloc_random<'py>(
    py: Python<'py>,
    sinr_com: &Bound<'py, PyAny>,
    sinr_rad: &Bound<'py, PyAny>,
    n_com: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    c_min: &Bound<'py, PyAny>,
    i_min: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
    power: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let sinr_com: PyReadonlyArray1<'py, f64> = arg("sinr_com", sinr_com)?;
    let sinr_rad: PyReadonlyArray1<'py, f64> = arg("sinr_rad", sinr_rad)?;
    let n_com: usize = arg("n_com", n_com)?;
    let seed: u64 = arg("seed", seed)?;
    let c_min: f64 = arg("c_min", c_min)?;
    let i_min: f64 = arg("i_min", i_min)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let power: String = arg("power", power)?;
    let method = power_method(&power)?;
    let p = problem(&sinr_com, &sinr_rad, c_min, i_min, p_max)?;
    let j = py.detach(|| alloc::allocate_random(&p, n_com, seed, method))?;
    joint_dict(py, &j)
}

/// Algorithm 4: the η sweep, exact over every distinct split when `etas` is None.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn alloc_sweep<'py>(
    py: Python<'py>,
    sinr_com: &Bound<'py, PyAny>,
    sinr_rad: &Bound<'py, PyAny>,
    etas: &Bound<'py, PyAny>,
    c_min: &Bound<'py, PyAny>,
    i_min: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
    power: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let sinr_com: PyReadonlyArray1<'py, f64> = arg("sinr_com", sinr_com)?;
    let sinr_rad: PyReadonlyArray1<'py, f64> = arg("sinr_rad", sinr_rad)?;
    let etas: Option<PyReadonlyArray1<'py, f64>> = arg("etas", etas)?;
    let c_min: f64 = arg("c_min", c_min)?;
    let i_min: f64 = arg("i_min", i_min)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let power: String = arg("power", power)?;
    let method = power_method(&power)?;
    let p = problem(&sinr_com, &sinr_rad, c_min, i_min, p_max)?;
    let e = etas.as_ref().map(|e| slice("etas", e)).transpose()?;
    let s = py.detach(|| alloc::sweep_on(&p, e, method))?;
    sweep_dict(py, &s)
}

/// RACA1 | RACA2 | RACA3 (docs/model.md §6.6); `etas` None = the exact sweep.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn alloc_raca<'py>(
    py: Python<'py>,
    name: &Bound<'py, PyAny>,
    sinr_com: &Bound<'py, PyAny>,
    sinr_rad: &Bound<'py, PyAny>,
    etas: &Bound<'py, PyAny>,
    c_min: &Bound<'py, PyAny>,
    i_min: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
    draws: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let name: String = arg("name", name)?;
    let sinr_com: PyReadonlyArray1<'py, f64> = arg("sinr_com", sinr_com)?;
    let sinr_rad: PyReadonlyArray1<'py, f64> = arg("sinr_rad", sinr_rad)?;
    let etas: Option<PyReadonlyArray1<'py, f64>> = arg("etas", etas)?;
    let c_min: f64 = arg("c_min", c_min)?;
    let i_min: f64 = arg("i_min", i_min)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let draws: usize = arg("draws", draws)?;
    let seed: u64 = arg("seed", seed)?;
    let kind = match name.as_str() {
        "RACA1" => Raca::Raca1,
        "RACA2" => Raca::Raca2,
        "RACA3" => Raca::Raca3,
        other => {
            return Err(InvalidInputError::new_err(format!(
                "name: unknown baseline {other:?}; valid: 'RACA1', 'RACA2', 'RACA3'"
            )))
        }
    };
    let p = problem(&sinr_com, &sinr_rad, c_min, i_min, p_max)?;
    let e = etas.as_ref().map(|e| slice("etas", e)).transpose()?;
    let r = py.detach(|| alloc::raca(&p, kind, e, draws, seed))?;
    let d = PyDict::new(py);
    d.set_item("sweep", sweep_dict(py, &r.sweep)?)?;
    match &r.draws {
        None => d.set_item("draws", py.None())?,
        Some(x) => {
            let dd = PyDict::new(py);
            dd.set_item("n_com", x.n_com)?;
            dd.set_item("totals", x.totals.clone().into_pyarray(py))?;
            dd.set_item("feasible", x.feasible.clone().into_pyarray(py))?;
            dd.set_item("median_total", x.median_total)?;
            dd.set_item("infeasible_share", x.infeasible_share)?;
            dd.set_item("median_allocation", opt_joint(py, &x.median_allocation)?)?;
            d.set_item("draws", dd)?;
        }
    }
    Ok(d)
}

/// The Lagrange dual bound of problem (41) and the allocation recovered from it.
#[pyfunction]
fn alloc_dual<'py>(
    py: Python<'py>,
    sinr_com: &Bound<'py, PyAny>,
    sinr_rad: &Bound<'py, PyAny>,
    c_min: &Bound<'py, PyAny>,
    i_min: &Bound<'py, PyAny>,
    p_max: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let sinr_com: PyReadonlyArray1<'py, f64> = arg("sinr_com", sinr_com)?;
    let sinr_rad: PyReadonlyArray1<'py, f64> = arg("sinr_rad", sinr_rad)?;
    let c_min: f64 = arg("c_min", c_min)?;
    let i_min: f64 = arg("i_min", i_min)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let p = problem(&sinr_com, &sinr_rad, c_min, i_min, p_max)?;
    let b = py.detach(|| alloc::dual_bound(&p));
    let d = PyDict::new(py);
    d.set_item("lower", b.lower)?;
    d.set_item("upper", b.upper)?;
    d.set_item("gap", b.gap)?;
    d.set_item("lambda_c", b.lambda_c)?;
    d.set_item("lambda_r", b.lambda_r)?;
    d.set_item("evaluations", b.evaluations)?;
    d.set_item("candidates", b.candidates)?;
    d.set_item("converged", b.converged)?;
    d.set_item(
        "status",
        match b.status {
            alloc::DualStatus::Optimal => "optimal",
            alloc::DualStatus::Infeasible => "infeasible",
            alloc::DualStatus::Ceiling => "ceiling",
            alloc::DualStatus::IterationLimit => "iteration_limit",
        },
    )?;
    d.set_item("message", b.message())?;
    d.set_item("allocation", joint_dict(py, &b.allocation)?)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(alloc_subset, m)?)?;
    m.add_function(wrap_pyfunction!(alloc_split, m)?)?;
    m.add_function(wrap_pyfunction!(alloc_eta, m)?)?;
    m.add_function(wrap_pyfunction!(alloc_random, m)?)?;
    m.add_function(wrap_pyfunction!(alloc_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(alloc_raca, m)?)?;
    m.add_function(wrap_pyfunction!(alloc_dual, m)?)?;
    Ok(())
}
