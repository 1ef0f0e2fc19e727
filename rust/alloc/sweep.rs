//! Algorithm 4 (the η sweep) and the RACA baselines of the paper's Fig. 7 (MODEL.md §5.3).
use super::subcarriers::{check_eta, eta_split, random_split, Joint, Problem, Rng};
use super::waterfill::{level_sorted, meets, PowerMethod, WaterFillMethod};
use crate::error::CoreError;

/// One grid point of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    pub eta: f64,
    pub n_com: usize,
    pub n_rad: usize,
    /// Σ P over the communication subset, W (the best effort when that subset is infeasible).
    pub p_com: f64,
    /// Σ P over the sensing subset, W (likewise).
    pub p_rad: f64,
    pub com_feasible: bool,
    pub rad_feasible: bool,
    /// Σ shortfalls, bits.
    pub shortfall: f64,
}

impl SweepPoint {
    pub fn feasible(&self) -> bool {
        self.com_feasible && self.rad_feasible
    }
    pub fn total(&self) -> f64 {
        self.p_com + self.p_rad
    }
}

/// The η sweep: every grid point and the feasible point of least total power.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub points: Vec<SweepPoint>,
    /// Index of the feasible point of least total (the first on ties); None if none is feasible.
    pub best: Option<usize>,
    /// The allocation at `best`; None if none is feasible.
    pub allocation: Option<Joint>,
}

/// Validates an η grid: non-empty, finite, ≥ 0.
pub fn check_etas(etas: &[f64]) -> Result<(), CoreError> {
    if etas.is_empty() {
        return Err(CoreError::invalid("etas", "must hold at least one value"));
    }
    for &e in etas {
        check_eta("etas", e)?;
    }
    Ok(())
}

/// Algorithm 4: Algorithms 2 + 3 at every η of the grid, keep the feasible η of least total.
///
/// With exact water-filling the per-η work is arithmetic only: each side's subcarriers are sorted
/// by gain and their logarithms taken once, and every η filters those lists (O(N), no sort, no
/// transcendental but one exp2). The winning split is then re-solved by the full path (powers,
/// achieved rates, the polish that guarantees the target) and its grid point reports that.
pub fn sweep(p: &Problem<'_>, etas: &[f64], method: PowerMethod) -> Result<Sweep, CoreError> {
    check_etas(etas)?;
    let mut points = Vec::with_capacity(etas.len());
    if method == PowerMethod::WaterFill(WaterFillMethod::Exact) {
        let com = SortedSide::new(p.sinr_com, p.p_max);
        let rad = SortedSide::new(p.sinr_rad, p.p_max);
        let mut gamma = vec![false; p.len()];
        let mut scratch = Scratch::default();
        for &eta in etas {
            for (g, (&c, &r)) in gamma.iter_mut().zip(p.sinr_com.iter().zip(p.sinr_rad)) {
                *g = c >= eta * r;
            }
            let n_com = gamma.iter().filter(|&&g| g).count();
            let (p_com, com_ok, com_short) =
                com.solve(&gamma, true, p.c_min, p.p_max, &mut scratch);
            let (p_rad, rad_ok, rad_short) =
                rad.solve(&gamma, false, p.i_min, p.p_max, &mut scratch);
            points.push(SweepPoint {
                eta,
                n_com,
                n_rad: p.len() - n_com,
                p_com,
                p_rad,
                com_feasible: com_ok,
                rad_feasible: rad_ok,
                shortfall: com_short + rad_short,
            });
        }
    } else {
        for &eta in etas {
            let j = p.allocate(&eta_split(p.sinr_com, p.sinr_rad, eta), method);
            let n_com = j.n_com();
            points.push(SweepPoint {
                eta,
                n_com,
                n_rad: p.len() - n_com,
                p_com: j.com.total,
                p_rad: j.rad.total,
                com_feasible: j.com.feasible,
                rad_feasible: j.rad.feasible,
                shortfall: j.shortfall(),
            });
        }
    }
    let mut best: Option<usize> = None;
    for (i, q) in points.iter().enumerate() {
        if q.feasible() && best.is_none_or(|b| q.total() < points[b].total()) {
            best = Some(i);
        }
    }
    let allocation = best.map(|i| {
        let j = p.allocate(&eta_split(p.sinr_com, p.sinr_rad, etas[i]), method);
        let q = &mut points[i];
        q.p_com = j.com.total;
        q.p_rad = j.rad.total;
        q.com_feasible = j.com.feasible;
        q.rad_feasible = j.rad.feasible;
        q.shortfall = j.shortfall();
        j
    });
    Ok(Sweep {
        points,
        best,
        allocation,
    })
}

/// One side's subcarriers sorted by inverse gain, with their logarithms.
struct SortedSide {
    /// Indices into the problem, ascending u = 1/g (g > 0 only).
    order: Vec<usize>,
    u: Vec<f64>,
    log2u: Vec<f64>,
    caplog: Vec<f64>,
}

#[derive(Default)]
struct Scratch {
    u: Vec<f64>,
    log2u: Vec<f64>,
    caplog: Vec<f64>,
}

impl SortedSide {
    fn new(g: &[f64], p_max: f64) -> Self {
        let mut order: Vec<usize> = (0..g.len()).filter(|&i| g[i] > 0.0).collect();
        order.sort_unstable_by(|&a, &b| g[b].total_cmp(&g[a]));
        let u: Vec<f64> = order.iter().map(|&i| 1.0 / g[i]).collect();
        let log2u = u.iter().map(|u| u.log2()).collect();
        let caplog = u
            .iter()
            .map(|&u| (p_max / u).ln_1p() / std::f64::consts::LN_2)
            .collect();
        SortedSide {
            order,
            u,
            log2u,
            caplog,
        }
    }

    /// (Σ P, feasible, shortfall) of the members `gamma[i] == side`.
    fn solve(
        &self,
        gamma: &[bool],
        side: bool,
        target: f64,
        p_max: f64,
        s: &mut Scratch,
    ) -> (f64, bool, f64) {
        if target == 0.0 {
            return (0.0, true, 0.0);
        }
        s.u.clear();
        s.log2u.clear();
        s.caplog.clear();
        let mut cap = 0.0;
        for (k, &i) in self.order.iter().enumerate() {
            if gamma[i] == side {
                s.u.push(self.u[k]);
                s.log2u.push(self.log2u[k]);
                s.caplog.push(self.caplog[k]);
                cap += self.caplog[k];
            }
        }
        if !meets(cap, target) {
            // The best effort: P_max on every member that can use it.
            return (p_max * s.u.len() as f64, false, (target - cap).max(0.0));
        }
        let level = level_sorted(&s.u, &s.log2u, &s.caplog, target, p_max);
        (
            s.u.iter().map(|&u| (level - u).clamp(0.0, p_max)).sum(),
            true,
            0.0,
        )
    }
}

/// The baselines of Fig. 7.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Raca {
    /// Algorithm 2 subcarriers + uniform power, swept over the η grid (its own best η).
    Raca1,
    /// Random subcarriers + water-filling.
    Raca2,
    /// Random subcarriers + uniform power.
    Raca3,
}

/// Many seeded random splits, each with the same number of communication subcarriers.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomDraws {
    pub n_com: usize,
    /// Total power per draw, W (the best effort for infeasible draws).
    pub totals: Vec<f64>,
    pub feasible: Vec<bool>,
    /// Median total over the feasible draws (mean of the two middle ones for an even count);
    /// NaN if no draw is feasible.
    pub median_total: f64,
    /// Share of draws that are infeasible, in [0, 1].
    pub infeasible_share: f64,
    /// The feasible draw at the (lower) median, as a representative; None if none is feasible.
    pub median_allocation: Option<Joint>,
}

/// `draws` random splits with `n_com` communication subcarriers from a generator seeded by
/// `seed`, each powered by `method`.
pub fn random_draws(
    p: &Problem<'_>,
    n_com: usize,
    draws: usize,
    seed: u64,
    method: PowerMethod,
) -> Result<RandomDraws, CoreError> {
    if n_com > p.len() {
        return Err(CoreError::invalid(
            "n_com",
            format!("must be <= N = {}, got {n_com}", p.len()),
        ));
    }
    if draws == 0 {
        return Err(CoreError::invalid("draws", "must be >= 1"));
    }
    let mut rng = Rng::new(seed);
    let mut totals = Vec::with_capacity(draws);
    let mut feasible = Vec::with_capacity(draws);
    let mut splits = Vec::with_capacity(draws);
    for _ in 0..draws {
        let gamma = random_split(p.len(), n_com, &mut rng);
        let j = p.allocate(&gamma, method);
        totals.push(j.total());
        feasible.push(j.feasible());
        splits.push(gamma);
    }
    let mut ok: Vec<usize> = (0..draws).filter(|&i| feasible[i]).collect();
    ok.sort_by(|&a, &b| totals[a].total_cmp(&totals[b]));
    let k = ok.len();
    let (median_total, median_allocation) = if k == 0 {
        (f64::NAN, None)
    } else {
        let lo = ok[(k - 1) / 2];
        let hi = ok[k / 2];
        (
            0.5 * (totals[lo] + totals[hi]),
            Some(p.allocate(&splits[lo], method)),
        )
    };
    let infeasible_share = (draws - k) as f64 / draws as f64;
    Ok(RandomDraws {
        n_com,
        totals,
        feasible,
        median_total,
        infeasible_share,
        median_allocation,
    })
}

/// The outcome of one baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct RacaResult {
    pub kind: Raca,
    /// RACA1: its own η sweep (uniform power). RACA2/3: the proposed method's sweep
    /// (water-filling) that fixes the number of communication subcarriers.
    pub sweep: Sweep,
    /// RACA2/3: the random draws; None for RACA1.
    pub draws: Option<RandomDraws>,
}

/// The number of communication subcarriers the proposed method's best split uses; when no η is
/// feasible, that of the grid point with the least total shortfall (the first on ties).
pub fn reference_n_com(s: &Sweep) -> usize {
    match s.best {
        Some(i) => s.points[i].n_com,
        None => {
            let mut best = 0;
            for (i, q) in s.points.iter().enumerate() {
                if q.shortfall < s.points[best].shortfall {
                    best = i;
                }
            }
            s.points[best].n_com
        }
    }
}

/// RACA1–3 exactly as MODEL.md §5.3 defines them.
pub fn raca(
    p: &Problem<'_>,
    kind: Raca,
    etas: &[f64],
    draws: usize,
    seed: u64,
) -> Result<RacaResult, CoreError> {
    match kind {
        Raca::Raca1 => Ok(RacaResult {
            kind,
            sweep: sweep(p, etas, PowerMethod::Uniform)?,
            draws: None,
        }),
        Raca::Raca2 | Raca::Raca3 => {
            let proposed = sweep(p, etas, PowerMethod::WATERFILL)?;
            let n_com = reference_n_com(&proposed);
            let method = if kind == Raca::Raca2 {
                PowerMethod::WATERFILL
            } else {
                PowerMethod::Uniform
            };
            let d = random_draws(p, n_com, draws, seed, method)?;
            Ok(RacaResult {
                kind,
                sweep: proposed,
                draws: Some(d),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(seed);
        let c = (0..n)
            .map(|_| 10f64.powf(-1.0 + 3.0 * rng.uniform()))
            .collect();
        let r = (0..n).map(|_| 0.5 + 9.5 * rng.uniform()).collect();
        (c, r)
    }

    fn grid() -> Vec<f64> {
        (0..100).map(|i| 0.05 * i as f64 + 0.05).collect()
    }

    #[test]
    fn sweep_best_is_least_feasible_and_beats_baselines() {
        for seed in 0..20 {
            let (c, r) = instance(seed, 128);
            let p = Problem::new(&c, &r, 200.0, 300.0, 50.0).unwrap();
            let s = sweep(&p, &grid(), PowerMethod::WATERFILL).unwrap();
            let b = s.best.expect("feasible instance");
            for q in s.points.iter().filter(|q| q.feasible()) {
                // The winner is re-solved by the full path: equal totals differ by an ulp.
                assert!(s.points[b].total() <= q.total() * (1.0 + 1e-12));
            }
            let alloc = s.allocation.as_ref().unwrap();
            assert!(alloc.com.achieved >= 200.0 && alloc.rad.achieved >= 300.0);
            let r1 = raca(&p, Raca::Raca1, &grid(), 1, 0).unwrap();
            let t1 = r1
                .sweep
                .allocation
                .as_ref()
                .map_or(f64::INFINITY, |a| a.total());
            assert!(alloc.total() <= t1 * (1.0 + 1e-12));
            let r2 = raca(&p, Raca::Raca2, &grid(), 50, seed).unwrap();
            let d2 = r2.draws.unwrap();
            assert_eq!(d2.n_com, s.points[b].n_com);
            assert_eq!(d2.totals.len(), 50);
        }
    }

    #[test]
    fn fast_sweep_matches_the_generic_path() {
        use crate::alloc::waterfill::WaterFillMethod;
        for seed in 0..20 {
            let (mut c, r) = instance(seed + 50, 100);
            c[3] = 0.0; // a zero gain on the communication side
            let p = Problem::new(&c, &r, 150.0, 200.0 + 10.0 * seed as f64, 50.0).unwrap();
            let fast = sweep(&p, &grid(), PowerMethod::WATERFILL).unwrap();
            let slow = sweep(
                &p,
                &grid(),
                PowerMethod::WaterFill(WaterFillMethod::Bisection),
            )
            .unwrap();
            for (a, b) in fast.points.iter().zip(&slow.points) {
                assert_eq!(
                    (a.n_com, a.com_feasible, a.rad_feasible),
                    (b.n_com, b.com_feasible, b.rad_feasible)
                );
                assert!(
                    (a.total() - b.total()).abs() <= 1e-10 * b.total(),
                    "{} vs {}",
                    a.total(),
                    b.total()
                );
                assert!((a.shortfall - b.shortfall).abs() <= 1e-9 * (1.0 + b.shortfall));
            }
        }
    }

    #[test]
    fn random_draws_are_reproducible() {
        let (c, r) = instance(3, 64);
        let p = Problem::new(&c, &r, 50.0, 80.0, 50.0).unwrap();
        let a = random_draws(&p, 20, 30, 42, PowerMethod::Uniform).unwrap();
        let b = random_draws(&p, 20, 30, 42, PowerMethod::Uniform).unwrap();
        assert_eq!(a, b);
        let c2 = random_draws(&p, 20, 30, 43, PowerMethod::Uniform).unwrap();
        assert_ne!(a.totals, c2.totals);
    }

    #[test]
    fn infeasible_grid_reports_none() {
        let (c, r) = instance(1, 8);
        let p = Problem::new(&c, &r, 1e6, 1.0, 50.0).unwrap();
        let s = sweep(&p, &[0.5, 1.0, 2.0], PowerMethod::WATERFILL).unwrap();
        assert!(s.best.is_none() && s.allocation.is_none());
        assert!(s.points.iter().all(|q| !q.feasible()));
        assert!(check_etas(&[]).is_err());
        assert_eq!(check_etas(&[1.0, -1.0]).unwrap_err().argument(), "etas");
    }
}
