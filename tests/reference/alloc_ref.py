"""Plain-NumPy reference (oracle) for the allocation kernels, written from docs/model.md §6 alone.

Source of every formula: docs/model.md §6.2 (problem 41), §§6.3–6.4 (Algorithm 2: γ_n = 1 iff
SINR_com,n ≥ η SINR_rad,n; Algorithm 3: P_n = clip(λ − 1/g_n, 0, P_max) with λ such that the
rate constraint holds with equality; "uniform power" = the smallest equal power on the subset
that meets the target; Algorithm 4: keep the feasible η of least total). The water level is found
by plain bisection on λ, not by the sorted closed form the core uses, so the two share no code
path. Everything here is deliberately simple: it is a check, not a product.
"""

from __future__ import annotations

import numpy as np

LN2 = np.log(2.0)


def sum_rate(g: np.ndarray, p: np.ndarray) -> float:
    """Σ log2(1 + P_n g_n), bit/s/Hz."""
    return float(np.sum(np.log1p(p * g)) / LN2)


def waterfill(g, target, p_max, iterations=200):
    """Inverse water-filling by bisection on λ; returns (power, level, feasible).

    Infeasible (target above Σ log2(1 + P_max g)): P_max wherever g > 0, level = inf.
    """
    g = np.asarray(g, dtype=float)
    if target == 0:
        return np.zeros_like(g), 0.0, True
    if sum_rate(g, np.where(g > 0, p_max, 0.0)) < target:
        return np.where(g > 0, p_max, 0.0), np.inf, False
    pos = g > 0
    inv = 1.0 / g[pos]
    lo, hi = inv.min(), inv.max() + p_max
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if sum_rate(g[pos], np.clip(mid - inv, 0.0, p_max)) >= target:
            hi = mid
        else:
            lo = mid
    power = np.zeros_like(g)
    power[pos] = np.clip(hi - inv, 0.0, p_max)
    return power, hi, True


def uniform(g, target, p_max, iterations=200):
    """The smallest equal power p ≤ P_max on every subcarrier with Σ log2(1 + p g) ≥ target."""
    g = np.asarray(g, dtype=float)
    if target == 0:
        return np.zeros_like(g), 0.0, True
    if sum_rate(g, np.full_like(g, p_max)) < target:
        return np.full_like(g, p_max), np.inf, False
    lo, hi = 0.0, float(p_max)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if sum_rate(g, np.full_like(g, mid)) >= target:
            hi = mid
        else:
            lo = mid
    return np.full_like(g, hi), hi, True


def allocate_split(sinr_com, sinr_rad, gamma, c_min, i_min, p_max, power="waterfill"):
    """Algorithm 3 on a split; returns (power (N,), p_com, p_rad, feasible)."""
    solve = waterfill if power == "waterfill" else uniform
    sinr_com, sinr_rad = np.asarray(sinr_com, float), np.asarray(sinr_rad, float)
    gamma = np.asarray(gamma, bool)
    pc, _, okc = solve(sinr_com[gamma], c_min, p_max)
    pr, _, okr = solve(sinr_rad[~gamma], i_min, p_max)
    p = np.zeros(sinr_com.shape)
    p[gamma], p[~gamma] = pc, pr
    return p, float(pc.sum()), float(pr.sum()), okc and okr


def minimize_energy(sinr_com, sinr_rad, etas, c_min, i_min, p_max, power="waterfill"):
    """Algorithm 4; returns (totals per η with NaN where infeasible, best index or None)."""
    sinr_com, sinr_rad = np.asarray(sinr_com, float), np.asarray(sinr_rad, float)
    totals = np.full(len(etas), np.nan)
    for k, eta in enumerate(etas):
        gamma = sinr_com >= eta * sinr_rad
        _, pc, pr, ok = allocate_split(sinr_com, sinr_rad, gamma, c_min, i_min, p_max, power)
        if ok:
            totals[k] = pc + pr
    best = None if np.all(np.isnan(totals)) else int(np.nanargmin(totals))
    return totals, best


def minimize_energy_batched(sinr_com, sinr_rad, etas, c_min, i_min, p_max, iterations=64):
    """Algorithm 4 with water-filling, bisection vectorised over the whole η grid at once.

    The fastest plain-NumPy form of the sweep (all K subsets of a side as one (K, N) array);
    used only by the benchmark, as the strongest NumPy competitor.
    """
    sc, sr = np.asarray(sinr_com, float), np.asarray(sinr_rad, float)
    etas = np.asarray(etas, float)
    gamma = sc[None, :] >= etas[:, None] * sr[None, :]
    total = np.zeros(len(etas))
    ok = np.ones(len(etas), bool)
    for g, mask, target in ((sc, gamma, c_min), (sr, ~gamma, i_min)):
        gm = np.where(mask, g[None, :], 0.0)
        cap = np.log1p(p_max * gm).sum(axis=1) / LN2
        ok &= cap >= target
        with np.errstate(divide="ignore"):
            inv = np.where(gm > 0, 1.0 / gm, np.inf)
        lo = np.min(inv, axis=1)
        hi = np.max(np.where(np.isfinite(inv), inv, 0.0), axis=1) + p_max
        lo = np.where(np.isfinite(lo), lo, 0.0)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            r = np.log1p(np.clip(mid[:, None] - inv, 0.0, p_max) * gm).sum(axis=1) / LN2
            up = r >= target
            hi = np.where(up, mid, hi)
            lo = np.where(up, lo, mid)
        p = np.clip(hi[:, None] - inv, 0.0, p_max)
        total += np.where(target > 0, p.sum(axis=1), 0.0)
    return np.where(ok, total, np.nan)


# ---------------------------------------------------------------------------------------------
# Test instances and the KKT check (shared by tests/test_allocate*.py)

N = 128
P_MAX = 50.0
ETAS = np.geomspace(0.02, 50.0, 100)


def instance(rng: np.random.Generator, n: int = N):
    """Realistic magnitudes (the brief): SINR_com per watt log-uniform on [0.1, 100],
    SINR_rad per watt uniform on [0.5, 10]."""
    sc = 10.0 ** rng.uniform(-1.0, 2.0, n)
    sr = rng.uniform(0.5, 10.0, n)
    return sc, sr


def targets(rng: np.random.Generator):
    """C_min ~ U[100, 300], I_min ~ U[100, 600] bit/s/Hz: feasible, not trivial, at N = 128."""
    return float(rng.uniform(100.0, 300.0)), float(rng.uniform(100.0, 600.0))


def rate(g, p):
    return float(np.sum(np.log1p(np.asarray(p) * np.asarray(g))) / LN2)


def check_kkt(g, power, level, target, p_max, rel=1e-9):
    """KKT of min Σ P s.t. Σ log2(1 + P g) ≥ R, 0 ≤ P ≤ P_max, with λ = μ / ln 2.

    Stationarity residual r_n = 1 − λ g_n / (1 + P_n g_n) (∂L/∂P_n divided by 1):
    r_n = 0 on free subcarriers, r_n ≥ 0 at P_n = 0 (the multiplier of P ≥ 0 is r_n ≥ 0),
    r_n ≤ 0 at P_n = P_max (the cap's multiplier is −r_n ≥ 0); complementary slackness is the
    case split itself; the rate constraint is active whenever the optimum is positive.
    Returns a list of violations (empty = KKT holds to `rel`; the rate check adds an absolute
    floor of 16 N ε bits for the rounding of the log2 sum).
    """
    g, power = np.asarray(g, float), np.asarray(power, float)
    bad = []
    if np.any(power < 0) or np.any(power > p_max):
        bad.append("power outside [0, P_max]")
    if target == 0:
        if np.any(power != 0):
            bad.append("zero target but positive power")
        return bad
    if not (np.isfinite(level) and level > 0):
        return [*bad, f"level {level}"]
    if np.any(power[g == 0] != 0):
        bad.append("power on a zero-gain subcarrier")
    pos = g > 0
    gp, pp = g[pos], power[pos]
    r = 1.0 - level * gp / (1.0 + pp * gp)
    free = (pp > 0) & (pp < p_max)
    if np.any(np.abs(r[free]) > rel):
        bad.append(f"stationarity {np.max(np.abs(r[free]))}")
    if np.any(r[pp == 0] < -rel):
        bad.append(f"zero with negative multiplier {np.min(r[pp == 0])}")
    if np.any(r[pp == p_max] > rel):
        bad.append(f"cap with negative multiplier {np.max(r[pp == p_max])}")
    # The level seen by every free subcarrier is the same λ (independent of the reported one).
    lam = pp[free] + 1.0 / gp[free]
    if lam.size and np.ptp(lam) > rel * lam.max():
        bad.append(f"free subcarriers see different levels, spread {np.ptp(lam) / lam.max()}")
    achieved = rate(g, power)
    # Each log2 term carries an absolute rounding error of a few ulps whatever the target, so
    # the floor scales with size and machine epsilon (it matters only for targets ~1e-6 bits).
    if abs(achieved - target) > rel * target + 16 * g.size * np.finfo(float).eps:
        bad.append(f"rate constraint not active: {achieved} vs {target}")
    return bad
