//! Margin-adaptive (inverse) water-filling and the uniform-power solver for one subset
//! (paper Algorithm 3, eqs. 46–49; docs/model.md §6.3).
//!
//! Problem: min Σ P_n  s.t.  Σ log2(1 + P_n g_n) ≥ R,  0 ≤ P_n ≤ P_max.
//!
//! KKT: with multiplier μ ≥ 0 of the rate constraint, 1 = μ g_n / (ln 2 (1 + P_n g_n)) on every
//! uncapped active subcarrier, so P_n = clip(λ − 1/g_n, 0, P_max) with the water level
//! λ = μ / ln 2, and λ is chosen so the constraint holds with equality.
use crate::error::{check_positive, CoreError};
use std::f64::consts::LN_2;

/// How the water level is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaterFillMethod {
    /// The finite sorted algorithm: the active set is a prefix of the subcarriers sorted by gain,
    /// and within a fixed capped/free structure λ has a closed form.
    Exact,
    /// Bisection on log λ until the bracket is a few ulps wide.
    Bisection,
}

/// How the power of one subset is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerMethod {
    /// Water-filling (Algorithm 3) with the given water-level search.
    WaterFill(WaterFillMethod),
    /// The smallest equal power on every assigned subcarrier that meets the target.
    Uniform,
}

impl PowerMethod {
    pub const WATERFILL: PowerMethod = PowerMethod::WaterFill(WaterFillMethod::Exact);
}

/// The power of one subset and what it achieves.
#[derive(Debug, Clone, PartialEq)]
pub struct SubsetPower {
    /// Power per subcarrier of the subset, W, each in [0, P_max].
    pub power: Vec<f64>,
    /// Water level λ (W) for water-filling, the common power (W) for uniform power; 0 when the
    /// target is 0, +inf when infeasible (every useful subcarrier at P_max).
    pub level: f64,
    /// Σ P_n, W.
    pub total: f64,
    /// Σ log2(1 + P_n g_n) actually achieved, bit/s/Hz.
    pub achieved: f64,
    /// The target R, bit/s/Hz.
    pub target: f64,
    /// Whether `achieved` meets `target` (to rounding).
    pub feasible: bool,
    /// max(0, R − Σ log2(1 + P_max g_n)) when infeasible, else 0; bits.
    pub shortfall: f64,
    /// Iterations of the level search (0 for the closed forms).
    pub iterations: usize,
}

/// ln(1 + p g) for finite p, g ≥ 0 without overflow of the product (docs/model.md §6.3): the
/// product when it is finite, else ln p + ln g (then p g > 1.8e308 and ln(1 + p g) − ln(p g) <
/// 1e-308, below rounding).
#[inline]
pub fn ln_1p_mul(p: f64, g: f64) -> f64 {
    let x = p * g;
    if x.is_finite() {
        x.ln_1p()
    } else {
        p.ln() + g.ln()
    }
}

/// log2(1 + P_max / u) of a subcarrier with finite inverse gain u = 1/g > 0, in the form the
/// sorted algorithm uses; no overflow of P_max / u (as [`ln_1p_mul`]).
#[inline]
pub(crate) fn cap_log2_inv(p_max: f64, u: f64) -> f64 {
    let x = p_max / u;
    if x.is_finite() {
        x.ln_1p() / LN_2
    } else {
        (p_max.ln() - u.ln()) / LN_2
    }
}

/// Σ log2(1 + P_n g_n), every term without overflow ([`ln_1p_mul`]).
pub fn sum_rate(g: &[f64], power: &[f64]) -> f64 {
    g.iter()
        .zip(power)
        .map(|(&g, &p)| ln_1p_mul(p, g))
        .sum::<f64>()
        / LN_2
}

/// Σ log2(1 + P_max g_n): the most a subset can deliver.
pub fn max_rate(g: &[f64], p_max: f64) -> f64 {
    g.iter().map(|&g| ln_1p_mul(p_max, g)).sum::<f64>() / LN_2
}

/// Validates gains (finite, ≥ 0), a target (finite, ≥ 0) and the cap (finite, > 0).
pub fn check_subset(
    g_name: &'static str,
    g: &[f64],
    target_name: &'static str,
    target: f64,
    p_max: f64,
) -> Result<(), CoreError> {
    check_gains(g_name, g)?;
    check_target(target_name, target)?;
    check_p_max(p_max, g.len())
}

/// The cap must be finite, > 0, and small enough that N of it sum to a finite total (the best
/// effort puts P_max on every subcarrier; docs/model.md §6.3).
pub fn check_p_max(p_max: f64, n: usize) -> Result<(), CoreError> {
    check_positive("p_max", p_max)?;
    if (p_max * n as f64).is_finite() {
        Ok(())
    } else {
        Err(CoreError::invalid(
            "p_max",
            format!(
                "must be at most f64::MAX / N = {:e} for N = {n} subcarriers (a finite total power),\
                 got {p_max:e}",
                f64::MAX / n as f64
            ),
        ))
    }
}

/// Gains must be finite and non-negative.
pub fn check_gains(name: &'static str, g: &[f64]) -> Result<(), CoreError> {
    match g.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
        None => Ok(()),
        Some(i) => Err(CoreError::invalid(
            name,
            format!("must be finite and >= 0, got {} at index {i}", g[i]),
        )),
    }
}

/// A target (or any argument that must be finite and non-negative, e.g. η): the error names
/// the argument and the value.
pub fn check_target(name: &'static str, target: f64) -> Result<(), CoreError> {
    if target.is_finite() && target >= 0.0 {
        Ok(())
    } else {
        Err(CoreError::invalid(
            name,
            format!("must be finite and >= 0, got {target}"),
        ))
    }
}

/// The target a verdict is made on: a positive subnormal target is raised to the smallest
/// normal float, 2.2e-308 bits (idempotent). A rate that small carries no relative precision —
/// it is rounded by up to half of itself — so "met to 1e-12 relative" could not be decided below
/// it (docs/model.md §6.3). Every other target is kept as it is.
#[inline]
pub fn verdict_target(target: f64) -> f64 {
    if target > 0.0 && target < f64::MIN_POSITIVE {
        f64::MIN_POSITIVE
    } else {
        target
    }
}

/// Water-filling with input validation.
pub fn waterfill(
    g: &[f64],
    target: f64,
    p_max: f64,
    method: WaterFillMethod,
) -> Result<SubsetPower, CoreError> {
    check_subset("g", g, "target", target, p_max)?;
    Ok(waterfill_unchecked(g, target, p_max, method))
}

/// Uniform power with input validation.
pub fn uniform(g: &[f64], target: f64, p_max: f64) -> Result<SubsetPower, CoreError> {
    check_subset("g", g, "target", target, p_max)?;
    Ok(uniform_unchecked(g, target, p_max))
}

/// One subset by the given power method, inputs assumed valid.
pub fn solve_unchecked(g: &[f64], target: f64, p_max: f64, method: PowerMethod) -> SubsetPower {
    match method {
        PowerMethod::WaterFill(m) => waterfill_unchecked(g, target, p_max, m),
        PowerMethod::Uniform => uniform_unchecked(g, target, p_max),
    }
}

fn zero(g: &[f64]) -> SubsetPower {
    SubsetPower {
        power: vec![0.0; g.len()],
        level: 0.0,
        total: 0.0,
        achieved: 0.0,
        target: 0.0,
        feasible: true,
        shortfall: 0.0,
        iterations: 0,
    }
}

/// The one place a verdict is made: the achieved rate is recomputed from the powers
/// ([`sum_rate`]), `feasible` is exactly [`meets`] on it and an infeasible result carries the
/// positive shortfall R − achieved. Every result with a positive target goes through here.
fn verdict(g: &[f64], power: Vec<f64>, level: f64, target: f64, iterations: usize) -> SubsetPower {
    let achieved = sum_rate(g, &power);
    let feasible = meets(achieved, target);
    SubsetPower {
        total: power.iter().sum(),
        power,
        level,
        achieved,
        target,
        feasible,
        // Not met: achieved < R (1 − 1e-13) < R, so the difference is positive.
        shortfall: if feasible { 0.0 } else { target - achieved },
        iterations,
    }
}

/// The best effort of a subset: P_max on every subcarrier that can use it (`all`: on every one,
/// for uniform power). Feasible iff that meets the target; the level is then +inf (water-filling:
/// the level lies beyond the largest float, docs/model.md §6.3) or P_max (uniform power).
fn best_effort(g: &[f64], target: f64, p_max: f64, all: bool, iterations: usize) -> SubsetPower {
    let power: Vec<f64> = g
        .iter()
        .map(|&g| if all || g > 0.0 { p_max } else { 0.0 })
        .collect();
    let mut out = verdict(g, power, f64::INFINITY, target, iterations);
    if all && out.feasible {
        out.level = p_max;
    }
    out
}

/// Rate delivered at a finite water level λ.
fn rate_at(g: &[f64], level: f64, p_max: f64) -> f64 {
    g.iter()
        .filter(|&&g| g > 0.0)
        .map(|&g| ln_1p_mul(clip(level - 1.0 / g, p_max), g))
        .sum::<f64>()
        / LN_2
}

#[inline]
fn clip(p: f64, p_max: f64) -> f64 {
    p.clamp(0.0, p_max)
}

/// Powers at a finite water level λ: clip(λ − 1/g, 0, P_max). A subcarrier whose 1/g overflows
/// (g < 1/f64::MAX) turns on beyond every finite level and gets 0 (λ − ∞ = −∞).
fn powers_at(g: &[f64], level: f64, p_max: f64) -> Vec<f64> {
    debug_assert!(level.is_finite());
    g.iter()
        .map(|&g| {
            if g > 0.0 {
                clip(level - 1.0 / g, p_max)
            } else {
                0.0
            }
        })
        .collect()
}

fn finish(g: &[f64], target: f64, p_max: f64, level: f64, iterations: usize) -> SubsetPower {
    verdict(g, powers_at(g, level, p_max), level, target, iterations)
}

/// Whether an achieved rate meets the target to rounding (relative 1e-13).
#[inline]
pub fn meets(achieved: f64, target: f64) -> bool {
    achieved >= relaxed(target)
}

/// The target as [`meets`] applies it: R (1 − 1e-13).
#[inline]
pub fn relaxed(target: f64) -> f64 {
    target * (1.0 - 1e-13)
}

/// Water-filling, inputs assumed valid (g finite ≥ 0, target finite ≥ 0, p_max finite > 0).
pub fn waterfill_unchecked(
    g: &[f64],
    target: f64,
    p_max: f64,
    method: WaterFillMethod,
) -> SubsetPower {
    if target == 0.0 {
        return zero(g);
    }
    let target = verdict_target(target);
    match method {
        WaterFillMethod::Exact => exact(g, target, p_max),
        WaterFillMethod::Bisection => {
            // At exactly the capacity feasibility is a question of summation order: within the
            // rounding tolerance of `meets` the target counts as reachable (everything at P_max).
            if !meets(max_rate(g, p_max), target) {
                return best_effort(g, target, p_max, false, 0);
            }
            bisection(g, target, p_max)
        }
    }
}

/// The finite algorithm. With inverse gains u_n = 1/g_n the rate f(λ) = Σ log2(1 +
/// clip(λ − u_n, 0, P_max)/u_n) is continuous and non-decreasing, with breakpoints at u_n (a
/// subcarrier turns on) and u_n + P_max (it hits the cap). Between breakpoints, with the capped
/// set K and the free set F fixed, f(λ) = Σ_K log2(1 + P_max g) + |F| log2 λ + Σ_F log2 g, so the
/// level solves log2 λ = (R − Σ_K log2(1 + P_max g) − Σ_F log2 g) / |F|. Subcarriers whose u
/// overflows are beyond every finite level: they count in the capacity only (§6.3).
fn exact(g: &[f64], target: f64, p_max: f64) -> SubsetPower {
    let mut u: Vec<f64> = g
        .iter()
        .filter(|&&g| g > 0.0)
        .map(|&g| 1.0 / g)
        .filter(|u| u.is_finite())
        .collect();
    u.sort_unstable_by(|a, b| a.total_cmp(b));
    let log2u: Vec<f64> = u.iter().map(|u| u.log2()).collect();
    let caplog: Vec<f64> = u.iter().map(|&u| cap_log2_inv(p_max, u)).collect();
    // Feasibility from the same terms the level uses (tolerance as in `meets`): at exactly the
    // capacity it is a question of summation order, and the target then counts as reachable.
    if !meets(caplog.iter().sum::<f64>() + far_cap(g, p_max), target) {
        return best_effort(g, target, p_max, false, 0);
    }
    let level = level_sorted(&u, &log2u, &caplog, target, p_max);
    settle(g, target, p_max, level, 0)
}

/// Σ log2(1 + P_max g) over the subcarriers with g > 0 whose 1/g overflows (0 when none).
pub(crate) fn far_cap(g: &[f64], p_max: f64) -> f64 {
    let mut s = 0.0;
    for &g in g {
        if g > 0.0 && !(1.0 / g).is_finite() {
            s += ln_1p_mul(p_max, g) / LN_2;
        }
    }
    s
}

/// The water level of the exact algorithm from the inverse gains `u` (finite) sorted ascending,
/// with `log2u[i] = log2 u[i]` and `caplog[i] = log2(1 + P_max / u[i])` precomputed (so the η
/// sweep can reuse them), for a positive target. None when no finite level of these subcarriers
/// meets the target (none given, or the level lies beyond the largest float).
///
/// Terminates after at most 2n + 1 passes: each pass that does not return turns one subcarrier on
/// (i_on ≤ n) or caps one that is on (i_cap < i_on), and with both at n the next breakpoint is
/// +∞, which returns.
pub(crate) fn level_sorted(
    u: &[f64],
    log2u: &[f64],
    caplog: &[f64],
    target: f64,
    p_max: f64,
) -> Option<f64> {
    let n = u.len();
    if n == 0 {
        return None;
    }
    // Running state over the open interval left of the next breakpoint.
    let (mut capped_rate, mut free_log_u, mut n_free) = (0.0f64, 0.0f64, 0usize);
    let (mut i_on, mut i_cap) = (0usize, 0usize);
    let mut prev = u[0];
    loop {
        let next_on = if i_on < n { u[i_on] } else { f64::INFINITY };
        // Only a subcarrier that is on can be capped (u + P_max may round to u); a cap point
        // that overflows lies beyond every finite level.
        let next_cap = if i_cap < i_on {
            u[i_cap] + p_max
        } else {
            f64::INFINITY
        };
        let b = next_on.min(next_cap);
        // Rate at b with the structure of (prev, b): f(b) = capped + Σ_F log2(b / u).
        if n_free > 0 && capped_rate + n_free as f64 * b.log2() - free_log_u >= target {
            let l = ((target - capped_rate + free_log_u) / n_free as f64).exp2();
            // exp2 overflows only when the level lies beyond the largest float.
            return l.is_finite().then(|| l.clamp(prev, b));
        }
        if b == f64::INFINITY {
            // Every subcarrier capped: the target is the capacity to rounding (or out of reach).
            return meets(capped_rate, target).then_some(prev);
        }
        if next_cap <= next_on {
            // Ties: caps first is harmless, both happen at the same λ.
            free_log_u -= log2u[i_cap];
            n_free -= 1;
            capped_rate += caplog[i_cap];
            i_cap += 1;
        } else {
            free_log_u += log2u[i_on];
            n_free += 1;
            i_on += 1;
        }
        prev = b;
    }
}

/// From a level candidate to a result whose verdict holds: Newton corrections on λ (f'(λ) =
/// |F| / (λ ln 2) on the current piece, at most 4) close the last ulps the closed form leaves;
/// if the rate is still short, a bisection over the bit patterns of the levels in [λ, f64::MAX]
/// (at most 64 halvings) finds the least level that meets the target; if even f64::MAX does not
/// (the level lies beyond the largest float), the best effort (P_max on every subcarrier with
/// g > 0), which is feasible when the capacity meets the target.
fn settle(
    g: &[f64],
    target: f64,
    p_max: f64,
    level: Option<f64>,
    iterations: usize,
) -> SubsetPower {
    let Some(mut level) = level.filter(|l| l.is_finite() && *l > 0.0) else {
        return beyond(g, target, p_max, iterations);
    };
    for _ in 0..4 {
        let out = finish(g, target, p_max, level, iterations);
        if out.achieved >= target {
            return out;
        }
        let n_free = out
            .power
            .iter()
            .filter(|&&p| p > 0.0 && p < p_max)
            .count()
            .max(1);
        let bump = ((target - out.achieved) / n_free as f64).exp2();
        let next = (level * bump).max(level * (1.0 + 4.0 * f64::EPSILON));
        if !next.is_finite() {
            break;
        }
        level = next;
    }
    let out = finish(g, target, p_max, level, iterations);
    if out.feasible {
        return out;
    }
    let top = finish(g, target, p_max, f64::MAX, iterations);
    if !top.feasible {
        return beyond(g, target, p_max, iterations);
    }
    // f(lo) short, f(hi) meets; positive floats are ordered like their bit patterns.
    let (mut lo, mut hi) = (level.min(f64::MAX).to_bits(), f64::MAX.to_bits());
    let mut best = top;
    while hi - lo > 1 {
        let m = lo + (hi - lo) / 2;
        let out = finish(g, target, p_max, f64::from_bits(m), iterations);
        if out.feasible {
            hi = m;
            best = out;
        } else {
            lo = m;
        }
    }
    best
}

/// No finite water level meets the target (docs/model.md §6.3): the cheaper feasible one of the
/// best effort and the uniform power (which solves for the power itself, not the level, and so
/// stays accurate where λ would be beyond the largest float; zero where g = 0), so water-filling
/// is never above uniform power. Level +inf.
fn beyond(g: &[f64], target: f64, p_max: f64, iterations: usize) -> SubsetPower {
    let all = best_effort(g, target, p_max, false, iterations);
    let u = uniform_unchecked(g, target, p_max);
    if !u.feasible {
        return all;
    }
    let power: Vec<f64> = g
        .iter()
        .zip(&u.power)
        .map(|(&g, &p)| if g > 0.0 { p } else { 0.0 })
        .collect();
    let even = verdict(g, power, f64::INFINITY, target, iterations);
    if even.feasible && (!all.feasible || even.total < all.total) {
        even
    } else {
        all
    }
}

/// Bisection on log λ between the first turn-on and the last cap (at most f64::MAX); returns
/// the upper end. Subcarriers whose 1/g overflows take no part (beyond every finite level).
fn bisection(g: &[f64], target: f64, p_max: f64) -> SubsetPower {
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for &gi in g.iter().filter(|&&g| g > 0.0) {
        let u = 1.0 / gi;
        if u.is_finite() {
            lo = lo.min(u);
            hi = hi.max(u + p_max);
        }
    }
    if !lo.is_finite() {
        return settle(g, target, p_max, None, 0);
    }
    let (mut a, mut b) = (lo.ln(), hi.min(f64::MAX).ln());
    let mut iterations = 0;
    while iterations < 200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        iterations += 1;
        if rate_at(g, m.exp(), p_max) >= target {
            b = m;
        } else {
            a = m;
        }
    }
    settle(g, target, p_max, Some(b.exp().min(f64::MAX)), iterations)
}

/// At most this many steps of the landing in [`uniform_unchecked`]: its step starts at ≥
/// 2^-1022 and doubles every step, so after 2047 steps it is +∞ and p = P_max ends the loop.
const LANDING_STEPS: usize = 2100;

/// Uniform power, inputs assumed valid: the smallest p ∈ [0, P_max] with
/// h(p) = Σ log2(1 + p g_n) ≥ R, equal on every assigned subcarrier (also those with g = 0).
/// h is concave and increasing, so Newton from p = 0 climbs monotonically to the root from the
/// left (at most 100 steps); a last small step lands on the feasible side (at most
/// [`LANDING_STEPS`]).
pub fn uniform_unchecked(g: &[f64], target: f64, p_max: f64) -> SubsetPower {
    if target == 0.0 {
        return zero(g);
    }
    let target = verdict_target(target);
    if !meets(max_rate(g, p_max), target) {
        return best_effort(g, target, p_max, true, 0);
    }
    let h = |p: f64| g.iter().map(|&g| ln_1p_mul(p, g)).sum::<f64>() / LN_2;
    // When p g overflows the term is g / ∞ = 0 (its true value, 1/(p + 1/g), is below 1/p).
    let dh = |p: f64| g.iter().map(|&g| g / (1.0 + p * g)).sum::<f64>() / LN_2;
    let mut p = 0.0f64;
    let mut iterations = 0;
    let mut step = 0.0;
    while iterations < 100 {
        iterations += 1;
        let v = h(p);
        if v >= target {
            break;
        }
        step = (target - v) / dh(p);
        let next = (p + step).min(p_max);
        // A step that is not a number ends the climb too (the landing takes over).
        if next.is_nan() || next <= p * (1.0 + 2.0 * f64::EPSILON) {
            break;
        }
        p = next;
    }
    // Land on the feasible side: grow the step until h(p) ≥ R (p_max is feasible).
    let mut d = step
        .abs()
        .max(4.0 * f64::EPSILON * p)
        .max(f64::MIN_POSITIVE);
    let mut landing = 0;
    while h(p) < target && p < p_max && landing < LANDING_STEPS {
        p = (p + d).min(p_max);
        d *= 2.0;
        iterations += 1;
        landing += 1;
    }
    let mut out = verdict(g, vec![p; g.len()], p, target, iterations);
    if out.feasible {
        out.total = p * g.len() as f64;
        out
    } else {
        best_effort(g, target, p_max, true, iterations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = crate::alloc::subcarriers::Rng::new(seed);
        (0..n)
            .map(|_| 10f64.powf(-1.0 + 3.0 * rng.uniform()))
            .collect()
    }

    fn kkt(g: &[f64], out: &SubsetPower, p_max: f64) {
        let l = out.level;
        for (&g, &p) in g.iter().zip(&out.power) {
            assert!((0.0..=p_max).contains(&p));
            if p == 0.0 {
                assert!(1.0 / g >= l * (1.0 - 1e-12), "zero but below the level");
            } else if p == p_max {
                assert!(l - 1.0 / g >= p_max * (1.0 - 1e-12));
            } else {
                assert!((p + 1.0 / g - l).abs() <= 1e-12 * l);
            }
        }
        assert!(out.achieved >= out.target);
        assert!(out.achieved <= out.target * (1.0 + 1e-12));
    }

    #[test]
    fn exact_and_bisection_agree_and_satisfy_kkt() {
        for seed in 0..200 {
            let n = 1 + (seed as usize * 7) % 200;
            let g = gains(seed, n);
            let cap = max_rate(&g, 50.0);
            let r = cap * (0.05 + 0.9 * ((seed % 17) as f64 / 17.0));
            let e = waterfill(&g, r, 50.0, WaterFillMethod::Exact).unwrap();
            let b = waterfill(&g, r, 50.0, WaterFillMethod::Bisection).unwrap();
            kkt(&g, &e, 50.0);
            kkt(&g, &b, 50.0);
            assert!(
                (e.total - b.total).abs() <= 1e-12 * e.total,
                "{} vs {}",
                e.total,
                b.total
            );
        }
    }

    #[test]
    fn zero_target_and_infeasible() {
        let g = [1.0, 2.0];
        let z = waterfill(&g, 0.0, 1.0, WaterFillMethod::Exact).unwrap();
        assert!(z.feasible && z.total == 0.0);
        let cap = max_rate(&g, 1.0);
        let x = waterfill(&g, cap + 1.0, 1.0, WaterFillMethod::Exact).unwrap();
        assert!(!x.feasible);
        assert!((x.shortfall - 1.0).abs() < 1e-12);
        let empty = waterfill(&[], 1.0, 1.0, WaterFillMethod::Exact).unwrap();
        assert!(!empty.feasible && empty.shortfall == 1.0 && empty.total == 0.0);
        let u = uniform(&[], 1.0, 1.0).unwrap();
        assert!(!u.feasible && u.shortfall == 1.0);
    }

    #[test]
    fn exactly_at_capacity_is_feasible_at_the_cap() {
        let g = [0.5, 3.0, 10.0];
        let cap = max_rate(&g, 2.0);
        let e = waterfill(&g, cap, 2.0, WaterFillMethod::Exact).unwrap();
        assert!(e.feasible);
        assert!(e.power.iter().all(|&p| (p - 2.0).abs() < 1e-12));
    }

    #[test]
    fn equal_gains_give_equal_power() {
        let g = [4.0; 5];
        let e = waterfill(&g, 10.0, 50.0, WaterFillMethod::Exact).unwrap();
        let p = (2f64.powf(2.0) - 1.0) / 4.0;
        for &q in &e.power {
            assert!((q - p).abs() < 1e-12);
        }
        let u = uniform(&g, 10.0, 50.0).unwrap();
        assert!((u.level - p).abs() < 1e-12);
    }

    #[test]
    fn uniform_meets_target_with_least_equal_power() {
        for seed in 0..100 {
            let g = gains(seed + 1000, 64);
            let r = max_rate(&g, 50.0) * 0.5;
            let u = uniform(&g, r, 50.0).unwrap();
            assert!(u.achieved >= r);
            let less: Vec<f64> = vec![u.level * (1.0 - 1e-12); g.len()];
            assert!(sum_rate(&g, &less) < r);
            let w = waterfill(&g, r, 50.0, WaterFillMethod::Exact).unwrap();
            assert!(w.total <= u.total * (1.0 + 1e-12));
        }
    }

    #[test]
    fn bad_input_names_the_argument() {
        assert_eq!(
            waterfill(&[1.0, f64::NAN], 1.0, 1.0, WaterFillMethod::Exact)
                .unwrap_err()
                .argument(),
            "g"
        );
        assert_eq!(
            waterfill(&[-1.0], 1.0, 1.0, WaterFillMethod::Exact)
                .unwrap_err()
                .argument(),
            "g"
        );
        assert_eq!(
            waterfill(&[1.0], -1.0, 1.0, WaterFillMethod::Exact)
                .unwrap_err()
                .argument(),
            "target"
        );
        assert_eq!(
            waterfill(&[1.0], 1.0, 0.0, WaterFillMethod::Exact)
                .unwrap_err()
                .argument(),
            "p_max"
        );
    }

    /// Every verdict is the one `meets` gives on the rate recomputed from the powers.
    fn honest(g: &[f64], out: &SubsetPower, target: f64, p_max: f64) {
        assert!(out
            .power
            .iter()
            .all(|p| p.is_finite() && (0.0..=p_max).contains(p)));
        assert_eq!(out.achieved, sum_rate(g, &out.power));
        assert_eq!(out.feasible, meets(out.achieved, target));
        if !out.feasible {
            assert!(out.shortfall > 0.0);
        }
    }

    #[test]
    fn overflowing_products_give_the_true_rate() {
        // 50 · 1e307 overflows; the rate is log2(5e308) ≈ 1025.5 bit.
        let want = 50f64.log2() + 1e307f64.log2();
        assert!((max_rate(&[1e307], 50.0) - want).abs() < 1e-12 * want);
        assert!((sum_rate(&[1e307, 2.0], &[50.0, 0.5]) - want - 1.0).abs() < 1e-12 * want);
        for m in [WaterFillMethod::Exact, WaterFillMethod::Bisection] {
            let x = waterfill(&[1e307], 1e4, 50.0, m).unwrap();
            assert!(!x.feasible && (x.shortfall - (1e4 - want)).abs() < 1e-9);
            let ok = waterfill(&[1e307], 1000.0, 50.0, m).unwrap();
            honest(&[1e307], &ok, 1000.0, 50.0);
            assert!(ok.feasible && ok.total < 50.0);
        }
        let u = uniform(&[1e307, 1e308], 1e4, 50.0).unwrap();
        assert!(!u.feasible && u.achieved.is_finite());
        assert!((cap_log2_inv(50.0, 1e-307) - want).abs() < 1e-12 * want);
    }

    #[test]
    fn subnormal_and_huge_gains_give_finite_honest_powers() {
        let sets: [&[f64]; 6] = [
            &[5e-324],
            &[1e-310],
            &[5e-324, 1.0],
            &[1e308, 5e-324],
            &[f64::MAX, 1e-300, 0.0],
            &[4e-309, 1e-320, 3.0],
        ];
        for g in sets {
            for (target, p_max) in [(1e-30, 1e300), (1.0, 50.0), (1e-300, 1e-300), (2.0, 1e300)] {
                for m in [WaterFillMethod::Exact, WaterFillMethod::Bisection] {
                    honest(g, &waterfill(g, target, p_max, m).unwrap(), target, p_max);
                }
                honest(g, &uniform(g, target, p_max).unwrap(), target, p_max);
            }
        }
        // A subnormal gain alone: its turn-on level 1/g is beyond every float, so only the best
        // effort, or the cheaper uniform power, meets the target (docs/model.md §6.3).
        for m in [WaterFillMethod::Exact, WaterFillMethod::Bisection] {
            let x = waterfill(&[5e-324, 0.0], 1e-30, 1e300, m).unwrap();
            let u = uniform(&[5e-324, 0.0], 1e-30, 1e300).unwrap();
            assert!(x.feasible && x.level == f64::INFINITY && x.power[1] == 0.0);
            assert!(x.total <= u.total && x.total < 1e300);
        }
    }

    #[test]
    fn a_cap_below_the_ulp_of_the_turn_on_level_terminates() {
        // u + P_max rounds to u: the subcarrier is capped the moment it turns on.
        let g = [1e-20, 1e-20, 2e-20];
        let cap = max_rate(&g, 1e-10);
        for m in [WaterFillMethod::Exact, WaterFillMethod::Bisection] {
            let out = waterfill(&g, 0.5 * cap, 1e-10, m).unwrap();
            honest(&g, &out, 0.5 * cap, 1e-10);
            assert!(out.feasible);
        }
        let u = [1e20, 1e20];
        let l = level_sorted(
            &u,
            &[u[0].log2(); 2],
            &[cap_log2_inv(1e-10, 1e20); 2],
            1e-31,
            1e-10,
        );
        assert!(l.is_some_and(|l| l.is_finite()));
    }

    #[test]
    fn subnormal_targets_are_decided_at_the_smallest_normal_float() {
        for m in [WaterFillMethod::Exact, WaterFillMethod::Bisection] {
            let out = waterfill(&[1.0, 0.5], 5e-324, 1.0, m).unwrap();
            assert!(out.feasible && out.target == f64::MIN_POSITIVE);
            assert!(out.achieved >= f64::MIN_POSITIVE * (1.0 - 1e-13));
        }
        let u = uniform(&[1.0], 1e-310, 1.0).unwrap();
        assert!(u.feasible && u.achieved >= f64::MIN_POSITIVE * (1.0 - 1e-13));
        // Out of reach of the raised target: infeasible with a positive shortfall.
        let x = waterfill(&[1e-300], 1e-310, 1e-300, WaterFillMethod::Exact).unwrap();
        assert!(!x.feasible && x.shortfall > 0.0);
    }
}
