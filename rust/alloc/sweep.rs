//! Algorithm 4 (the η sweep) and the RACA baselines of the paper's Fig. 7 (docs/model.md §6.4,
//! §6.6).
//!
//! Algorithm 2 gives subcarrier n to communication iff SINR_com,n ≥ η SINR_rad,n. In floating
//! point the product fl(η SINR_rad,n) is non-decreasing in η, so the communication set shrinks
//! monotonically as η grows and changes only at the N thresholds t_n = max{η : SINR_com,n ≥
//! fl(η SINR_rad,n)}: there are at most N + 1 distinct η-splits (docs/model.md §6.4). The exact
//! sweep ([`sweep_exact`]) evaluates every one of them; [`sweep`] keeps a user's η grid (the
//! paper's Figs. 4–5 curves).
use super::chain::{uniform_chain, SideValue};
use super::subcarriers::{check_eta, eta_split, random_split, Joint, Problem, Rng};
use super::waterfill::{
    cap_log2_inv, level_sorted, ln_1p_mul, meets, PowerMethod, WaterFillMethod,
};
use super::wfchain::waterfill_chain;
use crate::error::CoreError;

/// One point of the sweep: a grid η, or one distinct split of the exact sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// The η of the point: the grid value, or a representative inside [`eta_lo`, `eta_hi`].
    pub eta: f64,
    /// Every η in the closed interval [eta_lo, eta_hi] gives this point's split (eta_hi may be
    /// +inf: every larger η).
    pub eta_lo: f64,
    pub eta_hi: f64,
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

/// The η sweep: every point and the feasible point of least total power.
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

/// The next float above a finite x ≥ 0 (`f64::next_up` needs Rust 1.86).
#[inline]
fn next_up(x: f64) -> f64 {
    debug_assert!(x >= 0.0 && x.is_finite());
    f64::from_bits(x.to_bits() + 1)
}

/// The largest η ≥ 0 with `c >= η * r` in floating point (Algorithm 2's test), +inf when every
/// finite η passes (r = 0, or c/r beyond the largest float). Inputs finite and ≥ 0.
///
/// fl(η r) is non-decreasing in η, so the test holds exactly on [0, t]. t is fl(c / r) or a
/// neighbour in nearly every case; otherwise a bisection over the ordered bit patterns of the
/// non-negative floats finds it (64 steps at most).
pub fn threshold(c: f64, r: f64) -> f64 {
    let ok = |eta: f64| c >= eta * r;
    if r == 0.0 || ok(f64::MAX) {
        return f64::INFINITY;
    }
    let q = c / r;
    if q.is_finite() {
        if ok(q) && !ok(next_up(q)) {
            return q;
        }
        if q > 0.0 {
            let down = f64::from_bits(q.to_bits() - 1);
            if ok(down) && !ok(q) {
                return down;
            }
        }
    }
    // ok(0) holds (c ≥ 0) and ok(f64::MAX) does not.
    let (mut lo, mut hi) = (0u64, f64::MAX.to_bits());
    while hi - lo > 1 {
        let m = lo + (hi - lo) / 2;
        if ok(f64::from_bits(m)) {
            lo = m;
        } else {
            hi = m;
        }
    }
    f64::from_bits(lo)
}

/// The distinct finite thresholds of a problem, ascending (docs/model.md §6.4).
fn thresholds(p: &Problem<'_>) -> Vec<f64> {
    let mut t: Vec<f64> = p
        .sinr_com
        .iter()
        .zip(p.sinr_rad)
        .map(|(&c, &r)| threshold(c, r))
        .filter(|t| t.is_finite())
        .collect();
    t.sort_unstable_by(|a, b| a.total_cmp(b));
    t.dedup();
    t
}

/// The closed η interval of split i (0 = the largest communication set) given the ascending
/// distinct thresholds `s`: [0, s_0], [next_up(s_0), s_1], …, [next_up(s_{k−1}), +inf].
fn interval(s: &[f64], i: usize) -> (f64, f64) {
    let lo = if i == 0 { 0.0 } else { next_up(s[i - 1]) };
    let hi = if i < s.len() { s[i] } else { f64::INFINITY };
    (lo, hi)
}

/// A readable η inside [lo, hi]: the geometric mean, hi/2 from 0, 2 lo towards +inf.
fn representative(lo: f64, hi: f64) -> f64 {
    let e = if hi == f64::INFINITY {
        if lo == 0.0 {
            1.0
        } else {
            (2.0 * lo).min(f64::MAX)
        }
    } else if lo == 0.0 {
        0.5 * hi
    } else {
        lo.sqrt() * hi.sqrt()
    };
    e.clamp(lo, hi.min(f64::MAX))
}

/// The exact Algorithm 4: every distinct η-split (at most N + 1, docs/model.md §6.4) powered by
/// `method`, and the feasible one of least total. Points run from η = 0 (every subcarrier on
/// communication) upwards; each carries its η interval and a representative η inside it.
pub fn sweep_exact(p: &Problem<'_>, method: PowerMethod) -> Sweep {
    evaluate(p, &exact_grid(p), method, true)
}

/// Every distinct split as a grid point: (representative η, η_lo, η_hi), split i at index i.
fn exact_grid(p: &Problem<'_>) -> Vec<(f64, f64, f64)> {
    let s = thresholds(p);
    (0..=s.len())
        .map(|i| {
            let (lo, hi) = interval(&s, i);
            (representative(lo, hi), lo, hi)
        })
        .collect()
}

/// Algorithm 4 on a user's η grid: Algorithms 2 + 3 at every η of the grid, keep the feasible η
/// of least total. Each point also reports the η interval of its split.
pub fn sweep(p: &Problem<'_>, etas: &[f64], method: PowerMethod) -> Result<Sweep, CoreError> {
    check_etas(etas)?;
    let s = thresholds(p);
    let grid: Vec<(f64, f64, f64)> = etas
        .iter()
        .map(|&eta| {
            let (lo, hi) = interval(&s, s.partition_point(|&t| t < eta));
            (eta, lo, hi)
        })
        .collect();
    Ok(evaluate(p, &grid, method, false))
}

/// Algorithms 2 + 3 at every (η, η_lo, η_hi) of `grid`; `every_split`: the grid is the exact
/// sweep's, point i = split i.
///
/// With water-filling (exact or bisection) on the exact sweep, every split's two subsets come
/// from the chains of nested subsets (rust/alloc/wfchain.rs, O(log² N) per split). On a user grid the per-η work
/// is arithmetic only: each side's subcarriers are sorted by gain and their logarithms taken
/// once, and every η filters those lists (O(N), no sort, no transcendental but one exp2). The
/// winning split is then re-solved by the full path (powers, achieved rates, the polish that
/// guarantees the target) and its point reports that.
fn evaluate(
    p: &Problem<'_>,
    grid: &[(f64, f64, f64)],
    method: PowerMethod,
    every_split: bool,
) -> Sweep {
    let mut points = Vec::with_capacity(grid.len());
    let point = |(eta, eta_lo, eta_hi): (f64, f64, f64),
                 n_com: usize,
                 (p_com, com_feasible, com_short): SideValue,
                 (p_rad, rad_feasible, rad_short): SideValue| SweepPoint {
        eta,
        eta_lo,
        eta_hi,
        n_com,
        n_rad: p.len() - n_com,
        p_com,
        p_rad,
        com_feasible,
        rad_feasible,
        shortfall: com_short + rad_short,
    };
    let chain: Option<Chain> = match method {
        // Bisection water-filling too: its level is the exact one to rounding (docs/model.md
        // §6.4), and the winner below is re-solved by bisection itself.
        PowerMethod::WaterFill(_) if every_split => Some(waterfill_chain),
        PowerMethod::Uniform => Some(uniform_chain),
        _ => None,
    };
    if let Some(chain) = chain {
        // Every distinct split's two subsets along the nested chains, by incremental sums
        // (docs/model.md §6.4); each grid point takes its split's record.
        let (com, rad, n_com, s) = chain_splits(p, chain);
        for &g3 in grid {
            let i = s.partition_point(|&t| t < g3.0);
            points.push(point(g3, n_com[i], com[i], rad[i]));
        }
    } else if method == PowerMethod::WaterFill(WaterFillMethod::Exact) {
        let com = SortedSide::new(p.sinr_com, p.p_max);
        let rad = SortedSide::new(p.sinr_rad, p.p_max);
        let mut gamma = vec![false; p.len()];
        let mut scratch = Scratch::default();
        for &g3 in grid {
            for (g, (&c, &r)) in gamma.iter_mut().zip(p.sinr_com.iter().zip(p.sinr_rad)) {
                *g = c >= g3.0 * r;
            }
            let n_com = gamma.iter().filter(|&&g| g).count();
            let c = com.solve(&gamma, true, p.c_min, p.p_max, &mut scratch);
            let r = rad.solve(&gamma, false, p.i_min, p.p_max, &mut scratch);
            points.push(point(g3, n_com, c, r));
        }
    } else {
        for &g3 in grid {
            let j = p.allocate(&eta_split(p.sinr_com, p.sinr_rad, g3.0), method);
            let side = |s: &super::waterfill::SubsetPower| (s.total, s.feasible, s.shortfall);
            points.push(point(g3, j.n_com(), side(&j.com), side(&j.rad)));
        }
    }
    // The winner is re-solved by the full path, whose verdict is final. Should it disagree with
    // the fast path (a target within rounding of a capacity summed in another order), that point
    // takes the full path's outcome and the next best is tried: at most one pass per point.
    let mut best: Option<usize> = None;
    let mut allocation = None;
    for _ in 0..points.len() {
        best = None;
        for (i, q) in points.iter().enumerate() {
            if q.feasible() && best.is_none_or(|b| q.total() < points[b].total()) {
                best = Some(i);
            }
        }
        let Some(i) = best else { break };
        let j = p.allocate(&eta_split(p.sinr_com, p.sinr_rad, grid[i].0), method);
        let q = &mut points[i];
        q.p_com = j.com.total;
        q.p_rad = j.rad.total;
        q.com_feasible = j.com.feasible;
        q.rad_feasible = j.rad.feasible;
        q.shortfall = j.shortfall();
        if j.feasible() {
            allocation = Some(j);
            break;
        }
        best = None;
    }
    Sweep {
        points,
        best,
        allocation,
    }
}

/// A side's records on a growing chain of subsets: (gains in chain order, prefix lengths,
/// target, P_max) → one (Σ P, feasible, shortfall) per length.
type Chain = fn(&[f64], &[usize], f64, f64) -> Vec<SideValue>;

/// The records of every distinct η-split i (numbered as in [`interval`]) by `chain`: the
/// communication and the sensing subset's (Σ P, feasible, shortfall), the number of
/// communication subcarriers, and the distinct finite thresholds. Split i gives communication
/// the subcarriers with t_n ≥ s_i (s_K = +inf): ordered by threshold, the sensing subsets are
/// the growing prefixes and the communication subsets the growing suffixes read backwards,
/// each a chain for [`uniform_chain`] or [`waterfill_chain`] (docs/model.md §6.4).
fn chain_splits(
    p: &Problem<'_>,
    chain: Chain,
) -> (Vec<SideValue>, Vec<SideValue>, Vec<usize>, Vec<f64>) {
    let t: Vec<f64> = p
        .sinr_com
        .iter()
        .zip(p.sinr_rad)
        .map(|(&c, &r)| threshold(c, r))
        .collect();
    let mut s: Vec<f64> = t.iter().copied().filter(|t| t.is_finite()).collect();
    s.sort_unstable_by(|a, b| a.total_cmp(b));
    s.dedup();
    // Ascending threshold, ties in index order.
    let mut ord: Vec<usize> = (0..p.len()).collect();
    ord.sort_by(|&a, &b| t[a].total_cmp(&t[b]));
    let n = p.len();
    // b[i] = #{n : t_n < s_i}: split i's sensing subset is ord[..b[i]].
    let b: Vec<usize> = (0..=s.len())
        .map(|i| {
            let hi = s.get(i).copied().unwrap_or(f64::INFINITY);
            ord.partition_point(|&m| t[m] < hi)
        })
        .collect();
    let g_rad: Vec<f64> = ord.iter().map(|&m| p.sinr_rad[m]).collect();
    let rad = chain(&g_rad, &b, p.i_min, p.p_max);
    let g_com: Vec<f64> = ord.iter().rev().map(|&m| p.sinr_com[m]).collect();
    let lens: Vec<usize> = b.iter().rev().map(|&b| n - b).collect();
    let mut com = chain(&g_com, &lens, p.c_min, p.p_max);
    com.reverse();
    let n_com = b.iter().map(|&b| n - b).collect();
    (com, rad, n_com, s)
}

/// One side's subcarriers sorted by inverse gain, with their logarithms.
pub(super) struct SortedSide {
    /// Indices into the problem, ascending u = 1/g (g > 0 and u finite only).
    order: Vec<usize>,
    u: Vec<f64>,
    log2u: Vec<f64>,
    caplog: Vec<f64>,
    /// Subcarriers with g > 0 whose 1/g overflows (beyond every finite level, docs/model.md
    /// §6.3) and their capacities log2(1 + P_max g).
    far: Vec<(usize, f64)>,
}

#[derive(Default)]
pub(super) struct Scratch {
    u: Vec<f64>,
    log2u: Vec<f64>,
    caplog: Vec<f64>,
}

impl SortedSide {
    pub(super) fn new(g: &[f64], p_max: f64) -> Self {
        let mut order: Vec<usize> = (0..g.len())
            .filter(|&i| g[i] > 0.0 && (1.0 / g[i]).is_finite())
            .collect();
        order.sort_unstable_by(|&a, &b| g[b].total_cmp(&g[a]));
        let u: Vec<f64> = order.iter().map(|&i| 1.0 / g[i]).collect();
        let log2u = u.iter().map(|u| u.log2()).collect();
        let caplog = u.iter().map(|&u| cap_log2_inv(p_max, u)).collect();
        let far = (0..g.len())
            .filter(|&i| g[i] > 0.0 && !(1.0 / g[i]).is_finite())
            .map(|i| (i, ln_1p_mul(p_max, g[i]) / std::f64::consts::LN_2))
            .collect();
        SortedSide {
            order,
            u,
            log2u,
            caplog,
            far,
        }
    }

    /// (Σ P, feasible, shortfall) of the members `gamma[i] == side`, as the full path
    /// (`waterfill::exact`) decides them.
    pub(super) fn solve(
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
        let (mut far_cap, mut n_far) = (0.0, 0usize);
        for &(i, c) in &self.far {
            if gamma[i] == side {
                far_cap += c;
                n_far += 1;
            }
        }
        let cap = cap + far_cap;
        // The best effort: P_max on every member that can use it.
        let all_on = p_max * (s.u.len() + n_far) as f64;
        if !meets(cap, target) {
            return (all_on, false, (target - cap).max(0.0));
        }
        match level_sorted(&s.u, &s.log2u, &s.caplog, target, p_max) {
            Some(level) => (
                s.u.iter().map(|&u| (level - u).clamp(0.0, p_max)).sum(),
                true,
                0.0,
            ),
            // The level lies beyond the largest float: the full path gives the best effort.
            None => (all_on, true, 0.0),
        }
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
    /// Median total over all draws, an infeasible draw counting as +inf (mean of the two middle
    /// ones for an even count; +inf when at least half the draws are infeasible). Counting the
    /// failures keeps the comparison paired: on the same draws water-filling is never above
    /// uniform power, so RACA2's median is never above RACA3's (docs/model.md §6.6). A median
    /// over the feasible draws alone would drop a different set of draws for each method.
    pub median_total: f64,
    /// Share of draws that are infeasible, in [0, 1].
    pub infeasible_share: f64,
    /// The draw at the (lower) median, as a representative; None if that draw is infeasible.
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
    p.check_n_com(n_com)?;
    check_draws(draws)?;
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
    let key = |i: usize| {
        if feasible[i] {
            totals[i]
        } else {
            f64::INFINITY
        }
    };
    let mut order: Vec<usize> = (0..draws).collect();
    order.sort_by(|&a, &b| key(a).total_cmp(&key(b)));
    let (lo, hi) = (order[(draws - 1) / 2], order[draws / 2]);
    let median_total = 0.5 * (key(lo) + key(hi));
    let median_allocation = feasible[lo].then(|| p.allocate(&splits[lo], method));
    let k = feasible.iter().filter(|&&f| f).count();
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

/// The proposed method's sweep, or RACA1's: exact over every distinct split when `etas` is
/// None, else on the grid.
pub fn sweep_on(
    p: &Problem<'_>,
    etas: Option<&[f64]>,
    method: PowerMethod,
) -> Result<Sweep, CoreError> {
    match etas {
        None => Ok(sweep_exact(p, method)),
        Some(e) => sweep(p, e, method),
    }
}

/// RACA1–3 exactly as docs/model.md §6.6 defines them; `etas` None = the exact sweep.
pub fn raca(
    p: &Problem<'_>,
    kind: Raca,
    etas: Option<&[f64]>,
    draws: usize,
    seed: u64,
) -> Result<RacaResult, CoreError> {
    match kind {
        Raca::Raca1 => Ok(RacaResult {
            kind,
            sweep: sweep_on(p, etas, PowerMethod::Uniform)?,
            draws: None,
        }),
        Raca::Raca2 | Raca::Raca3 => {
            check_draws(draws)?;
            let proposed = sweep_on(p, etas, PowerMethod::WATERFILL)?;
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

/// The most random draws one call makes (each keeps a split of N booleans).
pub const MAX_DRAWS: usize = 10_000_000;

fn check_draws(draws: usize) -> Result<(), CoreError> {
    if draws == 0 || draws > MAX_DRAWS {
        return Err(CoreError::invalid(
            "draws",
            format!("must be in [1, {MAX_DRAWS}], got {draws}"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testing::sinr_instance as instance;

    /// [`instance`] with equal ratios and a zero gain on either side.
    fn tied_instance(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut c, mut r) = instance(seed, n);
        c[1] = 2.0 * r[1];
        c[2] = 2.0 * r[2];
        c[4] = 0.0;
        r[5] = 0.0;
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
            let r1 = raca(&p, Raca::Raca1, Some(&grid()), 1, 0).unwrap();
            let t1 = r1
                .sweep
                .allocation
                .as_ref()
                .map_or(f64::INFINITY, |a| a.total());
            assert!(alloc.total() <= t1 * (1.0 + 1e-12));
            let r2 = raca(&p, Raca::Raca2, Some(&grid()), 50, seed).unwrap();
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
    fn threshold_is_the_last_eta_that_passes() {
        let mut rng = Rng::new(11);
        let specials = [0.0, 5e-324, 1e-310, 1e-300, 1.0, 3.0, 1e300, f64::MAX];
        for i in 0..4000 {
            let pick = |rng: &mut Rng| {
                if i % 4 == 0 {
                    specials[rng.below(specials.len() as u64) as usize]
                } else {
                    10f64.powf(-8.0 + 16.0 * rng.uniform())
                }
            };
            let (c, r) = (pick(&mut rng), pick(&mut rng));
            let t = threshold(c, r);
            if t.is_infinite() {
                assert!(c >= f64::MAX * r, "c={c:e} r={r:e}");
            } else {
                assert!(c >= t * r, "c={c:e} r={r:e} t={t:e}");
                assert!(c < next_up(t) * r, "c={c:e} r={r:e} t={t:e}");
            }
        }
    }

    #[test]
    fn exact_sweep_visits_every_split_once_and_beats_any_grid() {
        for seed in 0..40 {
            let (mut c, mut r) = instance(seed + 200, 64);
            // Ties and zeros: equal ratios, a zero gain on either side, both zero.
            c[1] = 2.0 * r[1];
            c[2] = 2.0 * r[2];
            c[5] = 0.0;
            r[6] = 0.0;
            c[7] = 0.0;
            r[7] = 0.0;
            let (cmin, imin) = (
                60.0 + 10.0 * (seed % 7) as f64,
                80.0 + 15.0 * (seed % 5) as f64,
            );
            let p = Problem::new(&c, &r, cmin, imin, 50.0).unwrap();
            let ex = sweep_exact(&p, PowerMethod::WATERFILL);
            assert!(ex.points.len() <= c.len() + 1);
            // Contiguous closed intervals from 0 to +inf, each split distinct and equal to the
            // η rule at both ends and at the representative.
            assert_eq!(ex.points[0].eta_lo, 0.0);
            assert_eq!(ex.points.last().unwrap().eta_hi, f64::INFINITY);
            let mut splits = Vec::new();
            for (k, q) in ex.points.iter().enumerate() {
                assert!(q.eta_lo <= q.eta && q.eta <= q.eta_hi);
                let g = eta_split(&c, &r, q.eta);
                assert_eq!(g, eta_split(&c, &r, q.eta_lo));
                if q.eta_hi.is_finite() {
                    assert_eq!(g, eta_split(&c, &r, q.eta_hi));
                    assert_eq!(next_up(q.eta_hi), ex.points[k + 1].eta_lo);
                }
                splits.push(g);
            }
            let n = splits.len();
            splits.dedup();
            assert_eq!(splits.len(), n, "a split repeated");
            // Every η of a dense grid (and the thresholds' neighbours) lands on a visited split,
            // and no grid beats the exact sweep.
            let mut etas: Vec<f64> = (0..400)
                .map(|i| 10f64.powf(-4.0 + i as f64 / 40.0))
                .collect();
            for (&a, &b) in c.iter().zip(&r) {
                let t = threshold(a, b);
                if t.is_finite() {
                    etas.push(t);
                    etas.push(next_up(t));
                }
            }
            let grid = sweep(&p, &etas, PowerMethod::WATERFILL).unwrap();
            for q in &grid.points {
                let g = eta_split(&c, &r, q.eta);
                let k = splits
                    .iter()
                    .position(|s| *s == g)
                    .expect("split not visited");
                assert_eq!(
                    (q.eta_lo, q.eta_hi),
                    (ex.points[k].eta_lo, ex.points[k].eta_hi)
                );
            }
            match (grid.best, ex.best) {
                (Some(gb), Some(eb)) => {
                    assert!(ex.points[eb].total() <= grid.points[gb].total() * (1.0 + 1e-12))
                }
                (Some(_), None) => panic!("the grid found a feasible split the exact sweep missed"),
                _ => {}
            }
        }
    }

    #[test]
    fn uniform_sweep_matches_the_split_by_split_path() {
        // The chain's records (rust/alloc/chain.rs) against p.allocate on every split, on the
        // exact sweep and on a grid, and the same winner.
        for seed in 0..25u64 {
            let (c, r) = tied_instance(seed + 400, 40 + 9 * seed as usize);
            let n = c.len() as f64;
            let p = Problem::new(&c, &r, 0.8 * n, 1.1 * n + seed as f64, 50.0).unwrap();
            for grid in [None, Some(grid())] {
                let fast = sweep_on(&p, grid.as_deref(), PowerMethod::Uniform).unwrap();
                let mut old_best: Option<usize> = None;
                for (k, q) in fast.points.iter().enumerate() {
                    let j = p.allocate(&eta_split(&c, &r, q.eta), PowerMethod::Uniform);
                    assert_eq!(q.n_com, j.n_com());
                    assert_eq!(
                        (q.com_feasible, q.rad_feasible),
                        (j.com.feasible, j.rad.feasible)
                    );
                    assert!(
                        (q.total() - j.total()).abs() <= 1e-12 * j.total(),
                        "seed {seed}"
                    );
                    assert!((q.shortfall - j.shortfall()).abs() <= 1e-12 * (1.0 + j.shortfall()));
                    if j.feasible()
                        && old_best.is_none_or(|b| {
                            let jb = p.allocate(
                                &eta_split(&c, &r, fast.points[b].eta),
                                PowerMethod::Uniform,
                            );
                            j.total() < jb.total()
                        })
                    {
                        old_best = Some(k);
                    }
                }
                assert_eq!(fast.best, old_best, "seed {seed}");
            }
        }
    }

    /// The exact sweep's points by the split-by-split path (`SortedSide::solve` per split, the
    /// implementation before the chain), for comparison.
    fn exact_split_by_split(p: &Problem<'_>) -> Sweep {
        evaluate(p, &exact_grid(p), PowerMethod::WATERFILL, false)
    }

    /// The same splits (η intervals, sizes, verdicts) point by point, with totals and
    /// shortfalls within `tol` relative.
    fn assert_points_agree(fast: &Sweep, old: &Sweep, tol: f64, seed: u64) {
        assert_eq!(fast.points.len(), old.points.len());
        for (a, b) in fast.points.iter().zip(&old.points) {
            assert_eq!(
                (a.eta_lo, a.eta_hi, a.n_com, a.com_feasible, a.rad_feasible),
                (b.eta_lo, b.eta_hi, b.n_com, b.com_feasible, b.rad_feasible),
                "seed {seed}"
            );
            for (x, y) in [(a.p_com, b.p_com), (a.p_rad, b.p_rad)] {
                assert!(
                    (x - y).abs() <= tol * y.abs(),
                    "seed {seed}: {x:e} vs {y:e}"
                );
            }
            assert!((a.shortfall - b.shortfall).abs() <= tol * (1.0 + b.shortfall));
        }
    }

    #[test]
    fn waterfill_chain_sweep_matches_the_split_by_split_path() {
        for seed in 0..30u64 {
            let (c, r) = tied_instance(seed + 700, 30 + 11 * seed as usize);
            let n = c.len() as f64;
            let p_max = [50.0, 5.0, 1e4][seed as usize % 3];
            let p = Problem::new(&c, &r, 0.9 * n, 1.2 * n + seed as f64, p_max).unwrap();
            let fast = sweep_exact(&p, PowerMethod::WATERFILL);
            let old = exact_split_by_split(&p);
            assert_points_agree(&fast, &old, 1e-12, seed);
            assert_eq!(fast.best, old.best, "seed {seed}");
            assert_eq!(fast.allocation, old.allocation, "seed {seed}");
        }
    }

    #[test]
    fn bisection_sweep_matches_the_split_by_split_bisection() {
        // The exact sweep with bisection water-filling takes its records from the exact chain
        // (docs/model.md §6.4); the old path solved every split by bisection. Same splits, same
        // verdicts, totals to 1e-10 relative, and the winner re-solved by bisection.
        let bis = PowerMethod::WaterFill(WaterFillMethod::Bisection);
        for seed in 0..30u64 {
            let (c, r) = tied_instance(seed + 900, 20 + 13 * seed as usize);
            let n = c.len() as f64;
            let p_max = [50.0, 5.0, 1e4][seed as usize % 3];
            let p = Problem::new(&c, &r, 0.9 * n, 1.2 * n + seed as f64, p_max).unwrap();
            let fast = sweep_exact(&p, bis);
            let old = evaluate(&p, &exact_grid(&p), bis, false);
            assert_points_agree(&fast, &old, 1e-10, seed);
            match (fast.best, old.best) {
                (Some(f), Some(o)) => {
                    let (tf, to) = (fast.points[f].total(), old.points[o].total());
                    assert!(
                        (tf - to).abs() <= 1e-10 * to,
                        "seed {seed}: {tf:e} vs {to:e}"
                    );
                    // The winner's record is the bisection full path's.
                    let j = p.allocate(&eta_split(&c, &r, fast.points[f].eta), bis);
                    assert_eq!(fast.allocation.as_ref(), Some(&j), "seed {seed}");
                    assert_eq!(tf, j.total());
                }
                (None, None) => {}
                other => panic!("seed {seed}: winners {other:?}"),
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
