//! The Lagrange dual bound of problem (41) (docs/model.md §6.7; Yu & Lui, IEEE Trans. Commun.
//! 54(7), 2006).
//!
//! Dual function, multipliers (λ_c, λ_r) ≥ 0 in W per bit:
//! D(λ_c, λ_r) = λ_c C_min + λ_r I_min + Σ_n min(v(λ_c, SINR_com,n), v(λ_r, SINR_rad,n)),
//! v(λ, g) = min_{0 ≤ P ≤ P_max} P − λ log2(1 + P g), attained at P = clip(λ/ln 2 − 1/g, 0, P_max).
//! D is concave; by weak duality every D(λ_c, λ_r) is a lower bound on the optimum of (41).
//!
//! - *Bounded or not.* D grows without bound along a ray exactly when the targets cannot be met
//!   even with time sharing, i.e. when the LP relaxation Σ θ_n cap_c,n ≥ C_min,
//!   Σ (1 − θ_n) cap_r,n ≥ I_min, θ ∈ [0, 1]^N (cap = log2(1 + P_max g)) is infeasible (Farkas).
//!   That LP is a fractional knapsack, decided exactly by sorting ([`relaxation_feasible`]).
//! - *Maximisation.* Nested bisection on supergradient signs: the inner search over λ_r for fixed
//!   λ_c, the outer over λ_c on φ(λ_c) = max_{λ_r} D(λ_c, λ_r), which is concave. The outer
//!   supergradient is C_min − R_c at the inner optimum, where R_c mixes the two sides of the inner
//!   bracket in the proportion that makes the inner supergradient I_min − R_r vanish: at the
//!   inner optimum a subcarrier is usually tied between the sides, and only that mix (time sharing
//!   the tied subcarrier) gives a supergradient of φ (Danskin). Taking either side alone can point
//!   the outer search the wrong way and stop it short of the maximum.
//! - *Stopping rule.* Each bisection stops when its bracket is 1e-12 wide relative to its upper
//!   end (or after 200 halvings); the bound is the largest D evaluated, less a rounding allowance.
//!   D is Lipschitz in each multiplier with constant ≤ the targets plus the rates, so the value
//!   is then within about 1e-12 relative of the maximum.
//!
//! A primal allocation is recovered from the dual's splits (each subset then water-filled
//! exactly) and is an upper bound.
use super::subcarriers::{Joint, Problem};
use super::sweep::{Scratch, SortedSide};
use super::waterfill::{ln_1p_mul, meets, relaxed, PowerMethod};
use std::f64::consts::LN_2;

/// How the dual search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DualStatus {
    /// The maximum was bracketed to the stopping rule.
    Optimal,
    /// The LP relaxation is infeasible: the dual is unbounded above, no allocation exists.
    Infeasible,
    /// A multiplier search ran past 1e300 W/bit with the dual still rising (numerically extreme
    /// input); `lower` is a valid bound but not the maximum.
    Ceiling,
    /// The searches used their whole budget of dual-function evaluations ([`MAX_EVALUATIONS`])
    /// before the stopping rule; `lower` is a valid bound but not the maximum.
    IterationLimit,
}

/// The bound and the allocation recovered from it.
#[derive(Debug, Clone, PartialEq)]
pub struct DualBound {
    /// max D found, rounded down by a floating-point error allowance; W. +inf when the targets
    /// are infeasible even in the LP relaxation (the dual is unbounded).
    pub lower: f64,
    /// The multipliers at which `lower` was attained, W/bit.
    pub lambda_c: f64,
    pub lambda_r: f64,
    /// The best feasible allocation among the splits the dual visited; if none is feasible, the
    /// one with the least total shortfall (`allocation.feasible()` is then false).
    pub allocation: Joint,
    /// Total power of `allocation` if feasible, else +inf; W.
    pub upper: f64,
    /// upper − lower, W (NaN when both are infinite).
    pub gap: f64,
    /// Dual-function evaluations.
    pub evaluations: usize,
    /// Distinct splits tried for the recovery.
    pub candidates: usize,
    pub status: DualStatus,
    /// True only for [`DualStatus::Optimal`].
    pub converged: bool,
}

impl DualBound {
    /// A one-line account of `status`.
    pub fn message(&self) -> &'static str {
        match self.status {
            DualStatus::Optimal => "dual maximum bracketed to the stopping rule",
            DualStatus::Infeasible => {
                "targets infeasible even with time sharing (LP relaxation): the dual is unbounded"
            }
            DualStatus::Ceiling => {
                "multiplier search passed 1e300 W/bit with the dual still rising: lower is a bound, not the maximum"
            }
            DualStatus::IterationLimit => {
                "dual-function evaluation budget spent before the stopping rule: lower is a bound, not the maximum"
            }
        }
    }
}

/// log2(1 + P_max g): the most one subcarrier can deliver (no overflow of P_max g).
#[inline]
fn cap(p_max: f64, g: f64) -> f64 {
    ln_1p_mul(p_max, g) / LN_2
}

/// Whether the targets can be met when each subcarrier may be time-shared between the two sides
/// (the LP relaxation of (41) at full power). A fractional knapsack: give communication the
/// subcarriers of the highest cap_c/cap_r first, the last one fractionally, until C_min is met;
/// the sensing side keeps the rest. Feasibility to the rounding tolerance of `meets`.
pub fn relaxation_feasible(p: &Problem<'_>) -> bool {
    let cap_c: Vec<f64> = p.sinr_com.iter().map(|&g| cap(p.p_max, g)).collect();
    let cap_r: Vec<f64> = p.sinr_rad.iter().map(|&g| cap(p.p_max, g)).collect();
    relaxation_feasible_caps(p, &cap_c, &cap_r)
}

/// The keys of [`ratio_order`], ascending = best for communication first: packed integers
/// (rank, index), the rank 0 for no communication capacity, else 1 + the bits of the ratio
/// cap_c / cap_r (≥ 0, +inf for no sensing capacity), complemented (descending rank).
fn ratio_keys(cap_c: &[f64], cap_r: &[f64]) -> Vec<u128> {
    cap_c
        .iter()
        .zip(cap_r)
        .enumerate()
        .map(|(i, (&cc, &cr))| {
            let rank = if cc <= 0.0 {
                0
            } else if cr <= 0.0 {
                f64::INFINITY.to_bits() + 1
            } else {
                (cc / cr).to_bits() + 1
            };
            (u128::from(u64::MAX - rank) << 64) | i as u128
        })
        .collect()
}

/// The subcarriers by capacity ratio cap_c / cap_r, best for communication first: no sensing
/// capacity ranks first, no communication capacity last, equal ratios in index order. Sorted
/// as packed integers (ratio bits, index): for non-negative floats the bit patterns are ordered
/// like the values. The repair's orders ([`Repairer`], sorted on first use).
fn ratio_order(cap_c: &[f64], cap_r: &[f64]) -> Vec<usize> {
    let mut keys = ratio_keys(cap_c, cap_r);
    keys.sort_unstable();
    keys.into_iter().map(|k| k as u64 as usize).collect()
}

/// One step of the greedy of [`relaxation_feasible`]: subcarrier (cc, cr) gives communication
/// what it still needs, the whole of cc or the fraction need / cc (then C_min is met exactly:
/// the fraction exists, whatever rounding does to fraction × cc, which for a target near the
/// smallest normal float is subnormal and off by far more than `meets` allows; long fuzz run,
/// session 7), and sensing loses the same share of cr. False when the walk ends.
#[inline]
fn relax_step(got_c: &mut f64, lost_r: &mut f64, cc: f64, cr: f64, c_min: f64) -> bool {
    if meets(*got_c, c_min) || cc <= 0.0 {
        return false;
    }
    let take = ((c_min - *got_c) / cc).min(1.0);
    *lost_r += take * cr;
    if take < 1.0 {
        *got_c = c_min;
        return false;
    }
    *got_c += cc;
    true
}

/// [`relaxation_feasible`] from the capacities of both sides. The greedy walks the subcarriers
/// in [`ratio_order`] until C_min is met, which is usually a small prefix: the keys are
/// partitioned so that the smallest m come first (O(N) selection), only those are sorted and
/// walked, and m grows 4× while the walk runs past them. The walk visits the same subcarriers in
/// the same order as over the fully sorted list, so the sums and the verdict are the same bit
/// for bit (docs/model.md §6.7), without sorting the rest.
fn relaxation_feasible_caps(p: &Problem<'_>, cap_c: &[f64], cap_r: &[f64]) -> bool {
    let total_r: f64 = cap_r.iter().sum();
    let mut keys = ratio_keys(cap_c, cap_r);
    let n = keys.len();
    let (mut got_c, mut lost_r) = (0.0f64, 0.0f64);
    let (mut done, mut m) = (0usize, (n / 16).clamp(256.min(n), n));
    'walk: loop {
        if m < n {
            keys[done..].select_nth_unstable(m - done);
        }
        keys[done..m].sort_unstable();
        for &k in &keys[done..m] {
            let i = k as u64 as usize;
            if !relax_step(&mut got_c, &mut lost_r, cap_c[i], cap_r[i], p.c_min) {
                break 'walk;
            }
        }
        if m == n {
            break;
        }
        done = m;
        m = m.saturating_mul(4).min(n);
    }
    meets(got_c, p.c_min) && meets(total_r - lost_r, p.i_min)
}

/// v(λ, g) and the rate of its minimiser (the plain form; the search uses [`Side::option`]).
#[cfg(test)]
#[inline]
fn option(lambda: f64, g: f64, p_max: f64) -> (f64, f64) {
    if g <= 0.0 || lambda <= 0.0 {
        return (0.0, 0.0);
    }
    let p = (lambda / LN_2 - 1.0 / g).clamp(0.0, p_max);
    let r = (p * g).ln_1p() / LN_2;
    (p - lambda * r, r)
}

/// One side's per-subcarrier constants: v(λ, g) and its rate without a logarithm per
/// subcarrier. With P = λ/ln 2 − 1/g strictly inside (0, P_max), 1 + P g = λ g / ln 2, so the
/// rate is log2 λ + log2(g / ln 2); capped it is log2(1 + P_max g); off it is 0.
struct Side {
    inv_g: Vec<f64>,
    log_g: Vec<f64>,
    cap: Vec<f64>,
    p_max: f64,
}

impl Side {
    fn new(g: &[f64], p_max: f64) -> Self {
        Side {
            inv_g: g
                .iter()
                .map(|&g| if g > 0.0 { 1.0 / g } else { f64::INFINITY })
                .collect(),
            // log2(g / ln 2), also when g / ln 2 overflows.
            log_g: g
                .iter()
                .map(|&g| {
                    let q = g / LN_2;
                    if q.is_finite() {
                        q.log2()
                    } else {
                        g.log2() - LN_2.log2()
                    }
                })
                .collect(),
            cap: g.iter().map(|&g| cap(p_max, g)).collect(),
            p_max,
        }
    }

    /// (v(λ, g_n), rate of the minimiser, rounding scale), `log2_l` = log2 λ. The rate
    /// log2 λ + log2(g / ln 2) of a subcarrier strictly inside (0, P_max) is a sum of two
    /// logarithms that may nearly cancel (each up to ±1075), so its absolute error is about
    /// ε (|log2 λ| + |log2(g / ln 2)|): the third value, λ times that sum, joins the scale of
    /// the rounding allowance (0 off and capped, whose rates are accurate to a relative ε).
    #[inline]
    fn option(&self, n: usize, lambda: f64, log2_l: f64) -> (f64, f64, f64) {
        if lambda <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let x = lambda / LN_2 - self.inv_g[n];
        if x <= 0.0 {
            (0.0, 0.0, 0.0)
        } else if x >= self.p_max {
            let r = self.cap[n];
            (self.p_max - lambda * r, r, 0.0)
        } else {
            let r = (log2_l + self.log_g[n]).max(0.0);
            (
                x - lambda * r,
                r,
                lambda * (log2_l.abs() + self.log_g[n].abs()),
            )
        }
    }
}

/// The rates of the dual's choice at one point.
#[derive(Debug, Clone, Copy)]
struct Eval {
    rate_c: f64,
    rate_r: f64,
}

/// One end of a bisection bracket: the multiplier and the rates there.
#[derive(Debug, Clone, Copy)]
struct End {
    lambda: f64,
    at: Eval,
}

/// One end of the outer bracket: λ_c, the communication rate of the Danskin mix there, and the
/// inner bracket (λ_r ends) that the inner search at this λ_c ended with.
#[derive(Debug, Clone, Copy)]
struct OuterEnd {
    lambda: f64,
    rate_c: f64,
    r_lo: f64,
    r_hi: f64,
}

/// A term's regime at λ (as [`Side::option`] decides it): off (P = 0), inside (0, P_max), capped.
const OFF: u8 = 0;
const INSIDE: u8 = 1;
const CAPPED: u8 = 2;
/// A subcarrier's state in the inner search: on communication (its term fixed by λ_c), or on
/// sensing in one of the regimes above.
const ON_COM: u8 = 3;

impl Side {
    #[inline]
    fn regime(&self, n: usize, lambda: f64) -> u8 {
        if lambda <= 0.0 {
            return OFF;
        }
        let x = lambda / LN_2 - self.inv_g[n];
        if x <= 0.0 {
            OFF
        } else if x >= self.p_max {
            CAPPED
        } else {
            INSIDE
        }
    }
}

/// The summed terms and rates of subcarriers whose side and regime are fixed on a bracket, as a
/// function of that side's multiplier λ (docs/model.md §6.7): the k inside terms give
/// k λ/ln 2 − Σ 1/g − λ (k log2 λ + Σ log2(g/ln 2)), the m capped ones m P_max − λ Σ cap.
#[derive(Debug, Clone, Copy, Default)]
struct Agg {
    k: f64,
    inv_g: f64,
    log_g: f64,
    m: f64,
    cap: f64,
}

impl Agg {
    fn add(&mut self, s: &Side, n: usize, regime: u8) {
        match regime {
            INSIDE => {
                self.k += 1.0;
                self.inv_g += s.inv_g[n];
                self.log_g += s.log_g[n];
            }
            CAPPED => {
                self.m += 1.0;
                self.cap += s.cap[n];
            }
            _ => {}
        }
    }

    fn value(&self, lambda: f64, log2_l: f64, p_max: f64) -> f64 {
        let mut v = 0.0;
        if self.m > 0.0 {
            v += self.m * p_max - lambda * self.cap;
        }
        if self.k > 0.0 {
            v += self.k * (lambda / LN_2) - self.inv_g - lambda * (self.k * log2_l + self.log_g);
        }
        v
    }

    fn rate(&self, log2_l: f64) -> f64 {
        let mut r = self.cap;
        if self.k > 0.0 {
            r += self.k * log2_l + self.log_g;
        }
        r
    }
}

/// The subcarriers still undecided on the outer box [c0, c1] × [r0, r1] (`act`) and the
/// aggregates of the decided ones (fixed on communication, `com`, or on sensing, `rad`).
#[derive(Debug, Clone)]
struct Boxed {
    act: Vec<u32>,
    com: Agg,
    rad: Agg,
    lim: Option<(f64, f64, f64, f64)>,
}

impl Boxed {
    fn full(n: usize) -> Self {
        Boxed {
            act: (0..n as u32).collect(),
            com: Agg::default(),
            rad: Agg::default(),
            lim: None,
        }
    }
}

/// The inner search's working set at one λ_c: the undecided subcarriers with their states at
/// the two bracket ends (`lo`, `hi`) and at the last evaluation (`at`), the constant
/// communication part (`cv`, `cr`) and the sensing aggregate of the decided ones.
#[derive(Debug, Default)]
struct Work {
    act: Vec<u32>,
    lo: Vec<u8>,
    hi: Vec<u8>,
    at: Vec<u8>,
    cv: f64,
    cr: f64,
    rad: Agg,
    /// R_c with every subcarrier on communication (the rates at λ_r = 0).
    rate_c_all: f64,
}

/// How the inner search starts: from a warm guess (the whole search of docs/model.md §6.7), or
/// from a bracket known to hold the inner maximum (inside the outer box).
#[derive(Debug, Clone, Copy)]
enum Start {
    Warm(f64),
    Bracket(f64, f64),
}

struct Dual<'a> {
    p: &'a Problem<'a>,
    com: Side,
    rad: Side,
    /// The communication term and rate per subcarrier at the current λ_c (undecided ones only).
    vc: Vec<f64>,
    rc: Vec<f64>,
    evaluations: usize,
    /// (D, the scale of its terms, λ_c, λ_r, D of the relaxed targets) at the best D of the
    /// full evaluations ([`Dual::eval`]).
    best: (f64, f64, f64, f64, f64),
    /// (D, λ_c, λ_r) at the best D of the searches' evaluations.
    top: (f64, f64, f64),
    visited: Vec<(f64, f64)>,
    ceiling: bool,
    /// The evaluation budget ran out (every search then returns its current bracket).
    exhausted: bool,
    /// The targets as `meets` applies them, R (1 − 1e-13): the dual of that problem bounds every
    /// allocation this crate calls feasible, so the reported bound is its value at the best
    /// multipliers of the search (which runs on the targets as given; docs/model.md §6.7).
    c_min_relaxed: f64,
    i_min_relaxed: f64,
    boxed: Boxed,
    warm: f64,
}

/// The most dual-function evaluations one bound spends. Each one-multiplier search is finite on
/// its own (≤ 504 expansions from 1e-3 to 1e300, ≤ 1002 shrinks from 4e300 to 1e-300, ≤ 200
/// halvings), but the outer search runs an inner one per step; the budget caps the product.
pub const MAX_EVALUATIONS: usize = 200_000;

/// Past this a multiplier search gives up (the dual is then treated as not maximised).
const CEILING: f64 = 1e300;

/// Up to this many subcarriers the recovery tries the split at every multiplier pair the outer
/// search visited and at 36 nudged pairs; beyond it, at the best and the final pair only.
const RECOVERY_FULL_N: usize = 4096;

/// A bisection stops when its bracket is this narrow relative to its upper end.
const BRACKET: f64 = 1e-12;

impl<'a> Dual<'a> {
    fn new(p: &'a Problem<'a>) -> Self {
        Dual {
            p,
            com: Side::new(p.sinr_com, p.p_max),
            rad: Side::new(p.sinr_rad, p.p_max),
            vc: vec![0.0; p.len()],
            rc: vec![0.0; p.len()],
            evaluations: 0,
            best: (f64::NEG_INFINITY, 0.0, 0.0, 0.0, f64::NEG_INFINITY),
            top: (f64::NEG_INFINITY, 0.0, 0.0),
            visited: Vec::new(),
            ceiling: false,
            exhausted: false,
            c_min_relaxed: relaxed(p.c_min),
            i_min_relaxed: relaxed(p.i_min),
            boxed: Boxed::full(p.len()),
            warm: 1.0,
        }
    }

    /// Whether the evaluation budget is spent (and records it).
    fn spent(&mut self) -> bool {
        if self.evaluations >= MAX_EVALUATIONS {
            self.exhausted = true;
        }
        self.exhausted
    }

    /// The next halving point of a bracket [lo, hi], or None when the bracket is done: no float
    /// strictly inside, [`BRACKET`] narrow, or the evaluation budget spent (both searches).
    fn midpoint(&mut self, lo: f64, hi: f64) -> Option<f64> {
        let m = 0.5 * (lo + hi);
        if m <= lo || m >= hi || hi - lo <= BRACKET * hi || self.spent() {
            return None;
        }
        Some(m)
    }

    /// Subcarrier n on communication at (λ_c, λ_r): the smaller Lagrangian term, ties to the
    /// larger weighted gain.
    #[inline]
    fn to_com(&self, n: usize, vc: f64, vr: f64, lc: f64, lr: f64) -> bool {
        vc < vr || (vc == vr && lc * self.p.sinr_com[n] >= lr * self.p.sinr_rad[n])
    }

    fn split(&self, lc: f64, lr: f64) -> Vec<bool> {
        let (c2, r2) = (lc.log2(), lr.log2());
        (0..self.p.len())
            .map(|n| {
                let (vc, _, _) = self.com.option(n, lc, c2);
                let (vr, _, _) = self.rad.option(n, lr, r2);
                self.to_com(n, vc, vr, lc, lr)
            })
            .collect()
    }

    /// D at (λ_c, λ_r) summed over every subcarrier, with the scale of its rounding: the value
    /// the bound reports. Updates `best`.
    fn eval(&mut self, lc: f64, lr: f64) -> Eval {
        self.evaluations += 1;
        let base = lc * self.p.c_min + lr * self.p.i_min;
        let mut terms = 0.0;
        let (mut value, mut scale) = (base, base);
        let (mut rate_c, mut rate_r) = (0.0, 0.0);
        let (c2, r2) = (lc.log2(), lr.log2());
        for n in 0..self.p.len() {
            let (vc, rc, ec) = self.com.option(n, lc, c2);
            let (vr, rr, er) = self.rad.option(n, lr, r2);
            let (sc, sr) = (vc.abs() + lc * rc + ec, vr.abs() + lr * rr + er);
            let com = self.to_com(n, vc, vr, lc, lr);
            if com {
                value += vc;
                terms += vc;
                scale += sc;
                rate_c += rc;
            } else {
                value += vr;
                terms += vr;
                scale += sr;
                rate_r += rr;
            }
            // Two options within rounding of each other: the computed min may be the wrong one,
            // off by the other's error too, so its scale joins (docs/model.md §6.7).
            if (vc - vr).abs() <= 16.0 * f64::EPSILON * (sc + sr) {
                scale += if com { sr } else { sc };
            }
        }
        // A value that overflowed bounds nothing.
        if value.is_finite() && scale.is_finite() && value > self.best.0 {
            let relaxed = lc * self.c_min_relaxed + lr * self.i_min_relaxed + terms;
            self.best = (value, scale, lc, lr, relaxed);
        }
        Eval { rate_c, rate_r }
    }

    /// Loads the working set for an inner search at λ_c: the box's undecided subcarriers with
    /// their communication terms, and the box's aggregates.
    fn load(&mut self, lc: f64, w: &mut Work) {
        let l2 = lc.log2();
        w.act.clear();
        w.act.extend_from_slice(&self.boxed.act);
        for &n in &w.act {
            let n = n as usize;
            let (v, r, _) = self.com.option(n, lc, l2);
            self.vc[n] = v;
            self.rc[n] = r;
        }
        w.cv = self.boxed.com.value(lc, l2, self.p.p_max);
        w.cr = self.boxed.com.rate(l2);
        w.rate_c_all = w.cr + w.act.iter().map(|&n| self.rc[n as usize]).sum::<f64>();
        w.rad = self.boxed.rad;
        let k = w.act.len();
        for v in [&mut w.lo, &mut w.hi, &mut w.at] {
            v.clear();
            v.resize(k, OFF);
        }
    }

    /// D and the rates at (λ_c, λ_r) on the working set (undecided subcarriers one by one, the
    /// decided ones through their aggregates); records each undecided state in `w.at`.
    fn eval_on(&mut self, lc: f64, lr: f64, w: &mut Work) -> Eval {
        self.evaluations += 1;
        let l2 = lr.log2();
        let mut value =
            lc * self.p.c_min + lr * self.p.i_min + w.cv + w.rad.value(lr, l2, self.p.p_max);
        let (mut rate_c, mut rate_r) = (w.cr, w.rad.rate(l2));
        for (j, &n) in w.act.iter().enumerate() {
            let n = n as usize;
            let (vr, rr, _) = self.rad.option(n, lr, l2);
            let vc = self.vc[n];
            if self.to_com(n, vc, vr, lc, lr) {
                value += vc;
                rate_c += self.rc[n];
                w.at[j] = ON_COM;
            } else {
                value += vr;
                rate_r += rr;
                w.at[j] = self.rad.regime(n, lr);
            }
        }
        if value.is_finite() && value > self.top.0 {
            self.top = (value, lc, lr);
        }
        Eval { rate_c, rate_r }
    }

    /// The last evaluation becomes the lower (`to_lo`) or upper end of the inner bracket; every
    /// undecided subcarrier in the same state at both ends is in that state on the whole
    /// bracket (its side and regime change monotonically in λ_r) and joins the aggregates.
    fn settle(&mut self, w: &mut Work, to_lo: bool) {
        let mut k = 0;
        for j in 0..w.act.len() {
            let s = w.at[j];
            if to_lo {
                w.lo[j] = s;
            } else {
                w.hi[j] = s;
            }
            let n = w.act[j] as usize;
            if w.lo[j] == w.hi[j] {
                if s == ON_COM {
                    w.cv += self.vc[n];
                    w.cr += self.rc[n];
                } else {
                    w.rad.add(&self.rad, n, s);
                }
            } else {
                w.act[k] = w.act[j];
                w.lo[k] = w.lo[j];
                w.hi[k] = w.hi[j];
                k += 1;
            }
        }
        w.act.truncate(k);
        w.lo.truncate(k);
        w.hi.truncate(k);
        w.at.truncate(k);
    }

    /// The inner search over λ_r at fixed λ_c on the loaded working set: bisection on the sign
    /// of I_min − R_r (non-increasing in λ_r). Returns the bracket (lo, hi) with
    /// s(lo) > 0 ≥ s(hi) (lo = hi = 0 when s(0) ≤ 0), or None when a `Start::Bracket` does not
    /// hold the sign change.
    fn inner_on(&mut self, lc: f64, w: &mut Work, start: Start) -> Option<(End, End)> {
        let i_min = self.p.i_min;
        let s = |e: Eval| i_min - e.rate_r;
        let (mut lo, mut hi);
        match start {
            Start::Bracket(r0, r1) => {
                if r1 <= 0.0 {
                    let z = End {
                        lambda: 0.0,
                        at: self.eval_on(lc, 0.0, w),
                    };
                    return (s(z.at) <= 0.0).then_some((z, z));
                }
                if r0 >= r1 {
                    return None;
                }
                lo = End {
                    lambda: r0,
                    at: self.eval_on(lc, r0, w),
                };
                w.lo.copy_from_slice(&w.at);
                hi = End {
                    lambda: r1,
                    at: self.eval_on(lc, r1, w),
                };
                w.hi.copy_from_slice(&w.at);
                if !(s(lo.at) > 0.0 && s(hi.at) <= 0.0) {
                    return None;
                }
            }
            Start::Warm(start) => {
                // At λ_r = 0 every sensing term is 0 and every subcarrier on communication
                // (v_c ≤ 0, ties to communication): R_r = 0, so s(0) = I_min, and D there is
                // below D a little above 0 when I_min > 0 (nothing to evaluate).
                let zero = if i_min > 0.0 {
                    w.at.fill(ON_COM);
                    End {
                        lambda: 0.0,
                        at: Eval {
                            rate_c: w.rate_c_all,
                            rate_r: 0.0,
                        },
                    }
                } else {
                    End {
                        lambda: 0.0,
                        at: self.eval_on(lc, 0.0, w),
                    }
                };
                if s(zero.at) <= 0.0 {
                    return Some((zero, zero));
                }
                w.lo.copy_from_slice(&w.at);
                lo = zero;
                hi = End {
                    lambda: start.max(1e-3),
                    at: zero.at,
                };
                hi.at = self.eval_on(lc, hi.lambda, w);
                w.hi.copy_from_slice(&w.at);
                // Expand upwards (4× per step) while the supergradient is positive: at most 504
                // steps from 1e-3 past 1e300.
                while s(hi.at) > 0.0 {
                    lo = hi;
                    w.lo.copy_from_slice(&w.hi);
                    if hi.lambda > CEILING {
                        self.ceiling = true;
                        return Some((lo, hi));
                    }
                    if self.spent() {
                        return Some((lo, hi));
                    }
                    hi.lambda *= 4.0;
                    hi.at = self.eval_on(lc, hi.lambda, w);
                    w.hi.copy_from_slice(&w.at);
                }
                // Shrink downwards until the lower end has a positive supergradient (or reaches
                // 0): at most 1002 steps from 4e300 to 1e-300.
                while lo.lambda == 0.0 && hi.lambda > 1e-300 && !self.spent() {
                    let m = 0.25 * hi.lambda;
                    let e = End {
                        lambda: m,
                        at: self.eval_on(lc, m, w),
                    };
                    if s(e.at) > 0.0 {
                        lo = e;
                        w.lo.copy_from_slice(&w.at);
                    } else {
                        hi = e;
                        w.hi.copy_from_slice(&w.at);
                    }
                }
            }
        }
        // Halving, each step deciding the subcarriers whose state is the same at both ends.
        self.settle_both(w);
        for _ in 0..200 {
            let Some(m) = self.midpoint(lo.lambda, hi.lambda) else {
                break;
            };
            let e = End {
                lambda: m,
                at: self.eval_on(lc, m, w),
            };
            let up = s(e.at) > 0.0;
            if up {
                lo = e;
            } else {
                hi = e;
            }
            self.settle(w, up);
        }
        Some((lo, hi))
    }

    /// Decides the subcarriers in the same state at both ends of a fresh bracket.
    fn settle_both(&mut self, w: &mut Work) {
        w.at.copy_from_slice(&w.lo);
        self.settle(w, true);
    }

    /// Narrows the outer box to [c0, c1] × [r0, r1]: an undecided subcarrier whose regimes are
    /// the same at both ends of each range and whose side is the same at the two corners that
    /// favour each side most is on that side, in that regime, on the whole box (v is
    /// non-increasing in its multiplier), and joins the box's aggregates. A box that is not
    /// inside the current one starts again from every subcarrier.
    fn narrow(&mut self, c0: f64, c1: f64, r0: f64, r1: f64) {
        if !(c0 <= c1 && r0 <= r1) {
            self.boxed = Boxed::full(self.p.len());
            return;
        }
        if let Some((a0, a1, b0, b1)) = self.boxed.lim {
            if !(a0 <= c0 && c1 <= a1 && b0 <= r0 && r1 <= b1) {
                self.boxed = Boxed::full(self.p.len());
            }
        }
        let (c02, c12, r02, r12) = (c0.log2(), c1.log2(), r0.log2(), r1.log2());
        let mut b = std::mem::replace(&mut self.boxed, Boxed::full(0));
        b.act.retain(|&n| {
            let n = n as usize;
            let rc = self.com.regime(n, c0);
            if rc != self.com.regime(n, c1) {
                return true;
            }
            let rr = self.rad.regime(n, r0);
            if rr != self.rad.regime(n, r1) {
                return true;
            }
            let (vc0, _, _) = self.com.option(n, c0, c02);
            let (vr1, _, _) = self.rad.option(n, r1, r12);
            if self.to_com(n, vc0, vr1, c0, r1) {
                b.com.add(&self.com, n, rc);
                return false;
            }
            let (vc1, _, _) = self.com.option(n, c1, c12);
            let (vr0, _, _) = self.rad.option(n, r0, r02);
            if !self.to_com(n, vc1, vr0, c1, r0) {
                b.rad.add(&self.rad, n, rr);
                return false;
            }
            true
        });
        b.lim = Some((c0, c1, r0, r1));
        self.boxed = b;
    }

    /// One outer evaluation at λ_c: the inner search (inside the box when `in_box`, else from the
    /// warm start on every subcarrier), and the communication rate of the mix of the inner
    /// bracket's two ends that meets I_min exactly (the Danskin supergradient of φ).
    fn outer_at(&mut self, lc: f64, in_box: bool) -> OuterEnd {
        let mut w = Work::default();
        let mut got = None;
        if in_box {
            if let Some((_, _, r0, r1)) = self.boxed.lim {
                self.load(lc, &mut w);
                got = self.inner_on(lc, &mut w, Start::Bracket(r0, r1));
            }
        }
        let (lo, hi) = match got {
            Some(b) => b,
            None => {
                // Outside a box (or the box's bracket missed the sign change, to rounding):
                // the whole search on every subcarrier.
                self.boxed = Boxed::full(self.p.len());
                self.load(lc, &mut w);
                let warm = self.warm;
                self.inner_on(lc, &mut w, Start::Warm(warm))
                    .expect("a warm start always brackets")
            }
        };
        let i_min = self.p.i_min;
        let (lr, rate_c) = if hi.lambda == 0.0 {
            (0.0, lo.at.rate_c)
        } else {
            let (rl, rh) = (lo.at.rate_r, hi.at.rate_r);
            let w = if rh > rl {
                ((rh - i_min) / (rh - rl)).clamp(0.0, 1.0)
            } else {
                0.5
            };
            (
                0.5 * (lo.lambda + hi.lambda),
                w * lo.at.rate_c + (1.0 - w) * hi.at.rate_c,
            )
        };
        self.warm = if lr > 0.0 { lr } else { 1.0 };
        self.visited.push((lc, lr));
        OuterEnd {
            lambda: lc,
            rate_c,
            r_lo: lo.lambda,
            r_hi: hi.lambda,
        }
    }

    /// The outer search over λ_c on φ(λ_c) = max_{λ_r} D (concave), bisection on the sign of
    /// C_min − R_c with the same expansion, shrink and halving rules as the inner search; each
    /// halving step runs its inner search inside the box spanned by the bracket's ends.
    /// Returns λ_c* (the bracket's midpoint) and λ_r* there.
    fn outer(&mut self) -> (f64, f64) {
        let c_min = self.p.c_min;
        let s = |e: &OuterEnd| c_min - e.rate_c;
        // At λ_c = 0 every communication term is 0 with rate 0, so s(0) = C_min: with C_min > 0
        // the search goes up from 0 (D there is below D a little above 0), and λ_r = 0 is a
        // valid lower end of every inner bracket (s = I_min ≥ 0 there).
        let zero = if c_min > 0.0 {
            OuterEnd {
                lambda: 0.0,
                rate_c: 0.0,
                r_lo: 0.0,
                r_hi: 0.0,
            }
        } else {
            self.outer_at(0.0, false)
        };
        if s(&zero) <= 0.0 {
            return (0.0, self.visited.last().map_or(0.0, |v| v.1));
        }
        let mut lo = zero;
        let mut hi = self.outer_at(1.0, false);
        let mut done = false;
        while s(&hi) > 0.0 {
            lo = hi;
            if hi.lambda > CEILING {
                self.ceiling = true;
                done = true;
                break;
            }
            if self.spent() {
                done = true;
                break;
            }
            hi = self.outer_at(4.0 * hi.lambda, false);
        }
        while !done && lo.lambda == 0.0 && hi.lambda > 1e-300 && !self.spent() {
            // The box [0, hi] × [0, r_hi] decides nothing (every regime starts off at 0): its
            // limits only bound the inner searches.
            self.boxed = Boxed::full(self.p.len());
            self.boxed.lim = Some((0.0, hi.lambda, 0.0, hi.r_hi));
            let e = self.outer_at(0.25 * hi.lambda, true);
            if s(&e) > 0.0 {
                lo = e;
            } else {
                hi = e;
            }
        }
        for _ in 0..if done { 0 } else { 200 } {
            let Some(m) = self.midpoint(lo.lambda, hi.lambda) else {
                break;
            };
            // λ_r*(λ_c) is non-decreasing (a larger λ_c only moves subcarriers to
            // communication), so the inner maximum at m lies in [lo.r_lo, hi.r_hi].
            self.narrow(lo.lambda, hi.lambda, lo.r_lo, hi.r_hi);
            let e = self.outer_at(m, true);
            if s(&e) > 0.0 {
                lo = e;
            } else {
                hi = e;
            }
        }
        let lc = 0.5 * (lo.lambda + hi.lambda);
        if !done {
            self.narrow(lo.lambda, hi.lambda, lo.r_lo, hi.r_hi);
        }
        let e = self.outer_at(lc, !done);
        (lc, 0.5 * (e.r_lo + e.r_hi))
    }
}

/// The capacities log2(1 + P_max g) of both sides and, for each direction of a repair, the
/// subcarriers in the order [`Repairer::repair`] moves them: best capacity ratio gain / loss
/// first, by a key (a comparator on cross products is not a total order once products underflow
/// to 0): no loss ranks first, no gain last, ties by index. Sorted once per bound.
struct Repairer<'c> {
    cap_c: &'c [f64],
    cap_r: &'c [f64],
    /// The order for moving sensing subcarriers to communication (gain cap_c, loss cap_r), the
    /// [`ratio_order`], and the order for moving them back; each sorted on first use.
    to_com: std::cell::OnceCell<Vec<usize>>,
    to_rad: std::cell::OnceCell<Vec<usize>>,
}

impl<'c> Repairer<'c> {
    fn new(cap_c: &'c [f64], cap_r: &'c [f64]) -> Self {
        Repairer {
            cap_c,
            cap_r,
            to_com: std::cell::OnceCell::new(),
            to_rad: std::cell::OnceCell::new(),
        }
    }

    /// The order towards communication (`to_com`) or towards sensing.
    fn order(&self, to_com: bool) -> &[usize] {
        if to_com {
            self.to_com
                .get_or_init(|| ratio_order(self.cap_c, self.cap_r))
        } else {
            self.to_rad
                .get_or_init(|| ratio_order(self.cap_r, self.cap_c))
        }
    }

    /// Makes a split feasible if one side is short and the other has capacity to spare: moves
    /// subcarriers from the spare side to the short one, best capacity ratio first, while the
    /// spare side keeps its target (a subset is feasible iff Σ log2(1 + P_max g) ≥ its target).
    /// Returns None if the split is already feasible or cannot be repaired this way.
    fn repair(&self, p: &Problem<'_>, gamma: &[bool]) -> Option<Vec<bool>> {
        let (mut cc, mut cr) = (0.0, 0.0);
        for (i, &c) in gamma.iter().enumerate() {
            if c {
                cc += self.cap_c[i];
            } else {
                cr += self.cap_r[i];
            }
        }
        let (ok_c, ok_r) = (meets(cc, p.c_min), meets(cr, p.i_min));
        if ok_c == ok_r {
            return None;
        }
        // `to_com`: the communication side is short and takes subcarriers from sensing.
        let to_com = !ok_c;
        let (mut short, mut spare) = if to_com { (cc, cr) } else { (cr, cc) };
        let (need, keep, order, gain, loss) = if to_com {
            (p.c_min, p.i_min, self.order(true), self.cap_c, self.cap_r)
        } else {
            (p.i_min, p.c_min, self.order(false), self.cap_r, self.cap_c)
        };
        let mut out = gamma.to_vec();
        for &i in order {
            if gamma[i] == to_com {
                continue;
            }
            let (gain, loss) = (gain[i], loss[i]);
            if gain > 0.0 && meets(spare - loss, keep) {
                out[i] = to_com;
                short += gain;
                spare -= loss;
                if meets(short, need) {
                    return Some(out);
                }
            }
        }
        None
    }
}

/// [`Repairer::repair`] on one split (tests).
#[cfg(test)]
fn repair(p: &Problem<'_>, gamma: &[bool]) -> Option<Vec<bool>> {
    let cap_c: Vec<f64> = p.sinr_com.iter().map(|&g| cap(p.p_max, g)).collect();
    let cap_r: Vec<f64> = p.sinr_rad.iter().map(|&g| cap(p.p_max, g)).collect();
    Repairer::new(&cap_c, &cap_r).repair(p, gamma)
}

/// How good a candidate split is, as the recovery ranks them: feasible before infeasible, then
/// the least total power (feasible) or the least total shortfall (infeasible).
#[derive(Debug, Clone, Copy)]
struct Rank {
    feasible: bool,
    total: f64,
    shortfall: f64,
}

impl Rank {
    fn better(&self, than: &Rank) -> bool {
        match (self.feasible, than.feasible) {
            (true, false) => true,
            (true, true) => self.total < than.total,
            (false, false) => self.shortfall < than.shortfall,
            (false, true) => false,
        }
    }

    fn of(j: &Joint) -> Rank {
        Rank {
            feasible: j.feasible(),
            total: j.total(),
            shortfall: j.shortfall(),
        }
    }
}

/// The best candidate split, water-filled exactly: every candidate is ranked by the fast
/// per-split solve of the sweep (each side sorted by gain once, O(N) per split), and the best is
/// re-solved by the full path of docs/model.md §6.3, whose verdict is final; should it rank the
/// split lower, the next best is re-solved too (at most one full solve per candidate).
fn best_split(p: &Problem<'_>, splits: &[Vec<bool>]) -> Joint {
    if splits.len() <= 3 {
        // A few full solves cost less than sorting both sides for the fast one.
        let mut best: Option<Joint> = None;
        for s in splits {
            let j = p.allocate(s, PowerMethod::WATERFILL);
            if best
                .as_ref()
                .is_none_or(|b| Rank::of(&j).better(&Rank::of(b)))
            {
                best = Some(j);
            }
        }
        return best.expect("at least one candidate split");
    }
    let com = SortedSide::new(p.sinr_com, p.p_max);
    let rad = SortedSide::new(p.sinr_rad, p.p_max);
    let mut scratch = Scratch::default();
    let mut ranks: Vec<Rank> = splits
        .iter()
        .map(|s| {
            let (pc, okc, shc) = com.solve(s, true, p.c_min, p.p_max, &mut scratch);
            let (pr, okr, shr) = rad.solve(s, false, p.i_min, p.p_max, &mut scratch);
            Rank {
                feasible: okc && okr,
                total: pc + pr,
                shortfall: shc + shr,
            }
        })
        .collect();
    let mut full: Vec<Option<Joint>> = vec![None; splits.len()];
    loop {
        // The first best in the splits' order, as a scan that replaces only on strictly better.
        let mut i = 0;
        for k in 1..ranks.len() {
            if ranks[k].better(&ranks[i]) {
                i = k;
            }
        }
        if let Some(j) = full[i].take() {
            return j;
        }
        let j = p.allocate(&splits[i], PowerMethod::WATERFILL);
        ranks[i] = Rank::of(&j);
        full[i] = Some(j);
    }
}

/// The recovery (docs/model.md §6.7): the splits at `points`, each also repaired when one side
/// is short, the best of them water-filled exactly; and the number of distinct candidates.
fn recover(p: &Problem<'_>, d: &Dual<'_>, points: &[(f64, f64)]) -> (Joint, usize) {
    let mut splits: Vec<Vec<bool>> = points.iter().map(|&(a, b)| d.split(a, b)).collect();
    splits.sort();
    splits.dedup();
    // The dual's split can miss a target by a fraction of a bit (the dual function jumps where
    // a subcarrier switches sides); a repaired copy of each such split joins the candidates.
    let fixer = Repairer::new(&d.com.cap, &d.rad.cap);
    let repaired: Vec<Vec<bool>> = splits.iter().filter_map(|s| fixer.repair(p, s)).collect();
    splits.extend(repaired);
    splits.sort();
    splits.dedup();
    (best_split(p, &splits), splits.len())
}

/// The dual bound and a recovered allocation (docs/model.md §6.7).
pub fn dual_bound(p: &Problem<'_>) -> DualBound {
    let mut d = Dual::new(p);
    let n = p.len();
    let feasible = relaxation_feasible_caps(p, &d.com.cap, &d.rad.cap);
    let (mut lc_star, mut lr_star) = (0.0, 0.0);
    if feasible {
        (lc_star, lr_star) = d.outer();
        // The reported value: D summed over every subcarrier at the best multipliers found.
        let (_, blc, blr) = d.top;
        if d.top.0.is_finite() {
            d.eval(blc, blr);
        }
    } else {
        d.eval(1.0, 1.0);
    }
    let status = if !feasible {
        DualStatus::Infeasible
    } else if d.ceiling {
        DualStatus::Ceiling
    } else if d.exhausted {
        DualStatus::IterationLimit
    } else {
        DualStatus::Optimal
    };
    let (_, scale, blc, blr, relaxed_value) = d.best;
    // The scale bounds the rounding of both sums (the relaxed base is below the strict one).
    // Plus an absolute half-ulp per operation for the subnormal range, where rounding errors
    // are absolute (5e-324) instead of relative (below any normal value's last bit).
    let lower = if feasible {
        relaxed_value
            - 16.0 * (n as f64 + 4.0) * f64::EPSILON * scale
            - 8.0 * (n as f64 + 4.0) * f64::from_bits(1)
    } else {
        f64::INFINITY
    };
    // Recovery: the splits at the visited points and at multipliers nudged around the optimum.
    let mut points = d.visited.clone();
    // Beyond RECOVERY_FULL_N subcarriers each candidate costs a water-filling of N subcarriers
    // and the gap is small: the splits at the optimum only (docs/model.md §6.7).
    let nudges: &[f64] = if n <= RECOVERY_FULL_N {
        &[1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.2]
    } else {
        points.clear();
        points.push((lc_star, lr_star));
        &[]
    };
    points.push((blc, blr));
    for &f in nudges {
        for (a, b) in [
            (1.0 + f, 1.0),
            (1.0 - f, 1.0),
            (1.0, 1.0 + f),
            (1.0, 1.0 - f),
            (1.0 + f, 1.0 + f),
            (1.0 - f, 1.0 - f),
        ] {
            points.push((lc_star * a, lr_star * b));
        }
    }
    if !feasible {
        points.push((1.0, 1.0));
    }
    let (allocation, candidates) = recover(p, &d, &points);
    let upper = if allocation.feasible() {
        allocation.total()
    } else {
        f64::INFINITY
    };
    DualBound {
        lower,
        lambda_c: blc,
        lambda_r: blr,
        upper,
        gap: upper - lower,
        allocation,
        evaluations: d.evaluations,
        candidates,
        status,
        converged: status == DualStatus::Optimal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alloc::subcarriers::Rng;
    use crate::alloc::sweep::sweep;

    #[test]
    fn bound_below_every_method_and_recovery_feasible() {
        let etas: Vec<f64> = (1..=100).map(|i| 0.05 * i as f64).collect();
        for seed in 0..20 {
            let mut rng = Rng::new(seed);
            let c: Vec<f64> = (0..128)
                .map(|_| 10f64.powf(-1.0 + 3.0 * rng.uniform()))
                .collect();
            let r: Vec<f64> = (0..128).map(|_| 0.5 + 9.5 * rng.uniform()).collect();
            let p = Problem::new(&c, &r, 150.0 + seed as f64 * 5.0, 300.0, 50.0).unwrap();
            let b = dual_bound(&p);
            assert!(b.converged);
            assert!(b.allocation.feasible());
            assert!(b.lower <= b.upper);
            let s = sweep(&p, &etas, PowerMethod::WATERFILL).unwrap();
            let t = s.allocation.unwrap().total();
            assert!(b.lower <= t, "{} > {t}", b.lower);
            // Many subcarriers: the gap is small (Yu & Lui).
            assert!(b.gap <= 0.02 * b.upper, "gap {} of {}", b.gap, b.upper);
        }
    }

    #[test]
    fn single_subcarrier_and_zero_targets() {
        let p = Problem::new(&[2.0], &[1.0], 1.0, 0.0, 50.0).unwrap();
        let b = dual_bound(&p);
        assert!(b.allocation.feasible());
        assert!((b.upper - 0.5).abs() < 1e-12);
        assert!(b.lower <= b.upper && b.lower > 0.49);
        let z = dual_bound(&Problem::new(&[2.0, 1.0], &[1.0, 1.0], 0.0, 0.0, 50.0).unwrap());
        assert_eq!(z.upper, 0.0);
        assert!(z.lower <= 0.0 && z.lower > -1e-12);
    }

    #[test]
    fn infeasible_is_reported() {
        let p = Problem::new(&[1.0, 1.0], &[1.0, 1.0], 100.0, 1.0, 1.0).unwrap();
        let b = dual_bound(&p);
        assert!(!b.allocation.feasible());
        assert!(b.upper.is_infinite() && b.lower.is_infinite());
        assert!(!b.converged && b.status == DualStatus::Infeasible);
    }

    /// The relaxation test over the fully sorted order (the implementation before the partial
    /// sort), for comparison.
    fn relaxation_by_full_sort(p: &Problem<'_>, cap_c: &[f64], cap_r: &[f64]) -> (f64, f64) {
        let (mut got_c, mut lost_r) = (0.0f64, 0.0f64);
        for i in ratio_order(cap_c, cap_r) {
            if !relax_step(&mut got_c, &mut lost_r, cap_c[i], cap_r[i], p.c_min) {
                break;
            }
        }
        (got_c, lost_r)
    }

    #[test]
    fn the_partial_sort_decides_the_relaxation_as_the_full_sort() {
        // Targets from a sliver of the capacity to past it, so the walk stops in the first
        // prefix, in a later one, or runs through; ties, zero capacities and sizes around the
        // first prefix (256) included. The verdict must be identical, and at the edge the
        // verdict flips exactly where the full-sort walk's sums say.
        let mut rng = Rng::new(77);
        for case in 0..300u64 {
            let n = [1usize, 5, 255, 256, 257, 1000, 5000, 20_000][case as usize % 8];
            let (mut c, mut r) = crate::testing::sinr_instance(case + 5000, n);
            for i in (0..n).step_by(7) {
                c[i] = c[(i + 1) % n]; // ties of the ratio
                r[i] = r[(i + 1) % n];
            }
            if n > 10 {
                c[3] = 0.0;
                r[4] = 0.0;
            }
            let cap_c: Vec<f64> = c.iter().map(|&g| cap(50.0, g)).collect();
            let cap_r: Vec<f64> = r.iter().map(|&g| cap(50.0, g)).collect();
            let (tc, tr): (f64, f64) = (cap_c.iter().sum(), cap_r.iter().sum());
            let share = rng.uniform();
            let c_min = tc * share * share;
            let i_min = tr * (1.0 - share) * (0.5 + rng.uniform());
            let p = Problem::new(&c, &r, c_min, i_min, 50.0).unwrap();
            let (got_c, lost_r) = relaxation_by_full_sort(&p, &cap_c, &cap_r);
            let want = meets(got_c, c_min) && meets(tr - lost_r, i_min);
            assert_eq!(
                relaxation_feasible_caps(&p, &cap_c, &cap_r),
                want,
                "case {case}"
            );
            // Exactly at the edge of the sensing target the two agree too.
            let edge = Problem::new(&c, &r, c_min, tr - lost_r, 50.0).unwrap();
            assert!(relaxation_feasible_caps(&edge, &cap_c, &cap_r) == meets(got_c, c_min));
        }
    }

    #[test]
    fn a_target_at_the_smallest_normal_float_is_not_declared_infeasible() {
        // Long fuzz run, session 7 (bound_inverted, lower = inf above a feasible upper): with
        // C_min = 2.2e-308 and P_max = 1e300 the greedy's fraction C_min / cap is subnormal and
        // fraction × cap fell short of C_min by more than `meets` allows, so the relaxation
        // walked on and called the instance infeasible. (Instance found by a random search.)
        let c = [
            0.048943900142600125,
            0.0011119230319535918,
            0.04511005492003906,
        ];
        let r = [0.031032411202784452, 11.31954345555579, 6.6716765326245];
        let p = Problem::new(&c, &r, f64::MIN_POSITIVE, 41.51061360026611, 1e300).unwrap();
        assert!(relaxation_feasible(&p));
        let d = dual_bound(&p);
        assert!(d.allocation.feasible());
        assert!(d.lower <= d.upper, "{} > {}", d.lower, d.upper);
        assert_ne!(d.status, DualStatus::Infeasible);
    }

    #[test]
    fn jointly_infeasible_targets_are_unbounded_not_converged() {
        // Each side alone can meet its target on all subcarriers, but not both at once, not even
        // time-sharing: caps are 1 bit per subcarrier per side, 4 subcarriers, targets 3 + 3.
        let g = [1.0 / 50.0; 4];
        let p = Problem::new(&g, &g, 3.0, 3.0, 50.0).unwrap();
        assert!(!relaxation_feasible(&p));
        let b = dual_bound(&p);
        assert_eq!(b.status, DualStatus::Infeasible);
        assert!(!b.converged && b.lower == f64::INFINITY && !b.allocation.feasible());
        // Time sharing meets 2 + 2 (each side takes two subcarriers), and 2.5 + 1.5.
        for (c, i) in [(2.0, 2.0), (2.5, 1.5)] {
            let p = Problem::new(&g, &g, c, i, 50.0).unwrap();
            assert!(relaxation_feasible(&p));
            let b = dual_bound(&p);
            assert!(
                b.converged && b.lower.is_finite(),
                "{c} {i}: {:?}",
                b.status
            );
        }
    }

    #[test]
    fn the_fast_option_is_the_plain_formula() {
        let mut rng = Rng::new(5);
        for _ in 0..20000 {
            let g = if rng.uniform() < 0.05 {
                0.0
            } else {
                10f64.powf(-3.0 + 7.0 * rng.uniform())
            };
            let pm = 10f64.powf(-1.0 + 3.0 * rng.uniform());
            let l = if rng.uniform() < 0.05 {
                0.0
            } else {
                10f64.powf(-4.0 + 8.0 * rng.uniform())
            };
            let side = Side::new(&[g], pm);
            let (v, r, _) = side.option(0, l, l.log2());
            let (v0, r0) = option(l, g, pm);
            assert!(
                (r - r0).abs() <= 1e-13 * (1.0 + r0),
                "g={g} l={l} pm={pm}: {r} vs {r0}"
            );
            assert!(
                (v - v0).abs() <= 1e-12 * (pm + l * r0),
                "g={g} l={l} pm={pm}: {v} vs {v0}"
            );
        }
    }

    #[test]
    fn the_maximum_has_no_better_neighbour() {
        // D is concave: at its maximum no nearby multipliers do better (to rounding).
        for seed in 0..30 {
            let mut rng = Rng::new(seed + 77);
            let n = 16 + (seed as usize * 13) % 120;
            let c: Vec<f64> = (0..n)
                .map(|_| 10f64.powf(1.0 + 3.0 * rng.uniform()))
                .collect();
            let r: Vec<f64> = (0..n).map(|_| 0.5 + 9.5 * rng.uniform()).collect();
            let (cm, im) = (
                10.0 + 2.0 * n as f64 * rng.uniform(),
                3.0 * n as f64 * rng.uniform(),
            );
            let p = Problem::new(&c, &r, cm, im, 50.0).unwrap();
            let b = dual_bound(&p);
            if !b.converged {
                assert!(!relaxation_feasible(&p));
                continue;
            }
            let mut d = Dual::new(&p);
            let top = {
                d.eval(b.lambda_c, b.lambda_r);
                d.best.0
            };
            for f in [1e-7, 1e-5, 1e-3, 1e-1] {
                for (a, bb) in [
                    (1.0 + f, 1.0),
                    (1.0 - f, 1.0),
                    (1.0, 1.0 + f),
                    (1.0, 1.0 - f),
                    (1.0 + f, 1.0 - f),
                    (1.0 - f, 1.0 + f),
                ] {
                    d.best.0 = f64::NEG_INFINITY;
                    d.eval(b.lambda_c * a, b.lambda_r * bb);
                    assert!(
                        d.best.0 <= top + 1e-9 * top.abs(),
                        "seed {seed}: {} > {top}",
                        d.best.0
                    );
                }
            }
        }
    }

    #[test]
    fn extreme_gains_neither_panic_nor_overrun() {
        let specials = [
            0.0,
            5e-324,
            1e-310,
            2.2e-308,
            1e-300,
            1.0,
            1e300,
            1e308,
            f64::MAX,
        ];
        let mut rng = Rng::new(99);
        for _ in 0..300 {
            let n = 1 + rng.below(6) as usize;
            let mut pick = || specials[rng.below(specials.len() as u64) as usize];
            let c: Vec<f64> = (0..n).map(|_| pick()).collect();
            let r: Vec<f64> = (0..n).map(|_| pick()).collect();
            let t = [0.0, 1e-300, 1.0, 10.0, 1e3];
            let (cm, im) = (t[rng.below(5) as usize], t[rng.below(5) as usize]);
            let pm = [1e-300, 1e-10, 50.0, 1e300][rng.below(4) as usize];
            let p = Problem::new(&c, &r, cm, im, pm).unwrap();
            let b = dual_bound(&p);
            assert!(b.evaluations <= MAX_EVALUATIONS + 4000, "{}", b.evaluations);
            assert!(!b.lower.is_nan());
            if b.status != DualStatus::Infeasible {
                assert!(b.lower <= b.upper, "{c:?} {r:?} {cm} {im} {pm}: {b:?}");
            }
            assert!(b.allocation.power.iter().all(|p| p.is_finite()));
            let s: Vec<bool> = (0..n).map(|i| i % 2 == 0).collect();
            let _ = repair(&p, &s);
        }
    }

    #[test]
    fn the_fuzzed_hang_returns_at_the_ceiling() {
        let p = Problem::new(&[1e-30], &[5e-324], 10.0, 1e-300, 1e300).unwrap();
        let b = dual_bound(&p);
        assert_eq!(b.status, DualStatus::Ceiling);
        assert!(!b.allocation.feasible() && b.upper == f64::INFINITY);
        assert!(b.evaluations <= MAX_EVALUATIONS + 4000);
    }

    #[test]
    fn overflowing_rates_are_infeasible_not_infinite() {
        let p = Problem::new(&[1e307], &[1.0], 1e4, 0.0, 50.0).unwrap();
        assert!(!relaxation_feasible(&p));
        let b = dual_bound(&p);
        assert_eq!(b.status, DualStatus::Infeasible);
        assert!(!b.allocation.feasible() && b.allocation.com.achieved.is_finite());
    }

    #[test]
    fn decided_terms_in_closed_form_are_the_term_sums() {
        // Agg (the decided subcarriers' closed form) against Side::option summed term by term.
        let mut rng = Rng::new(41);
        for _ in 0..200 {
            let n = 1 + rng.below(50) as usize;
            let g: Vec<f64> = (0..n)
                .map(|_| 10f64.powf(-3.0 + 6.0 * rng.uniform()))
                .collect();
            let pm = 10f64.powf(-1.0 + 3.0 * rng.uniform());
            let side = Side::new(&g, pm);
            let l = 10f64.powf(-3.0 + 6.0 * rng.uniform());
            let l2 = l.log2();
            let (mut agg, mut v, mut r, mut mag) = (Agg::default(), 0.0, 0.0, 0.0);
            for i in 0..n {
                let (vi, ri, _) = side.option(i, l, l2);
                agg.add(&side, i, side.regime(i, l));
                v += vi;
                r += ri;
                mag += vi.abs() + l * ri + pm + 1.0 / g[i];
            }
            assert!((agg.value(l, l2, pm) - v).abs() <= 1e-12 * mag, "{v}");
            assert!((agg.rate(l2) - r).abs() <= 1e-12 * (r + l2.abs() * n as f64));
        }
    }

    #[test]
    fn large_instances_agree_with_the_term_by_term_value() {
        // N = 20 000 (seeds 1..4): the search's best value (decided subcarriers aggregated) is
        // the full sum at that point to rounding, the maximum has no better neighbour, and the
        // bound stays below the recovered allocation.
        for seed in 1..4 {
            let mut rng = Rng::new(seed);
            let n = 20_000;
            let c: Vec<f64> = (0..n)
                .map(|_| 10f64.powf(-1.0 + 3.0 * rng.uniform()))
                .collect();
            let r: Vec<f64> = (0..n).map(|_| 0.5 + 9.5 * rng.uniform()).collect();
            let f = n as f64 / 128.0;
            let p = Problem::new(&c, &r, 200.0 * f, 300.0 * f, 50.0).unwrap();
            let b = dual_bound(&p);
            assert!(b.converged && b.allocation.feasible() && b.lower <= b.upper);
            assert!(b.gap <= 1e-5 * b.upper, "gap {} of {}", b.gap, b.upper);
            let mut d = Dual::new(&p);
            d.outer();
            let top = d.top.0;
            d.eval(d.top.1, d.top.2);
            assert!(
                (d.best.0 - top).abs() <= 1e-12 * top.abs(),
                "{} {top}",
                d.best.0
            );
            for (a, bb) in [
                (1.0 + 1e-6, 1.0),
                (1.0, 1.0 + 1e-6),
                (1.0 - 1e-6, 1.0 - 1e-6),
            ] {
                let before = d.best.0;
                d.best.0 = f64::NEG_INFINITY;
                d.eval(b.lambda_c * a, b.lambda_r * bb);
                assert!(d.best.0 <= before + 1e-12 * before.abs());
                d.best.0 = before;
            }
        }
    }
}
