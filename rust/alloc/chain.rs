//! Uniform power on a chain of nested subsets (docs/model.md §6.4): the fast path of the η sweep
//! with uniform power.
//!
//! Along the η sweep the sensing subset only grows and the communication subset only shrinks,
//! one threshold at a time, so each side's subsets form a chain X_0 ⊆ X_1 ⊆ … (the communication
//! side read from η = +inf down). On a growing chain the uniform power p_k (the root of
//! h_k(p) = Σ_{X_k} ln(1 + p g) = R ln 2) is non-increasing in k. Around an anchor a,
//! ln(1 + p g) = ln(1 + a g) + ln(1 + t x) with p = a (1 + t) and x = a g / (1 + a g) ∈ [0, 1],
//! so for |t| ≤ 1/2
//!
//! h_k(a (1 + t)) = Σ ln(1 + a g) + Σ_{m=1}^{M} (−1)^{m+1} t^m S_m / m + r,
//! S_m = Σ x^m, |r| ≤ Σ x · 2^−(M+1) / ((M + 1)(1 − 1/2)) < 2.4e−19 Σ x (M = 56),
//!
//! while h_k ≥ Σ x / 2 there: the truncation is far below rounding. The sums are updated by one
//! term per added subcarrier, so each subset costs a Newton solve of a degree-56 polynomial
//! instead of a pass over its members. When the root leaves [a/2, 3a/2] the chain re-anchors:
//! the subset is solved by the full uniform-power path ([`uniform_unchecked`]) and the sums are
//! rebuilt at its root. The roots are monotone, so re-anchoring happens at most
//! log2(p_first / p_last) + 1 times (≤ 2100 in floats, typically a handful).
use super::waterfill::{ln_1p_mul, meets, uniform_unchecked, verdict_target};
use std::f64::consts::LN_2;

/// Terms of the series.
const M: usize = 56;
/// The series is used for |t| ≤ RHO.
const RHO: f64 = 0.5;

/// One subset's uniform power as the sweep records it: (Σ P, feasible, shortfall).
pub(super) type SideValue = (f64, bool, f64);

/// The sums of the series at one anchor over the current subset.
struct Anchor {
    a: f64,
    /// Σ ln(1 + a g).
    l: f64,
    /// S_m, m = 1..=M.
    s: [f64; M],
}

impl Anchor {
    fn at(a: f64, g: &[f64]) -> Self {
        let mut an = Anchor {
            a,
            l: 0.0,
            s: [0.0; M],
        };
        for &gi in g {
            an.add(gi);
        }
        an
    }

    #[inline]
    fn add(&mut self, g: f64) {
        self.l += ln_1p_mul(self.a, g);
        let y = self.a * g;
        let x = if y.is_finite() { y / (1.0 + y) } else { 1.0 };
        let mut xm = x;
        for s in self.s.iter_mut() {
            if xm == 0.0 {
                break;
            }
            *s += xm;
            xm *= x;
        }
    }

    /// The root p of Σ ln(1 + p g) = `tl` if it lies in [a (1 − RHO), a (1 + RHO)], else None.
    fn solve(&self, tl: f64) -> Option<f64> {
        if !(self.l.is_finite() && self.s.iter().all(|s| s.is_finite())) {
            return None;
        }
        // c_m = (−1)^{m+1} S_m / m; f(t) = l − tl + Σ c_m t^m, f'(t) = Σ m c_m t^{m−1}.
        let mut c = [0.0; M];
        for (m, (c, s)) in c.iter_mut().zip(&self.s).enumerate() {
            let k = (m + 1) as f64;
            *c = if m % 2 == 0 { s / k } else { -s / k };
        }
        let base = self.l - tl;
        let f = |t: f64| {
            let (mut v, mut d) = (0.0, 0.0);
            for (m, &cm) in c.iter().enumerate().rev() {
                d = d * t + (m + 1) as f64 * cm;
                v = v * t + cm;
            }
            (base + v * t, d)
        };
        let (mut lo, mut hi) = (-RHO, RHO);
        if f(lo).0 > 0.0 || f(hi).0 < 0.0 {
            return None;
        }
        // Safeguarded Newton on a concave increasing f, bracket [lo, hi] with f(lo) ≤ 0 ≤ f(hi).
        let mut t = 0.0;
        for _ in 0..100 {
            let (v, d) = f(t);
            if v == 0.0 {
                break;
            }
            if v < 0.0 {
                lo = t;
            } else {
                hi = t;
            }
            let mut next = t - v / d;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if next == t || (next - t).abs() <= 1e-18 {
                t = next;
                break;
            }
            t = next;
        }
        let p = self.a + self.a * t;
        (p.is_finite() && p > 0.0).then_some(p)
    }
}

/// Uniform power on each subset g[..lens[k]] of a growing chain (`lens` non-decreasing), as the
/// full path would record it: infeasible subsets get the best effort (P_max on every member,
/// the shortfall from the capacity), feasible ones min(p, P_max) on every member.
pub(super) fn uniform_chain(g: &[f64], lens: &[usize], target: f64, p_max: f64) -> Vec<SideValue> {
    if target == 0.0 {
        return vec![(0.0, true, 0.0); lens.len()];
    }
    let vt = verdict_target(target);
    let tl = vt * LN_2;
    let mut out = Vec::with_capacity(lens.len());
    let (mut cap_ln, mut all_on, mut j) = (0.0f64, 0.0f64, 0usize);
    let mut anchor: Option<Anchor> = None;
    for &len in lens {
        while j < len {
            cap_ln += ln_1p_mul(p_max, g[j]);
            all_on += p_max;
            if let Some(an) = anchor.as_mut() {
                an.add(g[j]);
            }
            j += 1;
        }
        let cap = cap_ln / LN_2;
        if !meets(cap, vt) {
            out.push((all_on, false, vt - cap));
            continue;
        }
        if let Some(p) = anchor.as_ref().and_then(|an| an.solve(tl)) {
            out.push((p.min(p_max) * len as f64, true, 0.0));
            continue;
        }
        // Re-anchor at the full path's power of this subset (whose record this subset keeps).
        let u = uniform_unchecked(&g[..len], target, p_max);
        anchor = (u.feasible && u.level.is_finite() && u.level > 0.0)
            .then(|| Anchor::at(u.level, &g[..len]));
        out.push((u.total, u.feasible, u.shortfall));
    }
    out
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::alloc::subcarriers::Rng;

    /// n gains log-uniform on [10^-spread, 10^spread], 5 % of them 0.
    pub(in crate::alloc) fn spread_gains(seed: u64, n: usize, spread: f64) -> Vec<f64> {
        let mut rng = Rng::new(seed);
        (0..n)
            .map(|_| {
                if rng.uniform() < 0.05 {
                    0.0
                } else {
                    10f64.powf(-spread + 2.0 * spread * rng.uniform())
                }
            })
            .collect()
    }

    #[test]
    fn the_chain_matches_the_full_path_on_every_subset() {
        for seed in 0..30u64 {
            let n = 1 + (seed as usize * 37) % 300;
            let spread = [1.0, 3.0, 8.0][seed as usize % 3];
            let g = spread_gains(seed + 900, n, spread);
            let lens: Vec<usize> = (0..=n).collect();
            let target = 0.3 * n as f64 * (1.0 + (seed % 4) as f64);
            let p_max = [50.0, 1.0, 1e6][seed as usize % 3];
            let fast = uniform_chain(&g, &lens, target, p_max);
            for (&len, &(total, ok, short)) in lens.iter().zip(&fast) {
                let u = uniform_unchecked(&g[..len], target, p_max);
                assert_eq!(ok, u.feasible, "seed {seed} len {len}");
                assert!(
                    (total - u.total).abs() <= 1e-12 * u.total,
                    "seed {seed} len {len}: {total} vs {}",
                    u.total
                );
                assert!((short - u.shortfall).abs() <= 1e-12 * (1.0 + u.shortfall));
            }
        }
    }
}
