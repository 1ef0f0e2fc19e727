//! Bindings of the allocation kernels (`crate::alloc`).
//!
//! A `Problem` is built once from the SINR arrays and the targets of problem (41) (checked once,
//! docs/model.md §6.1); its methods run Algorithms 2–4, RACA1–3 and the dual bound with the GIL
//! released. Results cross as frozen `_core` objects whose attributes carry the field names of
//! the dataclasses of `irslc.allocation` (`Allocation`, `Sweep`, `Raca`, `DualBound`), so the
//! facade copies them by name and nothing is renamed on the way (docs/model.md §7).
use super::args::{arg, binding, opt_arg};
use super::convert::{slice, InvalidInputError};
use crate::alloc::{self, Joint, PowerMethod, Raca, SubsetPower, WaterFillMethod};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

/// The power rule named by `name` ("waterfill" | "waterfill_bisection" | "uniform").
fn power_method(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<PowerMethod> {
    match arg::<String>(name, obj)?.as_str() {
        "waterfill" => Ok(PowerMethod::WATERFILL),
        "waterfill_bisection" => Ok(PowerMethod::WaterFill(WaterFillMethod::Bisection)),
        "uniform" => Ok(PowerMethod::Uniform),
        other => Err(InvalidInputError::new_err(format!(
            "{name}: unknown method {other:?}; valid: 'waterfill', 'waterfill_bisection', 'uniform'"
        ))),
    }
}

/// A NumPy array owned by a result object.
type Array<T> = Py<PyArray1<T>>;

fn array<T: numpy::Element>(py: Python<'_>, v: Vec<T>) -> Array<T> {
    v.into_pyarray(py).unbind()
}

/// One subset's power (`alloc_subset`), the fields of `crate::alloc::SubsetPower`.
#[pyclass(name = "SubsetPower", module = "irslc._core", frozen, get_all)]
pub struct PySubsetPower {
    power: Array<f64>,
    level: f64,
    total: f64,
    achieved: f64,
    target: f64,
    feasible: bool,
    shortfall: f64,
    iterations: usize,
}

impl PySubsetPower {
    fn new(py: Python<'_>, s: SubsetPower) -> Self {
        PySubsetPower {
            power: array(py, s.power),
            level: s.level,
            total: s.total,
            achieved: s.achieved,
            target: s.target,
            feasible: s.feasible,
            shortfall: s.shortfall,
            iterations: s.iterations,
        }
    }
}

/// One joint allocation: the fields of `irslc.allocation.Allocation` (and `n_com`).
#[pyclass(name = "Allocation", module = "irslc._core", frozen, get_all)]
pub struct PyAllocation {
    gamma: Array<bool>,
    power: Array<f64>,
    p_com: f64,
    p_rad: f64,
    total: f64,
    rate: f64,
    mutual_information: f64,
    feasible: bool,
    failed: Option<&'static str>,
    shortfall_com: f64,
    shortfall_rad: f64,
    water_level_com: f64,
    water_level_rad: f64,
    eta: Option<f64>,
    n_com: usize,
}

impl PyAllocation {
    fn new(py: Python<'_>, j: Joint, eta: Option<f64>) -> PyResult<Py<Self>> {
        let failed = match (j.com.feasible, j.rad.feasible) {
            (true, true) => None,
            (false, true) => Some("communication"),
            (true, false) => Some("sensing"),
            (false, false) => Some("both"),
        };
        let a = PyAllocation {
            p_com: j.com.total,
            p_rad: j.rad.total,
            total: j.total(),
            rate: j.com.achieved,
            mutual_information: j.rad.achieved,
            feasible: j.feasible(),
            failed,
            shortfall_com: j.com.shortfall,
            shortfall_rad: j.rad.shortfall,
            water_level_com: j.com.level,
            water_level_rad: j.rad.level,
            eta,
            n_com: j.n_com(),
            gamma: array(py, j.gamma),
            power: array(py, j.power),
        };
        Py::new(py, a)
    }
}

/// The η sweep of Algorithm 4: the fields of `irslc.allocation.Sweep`. A subset's power is NaN
/// where that subset is infeasible; `best` is never None (the least-shortfall point's
/// allocation when no point is feasible).
#[pyclass(name = "Sweep", module = "irslc._core", frozen, get_all)]
pub struct PySweep {
    etas: Array<f64>,
    eta_lo: Array<f64>,
    eta_hi: Array<f64>,
    n_com: Array<i64>,
    n_rad: Array<i64>,
    p_com: Array<f64>,
    p_rad: Array<f64>,
    total: Array<f64>,
    feasible: Array<bool>,
    shortfall: Array<f64>,
    best_index: Option<usize>,
    best_eta: Option<f64>,
    best_eta_interval: Option<(f64, f64)>,
    best: Py<PyAllocation>,
}

/// The index of the least value, the first on ties (a NaN counts as least, like `np.argmin`).
fn argmin(v: impl Iterator<Item = f64>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, x) in v.enumerate() {
        if x.is_nan() {
            return Some(i);
        }
        if best.is_none_or(|(_, b)| x < b) {
            best = Some((i, x));
        }
    }
    best.map(|(i, _)| i)
}

impl PySweep {
    /// `s` as the facade's fields; `method` powers the least-shortfall point when none is
    /// feasible (the core's sweep returns no allocation then).
    fn new(
        py: Python<'_>,
        p: &alloc::Problem<'_>,
        s: alloc::Sweep,
        method: PowerMethod,
    ) -> PyResult<Py<Self>> {
        let pts = &s.points;
        let col = |f: fn(&alloc::SweepPoint) -> f64| array(py, pts.iter().map(f).collect());
        let count = |f: fn(&alloc::SweepPoint) -> usize| {
            array(py, pts.iter().map(|q| f(q) as i64).collect())
        };
        let nan_unless = |ok: bool, v: f64| if ok { v } else { f64::NAN };
        let p_com: Vec<f64> = pts
            .iter()
            .map(|q| nan_unless(q.com_feasible, q.p_com))
            .collect();
        let p_rad: Vec<f64> = pts
            .iter()
            .map(|q| nan_unless(q.rad_feasible, q.p_rad))
            .collect();
        let total: Vec<f64> = p_com.iter().zip(&p_rad).map(|(c, r)| c + r).collect();
        let best_eta = s.best.map(|i| pts[i].eta);
        let best = match s.allocation {
            Some(j) => PyAllocation::new(py, j, best_eta)?,
            None => {
                let i = argmin(pts.iter().map(|q| q.shortfall))
                    .ok_or_else(|| InvalidInputError::new_err("etas: no point to sweep"))?;
                let eta = pts[i].eta;
                let j = py.detach(|| alloc::allocate_eta(p, eta, method))?;
                PyAllocation::new(py, j, Some(eta))?
            }
        };
        let sweep = PySweep {
            etas: col(|q| q.eta),
            eta_lo: col(|q| q.eta_lo),
            eta_hi: col(|q| q.eta_hi),
            n_com: count(|q| q.n_com),
            n_rad: count(|q| q.n_rad),
            feasible: array(py, pts.iter().map(|q| q.feasible()).collect()),
            shortfall: col(|q| q.shortfall),
            best_index: s.best,
            best_eta,
            best_eta_interval: s.best.map(|i| (pts[i].eta_lo, pts[i].eta_hi)),
            best,
            p_com: array(py, p_com),
            p_rad: array(py, p_rad),
            total: array(py, total),
        };
        Py::new(py, sweep)
    }
}

/// One baseline of Fig. 7: the fields of `irslc.allocation.Raca`.
#[pyclass(name = "Raca", module = "irslc._core", frozen, get_all)]
pub struct PyRaca {
    name: &'static str,
    median_total: f64,
    infeasible_share: f64,
    totals: Array<f64>,
    feasible: Array<bool>,
    n_com: usize,
    eta: Option<f64>,
    allocation: Option<Py<PyAllocation>>,
    sweep: Py<PySweep>,
}

/// The Lagrange dual bound: the fields of `irslc.allocation.DualBound` (and the counts).
#[pyclass(name = "DualBound", module = "irslc._core", frozen, get_all)]
pub struct PyDualBound {
    lower: f64,
    allocation: Py<PyAllocation>,
    upper: f64,
    gap: f64,
    lambda_c: f64,
    lambda_r: f64,
    converged: bool,
    status: &'static str,
    message: &'static str,
    evaluations: usize,
    candidates: usize,
}

/// Problem (41), checked once: SINRs finite and ≥ 0 of one length, targets finite and ≥ 0,
/// p_max > 0 (docs/model.md §6.1).
#[pyclass(name = "Problem", module = "irslc._core", frozen)]
pub struct PyProblem {
    sinr_com: Vec<f64>,
    sinr_rad: Vec<f64>,
    c_min: f64,
    i_min: f64,
    p_max: f64,
}

impl PyProblem {
    fn problem(&self) -> alloc::Problem<'_> {
        alloc::Problem {
            sinr_com: &self.sinr_com,
            sinr_rad: &self.sinr_rad,
            c_min: self.c_min,
            i_min: self.i_min,
            p_max: self.p_max,
        }
    }
}

/// An optional η grid (None = the exact sweep over every distinct split).
fn etas_arg<'py>(obj: Option<&Bound<'py, PyAny>>) -> PyResult<Option<PyReadonlyArray1<'py, f64>>> {
    Ok(obj
        .map(|e| arg::<Option<PyReadonlyArray1<'py, f64>>>("etas", e))
        .transpose()?
        .flatten())
}

binding! {
#[pymethods]
impl PyProblem {
    #[new]
    fn new<'py>(; sinr_com, sinr_rad, c_min, i_min, p_max) -> PyResult<Self> {
        let sc: PyReadonlyArray1<f64> = arg("sinr_com", sinr_com)?;
        let sr: PyReadonlyArray1<f64> = arg("sinr_rad", sinr_rad)?;
        let (c_min, i_min, p_max) = (
            arg("c_min", c_min)?,
            arg("i_min", i_min)?,
            arg("p_max", p_max)?,
        );
        let p = alloc::Problem::new(
            slice("sinr_com", &sc)?,
            slice("sinr_rad", &sr)?,
            c_min,
            i_min,
            p_max,
        )?;
        Ok(PyProblem {
            sinr_com: p.sinr_com.to_vec(),
            sinr_rad: p.sinr_rad.to_vec(),
            c_min: p.c_min,
            i_min: p.i_min,
            p_max: p.p_max,
        })
    }

    /// One allocation, powered by `power` on a split given by exactly one of: `gamma` (bool,
    /// True = communication; Algorithm 3), `eta` (Algorithms 2 + 3; the result keeps it) or
    /// `n_com` (a random split with that many communication subcarriers, drawn from `seed`).
    fn allocate<'py>(
        &self, py: Python<'py>; power, *, gamma = None, eta = None, n_com = None, seed = None
    ) -> PyResult<Py<PyAllocation>> {
        let method = power_method("power", power)?;
        let p = self.problem();
        let (j, eta) = match (gamma, eta, n_com) {
            (Some(g), None, None) => {
                let g: PyReadonlyArray1<bool> = arg("gamma", g)?;
                let g = slice("gamma", &g)?;
                p.check_split(g)?;
                (py.detach(|| p.allocate(g, method)), None)
            }
            (None, Some(e), None) => {
                let e: f64 = arg("eta", e)?;
                (py.detach(|| alloc::allocate_eta(&p, e, method))?, Some(e))
            }
            (None, None, Some(n)) => {
                let n: usize = arg("n_com", n)?;
                let seed: u64 = opt_arg("seed", seed, 0)?;
                (
                    py.detach(|| alloc::allocate_random(&p, n, seed, method))?,
                    None,
                )
            }
            _ => {
                return Err(InvalidInputError::new_err(
                    "gamma: give exactly one of gamma, eta and n_com",
                ))
            }
        };
        PyAllocation::new(py, j, eta)
    }

    /// Algorithm 4: the η sweep, exact over every distinct split when `etas` is None.
    fn sweep<'py>(&self, py: Python<'py>; power, etas = None) -> PyResult<Py<PySweep>> {
        let method = power_method("power", power)?;
        let etas = etas_arg(etas)?;
        let p = self.problem();
        let e = etas.as_ref().map(|e| slice("etas", e)).transpose()?;
        let s = py.detach(|| alloc::sweep_on(&p, e, method))?;
        PySweep::new(py, &p, s, method)
    }

    /// RACA1 | RACA2 | RACA3 (docs/model.md §6.6); `etas` None = the exact sweep.
    fn raca<'py>(
        &self, py: Python<'py>; name, etas = None, draws = None, seed = None
    ) -> PyResult<PyRaca> {
        let (name, kind) = match arg::<String>("name", name)?.as_str() {
            "RACA1" => ("RACA1", Raca::Raca1),
            "RACA2" => ("RACA2", Raca::Raca2),
            "RACA3" => ("RACA3", Raca::Raca3),
            other => {
                return Err(InvalidInputError::new_err(format!(
                    "name: unknown baseline {other:?}; valid: 'RACA1', 'RACA2', 'RACA3'"
                )))
            }
        };
        let etas = etas_arg(etas)?;
        let draws: usize = opt_arg("draws", draws, 1000)?;
        let seed: u64 = opt_arg("seed", seed, 0)?;
        let p = self.problem();
        let e = etas.as_ref().map(|e| slice("etas", e)).transpose()?;
        let r = py.detach(|| alloc::raca(&p, kind, e, draws, seed))?;
        let method = match kind {
            Raca::Raca1 => PowerMethod::Uniform,
            _ => PowerMethod::WATERFILL,
        };
        let sweep = PySweep::new(py, &p, r.sweep, method)?;
        let s = sweep.get();
        let (median_total, infeasible_share, totals, feasible, n_com, allocation) = match r.draws {
            // RACA1: its own best η, if feasible
            None => {
                let b = s.best.get();
                let total = if b.feasible { b.total } else { f64::NAN };
                (
                    total,
                    if b.feasible { 0.0 } else { 1.0 },
                    vec![total],
                    vec![b.feasible],
                    if b.feasible { b.n_com } else { 0 },
                    b.feasible.then(|| s.best.clone_ref(py)),
                )
            }
            Some(d) => (
                d.median_total,
                d.infeasible_share,
                d.totals,
                d.feasible,
                d.n_com,
                d.median_allocation
                    .map(|j| PyAllocation::new(py, j, None))
                    .transpose()?,
            ),
        };
        Ok(PyRaca {
            name,
            median_total,
            infeasible_share,
            totals: array(py, totals),
            feasible: array(py, feasible),
            n_com,
            eta: s.best_eta,
            allocation,
            sweep: sweep.clone_ref(py),
        })
    }

    /// The Lagrange dual bound of problem (41) and the allocation recovered from it.
    fn dual_bound(&self, py: Python<'_>) -> PyResult<PyDualBound> {
        let p = self.problem();
        let b = py.detach(|| alloc::dual_bound(&p));
        let message = b.message();
        Ok(PyDualBound {
            lower: b.lower,
            upper: b.upper,
            gap: b.gap,
            lambda_c: b.lambda_c,
            lambda_r: b.lambda_r,
            converged: b.converged,
            status: match b.status {
                alloc::DualStatus::Optimal => "optimal",
                alloc::DualStatus::Infeasible => "infeasible",
                alloc::DualStatus::Ceiling => "ceiling",
                alloc::DualStatus::IterationLimit => "iteration_limit",
            },
            message,
            evaluations: b.evaluations,
            candidates: b.candidates,
            allocation: PyAllocation::new(py, b.allocation, None)?,
        })
    }
}
}

binding! {
/// One subset: water-filling ("exact" | "bisection") or uniform power ("uniform").
#[pyfunction]
fn alloc_subset<'py>(py: Python<'py>; g, target, p_max, method = None) -> PyResult<PySubsetPower> {
    let g: PyReadonlyArray1<f64> = arg("g", g)?;
    let target: f64 = arg("target", target)?;
    let p_max: f64 = arg("p_max", p_max)?;
    let method: String = opt_arg("method", method, "exact".into())?;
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
    Ok(PySubsetPower::new(py, out))
}
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyProblem>()?;
    m.add_class::<PyAllocation>()?;
    m.add_class::<PySweep>()?;
    m.add_class::<PyRaca>()?;
    m.add_class::<PyDualBound>()?;
    m.add_class::<PySubsetPower>()?;
    m.add_function(wrap_pyfunction!(alloc_subset, m)?)?;
    Ok(())
}
