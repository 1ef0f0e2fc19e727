//! Water-filling on a chain of nested subsets (docs/model.md §6.4): the fast path of the exact
//! η sweep with water-filling.
//!
//! Along the η sweep each side's subsets form a growing chain X_0 ⊆ X_1 ⊆ … (rust/alloc/chain.rs
//! for uniform power). With inverse gains u = 1/g the rate of a subset at water level λ is
//!
//! f(λ) = Σ_{K(λ)} log2(1 + P_max / u) + |F(λ)| log2 λ − Σ_{F(λ)} log2 u,
//!
//! with the capped set K(λ) = {u + P_max < λ} and the free set F(λ) = {u < λ} \ K(λ) (on the open
//! piece left of λ). Sorted by u once, both sets are rank prefixes of the side's subcarriers
//! (u ↦ fl(u + P_max) is monotone), so a Fenwick tree over the ranks, holding the members' count,
//! Σ log2 u, Σ log2(1 + P_max / u) and Σ u, gives f at any breakpoint in O(log N). The level is
//! found by a binary search over the side's breakpoints (every u and every finite u + P_max,
//! members or not: a non-member's breakpoint is no kink of f) for the first one where f reaches
//! the target, then by the closed form of the exact algorithm on that piece (§6.3). Adding a
//! subcarrier is one tree update, so a split costs O(log² N) instead of a pass over its members.
//!
//! The sums are double-doubles (error ~1e-32 relative to Σ |term|), so the level and the total
//! Σ P = |K| P_max + |F| λ − Σ_F u are at least as accurate as the split-by-split path's
//! running sums; the two agree to rounding (tests below and in sweep.rs).
use super::chain::SideValue;
use super::waterfill::{cap_log2_inv, ln_1p_mul, meets};
use std::f64::consts::LN_2;

/// hi + lo, |lo| ≤ ulp(hi) / 2 (finite terms only).
#[derive(Debug, Clone, Copy, Default)]
struct Dd {
    hi: f64,
    lo: f64,
}

#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

impl Dd {
    #[inline]
    fn new(hi: f64, lo: f64) -> Dd {
        let (hi, lo) = two_sum(hi, lo);
        Dd { hi, lo }
    }

    #[inline]
    fn add_f(self, x: f64) -> Dd {
        let (s, e) = two_sum(self.hi, x);
        Dd::new(s, e + self.lo)
    }

    #[inline]
    fn add(self, o: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, o.hi);
        Dd::new(s, e + self.lo + o.lo)
    }

    #[inline]
    fn sub(self, o: Dd) -> Dd {
        self.add(Dd {
            hi: -o.hi,
            lo: -o.lo,
        })
    }

    /// a · b exactly (fused multiply-add for the error term).
    #[inline]
    fn prod(a: f64, b: f64) -> Dd {
        let p = a * b;
        Dd::new(p, a.mul_add(b, -p))
    }

    #[inline]
    fn value(self) -> f64 {
        self.hi + self.lo
    }
}

/// Per rank: the members' count, Σ log2 u, Σ log2(1 + P_max / u), Σ u.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    n: u32,
    log_u: Dd,
    cap: Dd,
    u: Dd,
}

impl Node {
    #[inline]
    fn add(&mut self, o: &Node) {
        self.n += o.n;
        self.log_u = self.log_u.add(o.log_u);
        self.cap = self.cap.add(o.cap);
        self.u = self.u.add(o.u);
    }
}

/// A Fenwick tree of [`Node`]s over the ranks 0..m.
struct Fenwick(Vec<Node>);

impl Fenwick {
    fn insert(&mut self, rank: usize, x: &Node) {
        let mut i = rank + 1;
        while i < self.0.len() {
            self.0[i].add(x);
            i += i & i.wrapping_neg();
        }
    }

    /// The sum over the ranks < r.
    fn prefix(&self, r: usize) -> Node {
        let mut s = Node::default();
        let mut i = r;
        while i > 0 {
            s.add(&self.0[i]);
            i &= i - 1;
        }
        s
    }
}

/// One side's subcarriers with a finite inverse gain, sorted, and its breakpoints.
struct Side {
    /// u ascending.
    u: Vec<f64>,
    /// The distinct breakpoints ascending (every u, every finite u + P_max), then +inf.
    b: Vec<f64>,
    log2b: Vec<f64>,
    /// Per breakpoint: #{u < b} and #{u + P_max < b} (ranks into `u`).
    r_on: Vec<usize>,
    r_cap: Vec<usize>,
}

impl Side {
    fn new(mut u: Vec<f64>, p_max: f64) -> Side {
        u.sort_unstable_by(|a, b| a.total_cmp(b));
        let mut b: Vec<f64> = u
            .iter()
            .copied()
            .chain(u.iter().map(|&u| u + p_max).filter(|c| c.is_finite()))
            .collect();
        b.sort_unstable_by(|a, b| a.total_cmp(b));
        b.dedup();
        b.push(f64::INFINITY);
        let log2b = b.iter().map(|b| b.log2()).collect();
        let r_on = b.iter().map(|&b| u.partition_point(|&u| u < b)).collect();
        let r_cap = b
            .iter()
            .map(|&b| u.partition_point(|&u| u + p_max < b))
            .collect();
        Side {
            u,
            b,
            log2b,
            r_on,
            r_cap,
        }
    }
}

/// Water-filling (the exact algorithm's record) on each subset g[..lens[k]] of a growing chain
/// (`lens` non-decreasing), as the sweep's split-by-split path (`SortedSide::solve`) records it:
/// (Σ P, feasible, shortfall); an infeasible subset gets the best effort (P_max on every member
/// with g > 0) and the shortfall from the capacity, a feasible one whose level lies beyond the
/// largest float gets the best effort too (the full path then decides, docs/model.md §6.3).
pub(super) fn waterfill_chain(
    g: &[f64],
    lens: &[usize],
    target: f64,
    p_max: f64,
) -> Vec<SideValue> {
    if target == 0.0 {
        return vec![(0.0, true, 0.0); lens.len()];
    }
    let finite_u = |g: f64| g > 0.0 && (1.0 / g).is_finite();
    let side = Side::new(
        g.iter()
            .filter(|&&g| finite_u(g))
            .map(|&g| 1.0 / g)
            .collect(),
        p_max,
    );
    let m = side.u.len();
    let mut tree = Fenwick(vec![Node::default(); m + 1]);
    // Members of rank k so far (for the overflow fallback of Σ u).
    let mut member = vec![0u32; m];
    let mut out = Vec::with_capacity(lens.len());
    let (mut cap, mut n_pos, mut j) = (Dd::default(), 0usize, 0usize);
    for &len in lens {
        while j < len {
            let gj = g[j];
            j += 1;
            if gj <= 0.0 {
                continue;
            }
            n_pos += 1;
            if !finite_u(gj) {
                // Beyond every finite level: capacity only (docs/model.md §6.3).
                cap = cap.add_f(ln_1p_mul(p_max, gj) / LN_2);
                continue;
            }
            let u = 1.0 / gj;
            let c = cap_log2_inv(p_max, u);
            cap = cap.add_f(c);
            // Equal u share a rank range; any free slot of it will do (equal terms).
            let k = side.u.partition_point(|&v| v < u);
            member[k] += 1;
            tree.insert(
                k,
                &Node {
                    n: 1,
                    log_u: Dd {
                        hi: u.log2(),
                        lo: 0.0,
                    },
                    cap: Dd { hi: c, lo: 0.0 },
                    u: Dd { hi: u, lo: 0.0 },
                },
            );
        }
        let cap_v = cap.value();
        let all_on = p_max * n_pos as f64;
        if !meets(cap_v, target) {
            out.push((all_on, false, (target - cap_v).max(0.0)));
            continue;
        }
        out.push(match level_total(&side, &tree, &member, target, p_max) {
            Some(total) => (total, true, 0.0),
            None => (all_on, true, 0.0),
        });
    }
    out
}

/// Σ P at the water level of the members in `tree` for a positive target, or None when no
/// finite level of them meets it (as `level_sorted`).
fn level_total(
    side: &Side,
    tree: &Fenwick,
    member: &[u32],
    target: f64,
    p_max: f64,
) -> Option<f64> {
    // The state on the open piece left of breakpoint i: (capped, on) prefix sums.
    let state = |i: usize| (tree.prefix(side.r_cap[i]), tree.prefix(side.r_on[i]));
    let reaches = |i: usize| {
        let (k, on) = state(i);
        let n_free = on.n - k.n;
        if i + 1 == side.b.len() {
            return true; // +inf: f = +inf with a free member, else decided below
        }
        let v = k
            .cap
            .sub(on.log_u)
            .add(k.log_u)
            .add(Dd::prod(n_free as f64, side.log2b[i]));
        v.value() >= target
    };
    if side.b.len() == 1 {
        return None; // no subcarrier with a finite level
    }
    // The first breakpoint where f reaches the target; f(b_0) = 0 < target.
    let (mut lo, mut hi) = (0usize, side.b.len() - 1);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if reaches(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let (k, on) = state(hi);
    let n_free = on.n - k.n;
    let capped = Dd::prod(k.n as f64, p_max);
    if n_free == 0 {
        // Every member that is on is capped: the target is met at the previous breakpoint
        // (at +inf: the capped members' rate, to rounding, as `level_sorted`).
        if hi + 1 == side.b.len() && !meets(k.cap.value(), target) {
            return None;
        }
        return Some(capped.value());
    }
    let x = Dd::new(target, 0.0).sub(k.cap).add(on.log_u).sub(k.log_u);
    let l = (x.value() / n_free as f64).exp2();
    if !l.is_finite() {
        return None; // the level lies beyond the largest float
    }
    let l = l.clamp(side.b[hi - 1], side.b[hi]);
    let u_free = on.u.sub(k.u);
    let free = if u_free.hi.is_finite() {
        Dd::prod(n_free as f64, l).sub(u_free).value()
    } else {
        // Σ u overflowed (inverse gains near the largest float): sum the free members directly.
        (side.r_cap[hi]..side.r_on[hi])
            .map(|r| member[r] as f64 * (l - side.u[r]))
            .sum()
    };
    Some(capped.add_f(free.max(0.0)).value())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alloc::chain::tests::spread_gains;
    use crate::alloc::sweep::{Scratch, SortedSide};

    /// The split-by-split record of g[..len] (the reference: `SortedSide::solve`).
    fn reference(g: &[f64], len: usize, target: f64, p_max: f64) -> SideValue {
        let side = SortedSide::new(g, p_max);
        let gamma: Vec<bool> = (0..g.len()).map(|i| i < len).collect();
        side.solve(&gamma, true, target, p_max, &mut Scratch::default())
    }

    /// The chain against the reference on every prefix; `exact`: compare the totals too (else
    /// only the verdicts, and the total must be an achievable one, at most P_max per member).
    fn check(g: &[f64], target: f64, p_max: f64, exact: bool, what: &str) {
        let lens: Vec<usize> = (0..=g.len()).collect();
        let fast = waterfill_chain(g, &lens, target, p_max);
        for (&len, &(total, ok, short)) in lens.iter().zip(&fast) {
            let (t0, ok0, s0) = reference(g, len, target, p_max);
            assert_eq!(ok, ok0, "{what} len {len}");
            if exact {
                assert!(
                    total == t0 || (total - t0).abs() <= 1e-12 * t0.abs(),
                    "{what} len {len}: {total:e} vs {t0:e}"
                );
            } else {
                assert!(
                    (0.0..=p_max * len as f64).contains(&total),
                    "{what} len {len}"
                );
            }
            assert!((short - s0).abs() <= 1e-12 * (1.0 + s0), "{what} len {len}");
        }
    }

    #[test]
    fn the_chain_matches_the_split_by_split_path_on_every_subset() {
        for seed in 0..40u64 {
            let n = 1 + (seed as usize * 41) % 260;
            let spread = [1.0, 3.0, 8.0, 0.2][seed as usize % 4];
            let mut g = spread_gains(seed + 3100, n, spread);
            if n > 4 {
                g[1] = g[0]; // tied gains
                g[3] = g[2];
            }
            let p_max = [50.0, 1.0, 1e6, 1e-3][seed as usize % 4];
            let cap = super::super::waterfill::max_rate(&g, p_max);
            for share in [0.03, 0.3, 0.7, 0.95] {
                check(
                    &g,
                    share * cap,
                    p_max,
                    true,
                    &format!("seed {seed} share {share}"),
                );
            }
        }
    }

    #[test]
    fn extreme_gains_match_too() {
        // Caps below the ulp of the turn-on level (u + P_max rounds to u: the split-by-split
        // path records 0 W there, a power that misses the target, the chain P_max on each
        // member it needs, an achievable one; docs/model.md §6.4), inverse gains near the
        // largest float (Σ u overflows), gains whose 1/g overflows, huge gains.
        let sets: [(&[f64], f64); 5] = [
            (&[1e-20, 1e-20, 2e-20, 3e-20], 1e-10),
            (&[1e-308, 2e-308, 1.5e-308, 1.0], 1e300),
            (&[5e-324, 1e-310, 2.0, 0.5, 0.0], 50.0),
            (&[1e307, 1e300, 3.0, 1e-3], 50.0),
            (&[6e-309, 7e-309, 9e-309], 1e308),
        ];
        for (k, (g, p_max)) in sets.iter().enumerate() {
            let cap = super::super::waterfill::max_rate(g, *p_max);
            for share in [1e-6, 0.01, 0.5, 0.9, 1.0] {
                check(
                    g,
                    share * cap,
                    *p_max,
                    k != 0,
                    &format!("set {k} share {share}"),
                );
            }
        }
    }
}
