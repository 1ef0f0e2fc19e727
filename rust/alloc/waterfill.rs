//! Margin-adaptive (inverse) water-filling and the uniform-power solver for one subset
//! (paper Algorithm 3, eqs. 46–49; MODEL.md §5.3).
//!
//! Problem: min Σ P_n  s.t.  Σ log2(1 + P_n g_n) ≥ R,  0 ≤ P_n ≤ P_max.
//!
//! KKT: with multiplier μ ≥ 0 of the rate constraint, 1 = μ g_n / (ln 2 (1 + P_n g_n)) on every
//! uncapped active subcarrier, so P_n = clip(λ − 1/g_n, 0, P_max) with the water level
//! λ = μ / ln 2, and λ is chosen so the constraint holds with equality.
use crate::error::{check_positive, CoreError};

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

/// Σ log2(1 + P_n g_n).
pub fn sum_rate(g: &[f64], power: &[f64]) -> f64 {
    g.iter()
        .zip(power)
        .map(|(&g, &p)| (p * g).ln_1p())
        .sum::<f64>()
        / std::f64::consts::LN_2
}

/// Σ log2(1 + P_max g_n): the most a subset can deliver.
pub fn max_rate(g: &[f64], p_max: f64) -> f64 {
    g.iter().map(|&g| (p_max * g).ln_1p()).sum::<f64>() / std::f64::consts::LN_2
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
    check_positive("p_max", p_max)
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

/// A target must be finite and non-negative.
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

/// The best effort of an infeasible subset: P_max on every subcarrier that can use it.
fn infeasible(g: &[f64], target: f64, p_max: f64, all: bool) -> SubsetPower {
    let power: Vec<f64> = g
        .iter()
        .map(|&g| if all || g > 0.0 { p_max } else { 0.0 })
        .collect();
    let achieved = sum_rate(g, &power);
    SubsetPower {
        total: power.iter().sum(),
        power,
        level: f64::INFINITY,
        achieved,
        target,
        feasible: false,
        shortfall: (target - achieved).max(0.0),
        iterations: 0,
    }
}

/// Rate delivered at water level λ.
fn rate_at(g: &[f64], level: f64, p_max: f64) -> f64 {
    g.iter()
        .filter(|&&g| g > 0.0)
        .map(|&g| (clip(level - 1.0 / g, p_max) * g).ln_1p())
        .sum::<f64>()
        / std::f64::consts::LN_2
}

#[inline]
fn clip(p: f64, p_max: f64) -> f64 {
    p.clamp(0.0, p_max)
}

fn finish(g: &[f64], target: f64, p_max: f64, level: f64, iterations: usize) -> SubsetPower {
    let power: Vec<f64> = g
        .iter()
        .map(|&g| {
            if g > 0.0 {
                clip(level - 1.0 / g, p_max)
            } else {
                0.0
            }
        })
        .collect();
    let achieved = sum_rate(g, &power);
    SubsetPower {
        total: power.iter().sum(),
        power,
        level,
        achieved,
        target,
        feasible: true,
        shortfall: 0.0,
        iterations,
    }
}

/// Whether an achieved rate meets the target to rounding (relative 1e-13).
#[inline]
pub fn meets(achieved: f64, target: f64) -> bool {
    achieved >= target * (1.0 - 1e-13)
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
    match method {
        WaterFillMethod::Exact => exact(g, target, p_max),
        WaterFillMethod::Bisection => {
            // At exactly the capacity feasibility is a question of summation order: within the
            // rounding tolerance of `meets` the target counts as reachable (everything at P_max).
            if !meets(max_rate(g, p_max), target) {
                return infeasible(g, target, p_max, false);
            }
            bisection(g, target, p_max)
        }
    }
}

/// The finite algorithm. With inverse gains u_n = 1/g_n the rate f(λ) = Σ log2(1 +
/// clip(λ − u_n, 0, P_max)/u_n) is continuous and non-decreasing, with breakpoints at u_n (a
/// subcarrier turns on) and u_n + P_max (it hits the cap). Between breakpoints, with the capped
/// set K and the free set F fixed, f(λ) = Σ_K log2(1 + P_max g) + |F| log2 λ + Σ_F log2 g, so the
/// level solves log2 λ = (R − Σ_K log2(1 + P_max g) − Σ_F log2 g) / |F|.
fn exact(g: &[f64], target: f64, p_max: f64) -> SubsetPower {
    let mut u: Vec<f64> = g.iter().filter(|&&g| g > 0.0).map(|&g| 1.0 / g).collect();
    u.sort_unstable_by(|a, b| a.total_cmp(b));
    let log2u: Vec<f64> = u.iter().map(|u| u.log2()).collect();
    let caplog: Vec<f64> = u
        .iter()
        .map(|&u| (p_max / u).ln_1p() / std::f64::consts::LN_2)
        .collect();
    // Feasibility from the same terms the level uses (tolerance as in `meets`): at exactly the
    // capacity it is a question of summation order, and the target then counts as reachable.
    if !meets(caplog.iter().sum(), target) {
        return infeasible(g, target, p_max, false);
    }
    let level = level_sorted(&u, &log2u, &caplog, target, p_max);
    polish(g, target, p_max, level, 0)
}

/// The water level of the exact algorithm from the inverse gains `u` sorted ascending, with
/// `log2u[i] = log2 u[i]` and `caplog[i] = log2(1 + P_max / u[i])` precomputed (so the η sweep
/// can reuse them). Assumes a feasible, positive target: Σ caplog ≥ R > 0, `u` non-empty.
pub(crate) fn level_sorted(
    u: &[f64],
    log2u: &[f64],
    caplog: &[f64],
    target: f64,
    p_max: f64,
) -> f64 {
    let n = u.len();
    // Running state over the open interval left of the next breakpoint.
    let (mut capped_rate, mut free_log_u, mut n_free) = (0.0f64, 0.0f64, 0usize);
    let (mut i_on, mut i_cap) = (0usize, 0usize);
    let mut prev = u[0];
    loop {
        let next_on = if i_on < n { u[i_on] } else { f64::INFINITY };
        let next_cap = if i_cap < n {
            u[i_cap] + p_max
        } else {
            f64::INFINITY
        };
        let b = next_on.min(next_cap);
        // Rate at b with the structure of (prev, b): f(b) = capped + Σ_F log2(b / u).
        if n_free > 0 && capped_rate + n_free as f64 * b.log2() - free_log_u >= target {
            let l = ((target - capped_rate + free_log_u) / n_free as f64).exp2();
            return l.clamp(prev, b);
        }
        if b == f64::INFINITY {
            // Every subcarrier capped: the target is the capacity to rounding.
            return prev;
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

/// Newton corrections on λ (f'(λ) = |F| / (λ ln 2) on the current piece) until the achieved rate
/// meets the target to rounding: closes the last ulps the closed form leaves.
fn polish(g: &[f64], target: f64, p_max: f64, mut level: f64, iterations: usize) -> SubsetPower {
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
        level = next;
    }
    finish(g, target, p_max, level, iterations)
}

/// Bisection on log λ between the first turn-on and the last cap; returns the upper end.
fn bisection(g: &[f64], target: f64, p_max: f64) -> SubsetPower {
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for &gi in g.iter().filter(|&&g| g > 0.0) {
        let u = 1.0 / gi;
        lo = lo.min(u);
        hi = hi.max(u + p_max);
    }
    let (mut a, mut b) = (lo.ln(), hi.ln());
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
    polish(g, target, p_max, b.exp(), iterations)
}

/// Uniform power, inputs assumed valid: the smallest p ∈ [0, P_max] with
/// h(p) = Σ log2(1 + p g_n) ≥ R, equal on every assigned subcarrier (also those with g = 0).
/// h is concave and increasing, so Newton from p = 0 climbs monotonically to the root from the
/// left; a last small step lands on the feasible side.
pub fn uniform_unchecked(g: &[f64], target: f64, p_max: f64) -> SubsetPower {
    if target == 0.0 {
        return zero(g);
    }
    if !meets(max_rate(g, p_max), target) {
        return infeasible(g, target, p_max, true);
    }
    let h = |p: f64| g.iter().map(|&g| (p * g).ln_1p()).sum::<f64>() / std::f64::consts::LN_2;
    let dh = |p: f64| g.iter().map(|&g| g / (1.0 + p * g)).sum::<f64>() / std::f64::consts::LN_2;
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
        if next <= p * (1.0 + 2.0 * f64::EPSILON) {
            break;
        }
        p = next;
    }
    // Land on the feasible side: grow the step until h(p) ≥ R (p_max is feasible).
    let mut d = step
        .abs()
        .max(4.0 * f64::EPSILON * p)
        .max(f64::MIN_POSITIVE);
    while h(p) < target && p < p_max {
        p = (p + d).min(p_max);
        d *= 2.0;
        iterations += 1;
    }
    let power = vec![p; g.len()];
    let achieved = h(p);
    SubsetPower {
        total: p * g.len() as f64,
        power,
        level: p,
        achieved,
        target,
        feasible: true,
        shortfall: 0.0,
        iterations,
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
}
