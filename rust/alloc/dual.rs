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
    let caps: Vec<(f64, f64)> = p
        .sinr_com
        .iter()
        .zip(p.sinr_rad)
        .map(|(&a, &b)| (cap(p.p_max, a), cap(p.p_max, b)))
        .collect();
    let key = |&(cc, cr): &(f64, f64)| {
        if cc <= 0.0 {
            -1.0
        } else if cr <= 0.0 {
            f64::INFINITY
        } else {
            cc / cr
        }
    };
    let mut order: Vec<usize> = (0..caps.len()).collect();
    order.sort_unstable_by(|&i, &j| key(&caps[j]).total_cmp(&key(&caps[i])));
    let total_r: f64 = caps.iter().map(|c| c.1).sum();
    let (mut got_c, mut lost_r) = (0.0f64, 0.0f64);
    for &i in &order {
        if meets(got_c, p.c_min) {
            break;
        }
        let (cc, cr) = caps[i];
        if cc <= 0.0 {
            break;
        }
        let take = ((p.c_min - got_c) / cc).min(1.0);
        got_c += take * cc;
        lost_r += take * cr;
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

struct Dual<'a> {
    p: &'a Problem<'a>,
    com: Side,
    rad: Side,
    /// The communication side at `fixed_lc`: v and rate per subcarrier.
    fixed_lc: f64,
    vc: Vec<f64>,
    rc: Vec<f64>,
    ec: Vec<f64>,
    evaluations: usize,
    /// (D, the scale of its terms, λ_c, λ_r, D of the relaxed targets) at the best D so far.
    best: (f64, f64, f64, f64, f64),
    visited: Vec<(f64, f64)>,
    ceiling: bool,
    /// The evaluation budget ran out (every search then returns its current bracket).
    exhausted: bool,
    /// The targets as `meets` applies them, R (1 − 1e-13): the dual of that problem bounds every
    /// allocation this crate calls feasible, so the reported bound is its value at the best
    /// multipliers of the search (which runs on the targets as given; docs/model.md §6.7).
    c_min_relaxed: f64,
    i_min_relaxed: f64,
}

/// The most dual-function evaluations one bound spends. Each one-multiplier search is finite on
/// its own (≤ 504 expansions from 1e-3 to 1e300, ≤ 1002 shrinks from 4e300 to 1e-300, ≤ 200
/// halvings), but the outer search runs an inner one per step; the budget caps the product.
pub const MAX_EVALUATIONS: usize = 200_000;

/// Past this a multiplier search gives up (the dual is then treated as not maximised).
const CEILING: f64 = 1e300;

/// A bisection stops when its bracket is this narrow relative to its upper end.
const BRACKET: f64 = 1e-12;

impl<'a> Dual<'a> {
    fn new(p: &'a Problem<'a>) -> Self {
        Dual {
            p,
            com: Side::new(p.sinr_com, p.p_max),
            rad: Side::new(p.sinr_rad, p.p_max),
            fixed_lc: f64::NAN,
            vc: vec![0.0; p.len()],
            rc: vec![0.0; p.len()],
            ec: vec![0.0; p.len()],
            evaluations: 0,
            best: (f64::NEG_INFINITY, 0.0, 0.0, 0.0, f64::NEG_INFINITY),
            visited: Vec::new(),
            ceiling: false,
            exhausted: false,
            c_min_relaxed: relaxed(p.c_min),
            i_min_relaxed: relaxed(p.i_min),
        }
    }

    /// Whether the evaluation budget is spent (and records it).
    fn spent(&mut self) -> bool {
        if self.evaluations >= MAX_EVALUATIONS {
            self.exhausted = true;
        }
        self.exhausted
    }

    /// Caches the communication side at λ_c (the inner search varies λ_r only).
    fn fix(&mut self, lc: f64) {
        if self.fixed_lc == lc {
            return;
        }
        let l2 = lc.log2();
        for n in 0..self.p.len() {
            let (v, r, e) = self.com.option(n, lc, l2);
            self.vc[n] = v;
            self.rc[n] = r;
            self.ec[n] = e;
        }
        self.fixed_lc = lc;
    }

    /// Subcarrier n on communication at (λ_c, λ_r): the smaller Lagrangian term, ties to the
    /// larger weighted gain.
    #[inline]
    fn to_com(&self, n: usize, vc: f64, vr: f64, lc: f64, lr: f64) -> bool {
        vc < vr || (vc == vr && lc * self.p.sinr_com[n] >= lr * self.p.sinr_rad[n])
    }

    fn split(&mut self, lc: f64, lr: f64) -> Vec<bool> {
        self.fix(lc);
        let l2 = lr.log2();
        (0..self.p.len())
            .map(|n| {
                let (vr, _, _) = self.rad.option(n, lr, l2);
                self.to_com(n, self.vc[n], vr, lc, lr)
            })
            .collect()
    }

    fn eval(&mut self, lc: f64, lr: f64) -> Eval {
        self.fix(lc);
        self.evaluations += 1;
        let base = lc * self.p.c_min + lr * self.p.i_min;
        let mut terms = 0.0;
        let (mut value, mut scale) = (base, base);
        let (mut rate_c, mut rate_r) = (0.0, 0.0);
        let l2 = lr.log2();
        for n in 0..self.p.len() {
            let (vc, rc, ec) = (self.vc[n], self.rc[n], self.ec[n]);
            let (vr, rr, er) = self.rad.option(n, lr, l2);
            if self.to_com(n, vc, vr, lc, lr) {
                value += vc;
                terms += vc;
                scale += vc.abs() + lc * rc + ec;
                rate_c += rc;
            } else {
                value += vr;
                terms += vr;
                scale += vr.abs() + lr * rr + er;
                rate_r += rr;
            }
        }
        // A value that overflowed bounds nothing.
        if value.is_finite() && scale.is_finite() && value > self.best.0 {
            let relaxed = lc * self.c_min_relaxed + lr * self.i_min_relaxed + terms;
            self.best = (value, scale, lc, lr, relaxed);
        }
        Eval { rate_c, rate_r }
    }

    /// Bisection for the maximiser of a concave function of one multiplier λ ≥ 0 from the sign of
    /// its supergradient `s(at)` (non-increasing in λ), `f(λ)` evaluating the rates at λ. Returns
    /// the bracket (lo, hi) with s(lo) > 0 ≥ s(hi); lo = hi = 0 when s(0) ≤ 0.
    fn search(
        &mut self,
        start: f64,
        f: &mut dyn FnMut(&mut Self, f64) -> Eval,
        s: &dyn Fn(Eval) -> f64,
    ) -> (End, End) {
        let zero = End {
            lambda: 0.0,
            at: f(self, 0.0),
        };
        if s(zero.at) <= 0.0 {
            return (zero, zero);
        }
        let mut lo = zero;
        let mut hi = End {
            lambda: start.max(1e-3),
            at: Eval {
                rate_c: 0.0,
                rate_r: 0.0,
            },
        };
        hi.at = f(self, hi.lambda);
        // Expand upwards (4× per step) while the supergradient is positive: at most 504 steps
        // from 1e-3 past 1e300.
        while s(hi.at) > 0.0 {
            lo = hi;
            if hi.lambda > CEILING {
                self.ceiling = true;
                return (lo, hi);
            }
            if self.spent() {
                return (lo, hi);
            }
            hi.lambda *= 4.0;
            hi.at = f(self, hi.lambda);
        }
        // Shrink downwards until the lower end has a positive supergradient (or reaches 0): at
        // most 1002 steps from 4e300 to 1e-300.
        while lo.lambda == 0.0 && hi.lambda > 1e-300 && !self.spent() {
            let m = 0.25 * hi.lambda;
            let e = End {
                lambda: m,
                at: f(self, m),
            };
            if s(e.at) > 0.0 {
                lo = e;
            } else {
                hi = e;
            }
        }
        // With lo > 0 the bracket starts at most 4 wide in ratio, so ≤ 42 halvings reach BRACKET;
        // with lo = 0 (hi ≤ 1e-300) the midpoint underflows to 0 within ≤ 78.
        for _ in 0..200 {
            let m = 0.5 * (lo.lambda + hi.lambda);
            if m <= lo.lambda
                || m >= hi.lambda
                || hi.lambda - lo.lambda <= BRACKET * hi.lambda
                || self.spent()
            {
                break;
            }
            let e = End {
                lambda: m,
                at: f(self, m),
            };
            if s(e.at) > 0.0 {
                lo = e;
            } else {
                hi = e;
            }
        }
        (lo, hi)
    }

    /// The inner search over λ_r at fixed λ_c; returns λ_r* and the communication rate of the
    /// mix of the bracket's two ends that meets I_min exactly (the Danskin supergradient of φ).
    fn inner(&mut self, lc: f64, warm: f64) -> (f64, f64) {
        let i_min = self.p.i_min;
        let (lo, hi) = self.search(warm, &mut |d: &mut Self, lr| d.eval(lc, lr), &|e: Eval| {
            i_min - e.rate_r
        });
        if hi.lambda == 0.0 {
            return (0.0, lo.at.rate_c);
        }
        let (rl, rh) = (lo.at.rate_r, hi.at.rate_r);
        let w = if rh > rl {
            ((rh - i_min) / (rh - rl)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let rate_c = w * lo.at.rate_c + (1.0 - w) * hi.at.rate_c;
        (0.5 * (lo.lambda + hi.lambda), rate_c)
    }
}

/// Makes a split feasible if one side is short and the other has capacity to spare: moves
/// subcarriers from the spare side to the short one, best capacity ratio first, while the spare
/// side keeps its target (a subset is feasible iff Σ log2(1 + P_max g) ≥ its target). Returns
/// None if the split is already feasible or cannot be repaired this way.
fn repair(p: &Problem<'_>, gamma: &[bool]) -> Option<Vec<bool>> {
    let pm = p.p_max;
    let cap = |g: f64| (pm * g).ln_1p() / LN_2;
    let (mut cc, mut cr) = (0.0, 0.0);
    for (i, &c) in gamma.iter().enumerate() {
        if c {
            cc += cap(p.sinr_com[i]);
        } else {
            cr += cap(p.sinr_rad[i]);
        }
    }
    let (ok_c, ok_r) = (meets(cc, p.c_min), meets(cr, p.i_min));
    if ok_c == ok_r {
        return None;
    }
    // `to_com`: the communication side is short and takes subcarriers from sensing.
    let to_com = !ok_c;
    let (mut short, mut spare) = if to_com { (cc, cr) } else { (cr, cc) };
    let (need, keep) = if to_com {
        (p.c_min, p.i_min)
    } else {
        (p.i_min, p.c_min)
    };
    let mut cand: Vec<(usize, f64, f64)> = (0..gamma.len())
        .filter(|&i| gamma[i] != to_com)
        .map(|i| {
            let (gain, loss) = if to_com {
                (cap(p.sinr_com[i]), cap(p.sinr_rad[i]))
            } else {
                (cap(p.sinr_rad[i]), cap(p.sinr_com[i]))
            };
            (i, gain, loss)
        })
        .collect();
    // Best capacity ratio gain / loss first, by a key (a comparator on cross products is not
    // a total order once products underflow to 0): no loss ranks first, no gain last.
    let ratio = |&(_, gain, loss): &(usize, f64, f64)| {
        if gain <= 0.0 {
            f64::NEG_INFINITY
        } else if loss <= 0.0 {
            f64::INFINITY
        } else {
            gain / loss
        }
    };
    cand.sort_by(|a, b| ratio(b).total_cmp(&ratio(a)));
    let mut out = gamma.to_vec();
    for (i, gain, loss) in cand {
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

/// The dual bound and a recovered allocation (docs/model.md §6.7).
pub fn dual_bound(p: &Problem<'_>) -> DualBound {
    let mut d = Dual::new(p);
    let n = p.len();
    let feasible = relaxation_feasible(p);
    let (mut lc_star, mut lr_star) = (0.0, 0.0);
    if feasible {
        let c_min = p.c_min;
        let mut warm = 1.0;
        let (lo, hi) = d.search(
            1.0,
            &mut |d: &mut Dual<'_>, lc| {
                let (lr, rate_c) = d.inner(lc, warm);
                warm = if lr > 0.0 { lr } else { 1.0 };
                d.visited.push((lc, lr));
                Eval {
                    rate_c,
                    rate_r: 0.0,
                }
            },
            &|e: Eval| c_min - e.rate_c,
        );
        lc_star = 0.5 * (lo.lambda + hi.lambda);
        let (lr, _) = d.inner(lc_star, warm);
        d.visited.push((lc_star, lr));
        lr_star = lr;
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
    points.push((blc, blr));
    for f in [1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.2] {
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
    let mut splits: Vec<Vec<bool>> = points.iter().map(|&(a, b)| d.split(a, b)).collect();
    splits.sort();
    splits.dedup();
    // The dual's split can miss a target by a fraction of a bit (the dual function jumps where
    // a subcarrier switches sides); a repaired copy of each such split joins the candidates.
    let repaired: Vec<Vec<bool>> = splits.iter().filter_map(|s| repair(p, s)).collect();
    splits.extend(repaired);
    splits.sort();
    splits.dedup();
    let mut best: Option<Joint> = None;
    for s in &splits {
        let j = p.allocate(s, PowerMethod::WATERFILL);
        let better = match &best {
            None => true,
            Some(b) => match (j.feasible(), b.feasible()) {
                (true, false) => true,
                (true, true) => j.total() < b.total(),
                (false, false) => j.shortfall() < b.shortfall(),
                (false, true) => false,
            },
        };
        if better {
            best = Some(j);
        }
    }
    let allocation = best.expect("at least one candidate split");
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
        candidates: splits.len(),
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
}
