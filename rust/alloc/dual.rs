//! The Lagrange dual bound of problem (41) (MODEL.md §5.5; Yu & Lui, IEEE Trans. Commun.
//! 54(7), 2006).
//!
//! Dual function, multipliers (λ_c, λ_r) ≥ 0 in W per bit:
//! D(λ_c, λ_r) = λ_c C_min + λ_r I_min + Σ_n min(v(λ_c, SINR_com,n), v(λ_r, SINR_rad,n)),
//! v(λ, g) = min_{0 ≤ P ≤ P_max} P − λ log2(1 + P g), attained at P = clip(λ/ln 2 − 1/g, 0, P_max).
//! D is concave; by weak duality every D(λ_c, λ_r) is a lower bound on the optimum of (41).
//! It is maximised by nested bisection on supergradient signs (the dual is 2-D): the inner search
//! over λ_r for fixed λ_c, the outer over λ_c with the Danskin supergradient
//! C_min − C(λ_c, λ_r*(λ_c)). A primal allocation is recovered from the dual's split (each
//! subset then water-filled exactly) and is an upper bound.
use super::subcarriers::{Joint, Problem};
use super::waterfill::{max_rate, meets, PowerMethod};
use std::f64::consts::LN_2;

/// The bound and the allocation recovered from it.
#[derive(Debug, Clone, PartialEq)]
pub struct DualBound {
    /// max D found, rounded down by a floating-point error allowance; W. +inf when a subset
    /// cannot meet its target even with every subcarrier at P_max (the problem is infeasible).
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
    /// False when the search hit its multiplier ceiling with a positive supergradient (the dual
    /// may be unbounded: the targets are likely jointly infeasible).
    pub converged: bool,
}

/// v(λ, g) and the rate of its minimiser.
#[inline]
fn option(lambda: f64, g: f64, p_max: f64) -> (f64, f64) {
    if g <= 0.0 || lambda <= 0.0 {
        return (0.0, 0.0);
    }
    let p = (lambda / LN_2 - 1.0 / g).clamp(0.0, p_max);
    let r = (p * g).ln_1p() / LN_2;
    (p - lambda * r, r)
}

struct Eval {
    rate_c: f64,
    rate_r: f64,
}

struct Dual<'a> {
    p: &'a Problem<'a>,
    evaluations: usize,
    best: (f64, f64, f64, f64),
    visited: Vec<(f64, f64)>,
}

impl Dual<'_> {
    fn split(&self, lc: f64, lr: f64) -> Vec<bool> {
        let pm = self.p.p_max;
        self.p
            .sinr_com
            .iter()
            .zip(self.p.sinr_rad)
            .map(|(&a, &b)| {
                let (vc, _) = option(lc, a, pm);
                let (vr, _) = option(lr, b, pm);
                vc < vr || (vc == vr && lc * a >= lr * b)
            })
            .collect()
    }

    fn eval(&mut self, lc: f64, lr: f64) -> Eval {
        self.evaluations += 1;
        let pm = self.p.p_max;
        let (mut value, mut scale) = (
            lc * self.p.c_min + lr * self.p.i_min,
            lc * self.p.c_min + lr * self.p.i_min,
        );
        let (mut rate_c, mut rate_r) = (0.0, 0.0);
        for (&a, &b) in self.p.sinr_com.iter().zip(self.p.sinr_rad) {
            let (vc, rc) = option(lc, a, pm);
            let (vr, rr) = option(lr, b, pm);
            if vc < vr || (vc == vr && lc * a >= lr * b) {
                value += vc;
                scale += vc.abs() + lc * rc;
                rate_c += rc;
            } else {
                value += vr;
                scale += vr.abs() + lr * rr;
                rate_r += rr;
            }
        }
        if value > self.best.0 {
            self.best = (value, scale, lc, lr);
        }
        Eval { rate_c, rate_r }
    }

    /// Bisection for the maximiser of a concave function of one multiplier given the sign of its
    /// supergradient `s(λ)` (non-increasing); returns (λ*, reached the ceiling).
    fn search(&mut self, start: f64, mut s: impl FnMut(&mut Self, f64) -> f64) -> (f64, bool) {
        if s(self, 0.0) <= 0.0 {
            return (0.0, false);
        }
        let mut hi = start.max(1e-3);
        let mut lo = 0.0;
        let mut n = 0;
        while s(self, hi) > 0.0 {
            lo = hi;
            hi *= 4.0;
            n += 1;
            if n > 60 {
                return (hi, true);
            }
        }
        while lo == 0.0 {
            let m = 0.25 * hi;
            if s(self, m) > 0.0 {
                lo = m;
            } else {
                hi = m;
            }
            if hi < 1e-300 {
                break;
            }
        }
        for _ in 0..100 {
            let m = 0.5 * (lo + hi);
            if m <= lo || m >= hi || hi - lo <= 1e-13 * hi {
                break;
            }
            if s(self, m) > 0.0 {
                lo = m;
            } else {
                hi = m;
            }
        }
        (0.5 * (lo + hi), false)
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
    cand.sort_by(|a, b| (b.1 * a.2).total_cmp(&(a.1 * b.2)));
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

/// The dual bound and a recovered allocation (MODEL.md §5.5).
pub fn dual_bound(p: &Problem<'_>) -> DualBound {
    let mut d = Dual {
        p,
        evaluations: 0,
        best: (f64::NEG_INFINITY, 0.0, 0.0, 0.0),
        visited: Vec::new(),
    };
    let n = p.len();
    let provably_infeasible = !meets(max_rate(p.sinr_com, p.p_max), p.c_min)
        || !meets(max_rate(p.sinr_rad, p.p_max), p.i_min);
    let mut converged = true;
    let (mut lc_star, mut lr_star) = (0.0, 0.0);
    if !provably_infeasible {
        let mut lr_warm = 1.0;
        let mut ceiling = false;
        let inner = |d: &mut Dual<'_>, lc: f64, warm: f64, ceiling: &mut bool| -> f64 {
            let (lr, hit) = d.search(warm, |d, lr| d.p.i_min - d.eval(lc, lr).rate_r);
            *ceiling |= hit;
            lr
        };
        let (lc, hit) = d.search(1.0, |d, lc| {
            let lr = inner(d, lc, lr_warm, &mut ceiling);
            lr_warm = if lr > 0.0 { lr } else { 1.0 };
            d.visited.push((lc, lr));
            d.p.c_min - d.eval(lc, lr).rate_c
        });
        let lr = inner(&mut d, lc, lr_warm, &mut ceiling);
        d.visited.push((lc, lr));
        d.eval(lc, lr);
        converged = !(hit || ceiling);
        lc_star = lc;
        lr_star = lr;
    }
    let (value, scale, blc, blr) = d.best;
    let lower = if provably_infeasible {
        f64::INFINITY
    } else {
        value - 16.0 * (n as f64 + 4.0) * f64::EPSILON * scale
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
    if points.is_empty() || provably_infeasible {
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
        converged: converged || provably_infeasible,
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
    }
}
