"""Plain-NumPy/SciPy references for the exact allocation core: every threshold split, the best of
them, the time-sharing (LP) relaxation and the Lagrange dual of problem (41).

Problem (41) (docs/model.md §6.2):

    min Σ_n P_n  s.t.  Σ_{n∈com} log2(1 + P_n c_n) ≥ C_min,  Σ_{n∈rad} log2(1 + P_n r_n) ≥ I_min,
                       0 ≤ P_n ≤ P_max,  each subcarrier in exactly one of com / rad,

with c = SINR_com and r = SINR_rad per watt. The functions below take such an instance as
``c, r`` ((N,) array_like of float ≥ 0), ``c_min, i_min`` (float ≥ 0, bit/s/Hz) and ``p_max``
(float > 0, W). Algorithm 2 (docs/model.md §6.4) puts n on communication iff
``c_n >= eta * r_n`` (evaluated exactly like that in floating point); each side is then
water-filled (Algorithm 3) with ``alloc_ref.waterfill``. Nothing here uses irslc, and the
methods are deliberately different from the core's: splits by brute-force evaluation on a
candidate set plus bisection on the bit patterns of η (no sorting argument), the relaxation by
``scipy.optimize.linprog`` (no greedy argument), the dual maximum by Brent's method on values
(the core bisects on supergradient signs).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog, minimize_scalar

try:
    from reference import alloc_ref as ref
    from reference.search_ref import golden_max
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import alloc_ref as ref
    from tests.reference.search_ref import golden_max

LN2 = np.log(2.0)
BIG = float(np.finfo(float).max)
NEIGHBOUR_ULPS = 2  # floating-point neighbours of each ratio taken as candidates, each side


def _gains(c, r):
    c, r = np.asarray(c, dtype=float), np.asarray(r, dtype=float)
    if c.ndim != 1 or c.shape != r.shape:
        raise ValueError("c and r must be 1-D arrays of the same length")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r))) or np.any(c < 0) or np.any(r < 0):
        raise ValueError("c and r must be finite and ≥ 0")
    return c, r


def _cap(g, p_max):
    """Per-subcarrier capacity at full power, log2(1 + P_max g) (the cap of Algorithm 3)."""
    return np.log1p(p_max * g) / LN2


# ---------------------------------------------------------------------------------------------
# 1. Every threshold split


def _bits(x: float) -> int:
    """Integer image of a non-negative double; monotone (order-preserving) on [+0, +inf]."""
    return int(np.array(x, dtype=np.float64).view(np.int64))


def _from_bits(i: int) -> float:
    return float(np.array(i, dtype=np.int64).view(np.float64))


def _threshold_splits(c, r):
    """`threshold_splits` plus the number of splits that only the gap bisection found."""
    c, r = _gains(c, r)

    def split(eta):
        with np.errstate(over="ignore"):  # fl(η r) = inf > c is the right answer
            return c >= eta * r  # Algorithm 2, verbatim

    # Candidate η: 0, each finite ratio c_n / r_n (r_n > 0) and its floating-point neighbours, a
    # value above the largest ratio, the largest double, and the mid-points of consecutive ones.
    pos = r > 0
    with np.errstate(over="ignore"):
        ratio = c[pos] / r[pos]
    ratio = ratio[np.isfinite(ratio)]
    cand = [np.zeros(1), ratio]
    lo = hi = ratio
    for _ in range(NEIGHBOUR_ULPS):
        lo, hi = np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)
        cand += [lo, hi]
    top = 4.0 * float(ratio.max()) + 1.0 if ratio.size else 1.0
    cand += [np.array([min(top, BIG), BIG])]
    cand = np.unique(np.concatenate(cand))
    cand = cand[(cand >= 0) & (cand <= BIG)]
    cand = np.unique(np.concatenate([cand, cand[:-1] / 2 + cand[1:] / 2]))

    # Evaluate every candidate; (η, split) in increasing η.
    found = [(float(e), split(e)) for e in cand]
    # Gap filling, which makes the list complete whatever the candidates: between consecutive
    # candidates a < b with split(a) ≠ split(b), bisect on the bit patterns for the last η with
    # split(a); the next double starts a new split (an intermediate one if ≠ split(b): counted).
    events = []  # (first η of a split, the split)
    missed = 0
    prev_eta, prev = found[0]
    events.append((prev_eta, prev))
    for eta_b, sb in found[1:]:
        while not np.array_equal(prev, sb):
            ia, ib = _bits(prev_eta), _bits(eta_b)  # split(a) = prev, split(b) ≠ prev
            while ib - ia > 1:
                m = (ia + ib) // 2
                if np.array_equal(split(_from_bits(m)), prev):
                    ia = m
                else:
                    ib = m
            prev_eta = _from_bits(ib)
            prev = split(prev_eta)
            events.append((prev_eta, prev))
            if not np.array_equal(prev, sb):
                missed += 1
        prev_eta = eta_b
    out = []
    for k, (eta_lo, g) in enumerate(events):
        eta_hi = np.nextafter(events[k + 1][0], 0.0) if k + 1 < len(events) else np.inf
        out.append((g, float(eta_lo), float(eta_hi)))
    return out, missed


def threshold_splits(c, r):
    """Every distinct split that Algorithm 2's test ``c >= eta * r`` gives for some η ∈ [0, ∞).

    Source: Algorithm 2 of the paper (docs/model.md §6.4): subcarrier n is on communication iff
    SINR_com,n ≥ η SINR_rad,n, here evaluated in floating point exactly as ``c >= eta * r``.

    Method (brute force, no sorting argument): the test is evaluated at the candidates 0, every
    finite ratio c_n / r_n with r_n > 0 and its floating-point neighbours (``NEIGHBOUR_ULPS`` each
    side, by ``np.nextafter``), a value above the largest ratio, the largest double, and the
    mid-points of consecutive sorted candidates; wherever two consecutive candidates give
    different splits, the exact boundary is found by bisection on the (order-preserving) integer
    images of the doubles, and any split strictly between them is picked up there too, so the
    list is complete and the intervals exact over the doubles.

    At most N + 1 splits: fl(η r_n) is non-decreasing in η (rounding is monotone), so the set
    {n : c_n ≥ fl(η r_n)} only shrinks as η grows; a shrinking subset of N elements changes at
    most N times, hence at most N + 1 distinct sets.

    Parameters
    ----------
    c, r : (N,) array_like of float ≥ 0, finite
        SINR_com and SINR_rad per watt.

    Returns
    -------
    list of (gamma, eta_lo, eta_hi)
        In increasing η (the communication set shrinking). ``gamma`` is the (N,) bool split
        (True = communication); it is produced by exactly the doubles η ∈ [eta_lo, eta_hi]
        (``eta_lo`` = 0 for the first, ``eta_hi`` = inf for the last, which holds for every
        finite η from ``eta_lo`` on).
    """
    return _threshold_splits(c, r)[0]


# ---------------------------------------------------------------------------------------------
# 2. The best threshold split


def exhaustive_threshold_min(c, r, c_min, i_min, p_max):
    """The least total power over all threshold splits (Algorithm 4 with the η grid made exact).

    Source: Algorithm 4 (docs/model.md §6.4) keeps the feasible η of least total; every η gives one of
    the splits of `threshold_splits`, so the minimum over all of them is the minimum over every
    possible η grid. Each split is water-filled on both sides with ``alloc_ref.allocate_split``
    (Algorithm 3: minimum power meeting the side's target, infeasible when
    Σ log2(1 + P_max g) over the side is below it).

    Returns
    -------
    best_total : float
        Least total power (W) of a feasible threshold split, ``inf`` if none is feasible.
    best_gamma : (N,) bool array or None
        Its split (the smallest-η one on ties).
    feasible_any : bool
        Whether any threshold split is feasible.
    """
    c, r = _gains(c, r)
    best_total, best_gamma = np.inf, None
    for gamma, _, _ in threshold_splits(c, r):
        _, pc, pr, ok = ref.allocate_split(c, r, gamma, c_min, i_min, p_max)
        if ok and pc + pr < best_total:
            best_total, best_gamma = pc + pr, gamma.copy()
    return float(best_total), best_gamma, best_gamma is not None


# ---------------------------------------------------------------------------------------------
# 3. The time-sharing relaxation


def _lp_best_com(c, r, i_min, p_max):
    """max Σ θ_n cap_c,n s.t. Σ (1 − θ_n) cap_r,n ≥ I_min, θ ∈ [0, 1]^N; −inf if infeasible."""
    cap_c, cap_r = _cap(c, p_max), _cap(r, p_max)
    if i_min <= 0:
        return float(cap_c.sum())
    if cap_r.sum() < i_min:
        return -np.inf
    res = linprog(
        -cap_c,
        A_ub=cap_r[None, :],
        b_ub=[cap_r.sum() - i_min],
        bounds=[(0.0, 1.0)] * c.size,
        method="highs",
    )
    if res.status != 0:  # pragma: no cover - the LP is feasible (θ = 0) and bounded
        raise RuntimeError(f"linprog failed: {res.message}")
    return float(-res.fun)


def lp_relaxation_feasible(c, r, c_min, i_min, p_max):
    """Whether the targets can be met when each subcarrier may be time-shared between the sides.

    The relaxation of (41): θ_n ∈ [0, 1] is the share of subcarrier n on communication,
    Σ_n θ_n cap_c,n ≥ C_min and Σ_n (1 − θ_n) cap_r,n ≥ I_min, cap = log2(1 + P_max g) (the
    most each subcarrier can carry, docs/model.md §6.2). Solved as the LP max Σ θ_n cap_c,n subject
    to the sensing constraint, by ``scipy.optimize.linprog`` (HiGHS); feasible iff that maximum
    is ≥ C_min (and Σ cap_r ≥ I_min). No greedy or sorting argument is used.

    Meaning for the dual: with h(λ) = λ_c C_min + λ_r I_min − Σ_n max(λ_c cap_c,n, λ_r cap_r,n),
    the dual function satisfies h(λ) ≤ D(λ) ≤ h(λ) + N P_max, because
    −λ cap(g) ≤ v(λ, g) ≤ P_max − λ cap(g). By Farkas' lemma (LP duality) this LP is infeasible
    iff h(λ) > 0 for some λ ≥ 0, and h is positively homogeneous, so the Lagrange dual of (41) is
    unbounded above exactly when this LP is infeasible (D grows linearly along that ray).

    Returns
    -------
    bool
    """
    c, r = _gains(c, r)
    return bool(_lp_best_com(c, r, i_min, p_max) >= c_min)


# ---------------------------------------------------------------------------------------------
# 4. The dual function


def _v(lam, g, inv_g, p_max):
    """v(λ, g) = min_{0≤P≤P_max} P − λ log2(1 + P g) at P = clip(λ/ln2 − 1/g, 0, P_max)."""
    p = lam / LN2 - inv_g
    np.maximum(p, 0.0, out=p)
    np.minimum(p, p_max, out=p)
    q = np.log1p(p * g)
    q *= lam / LN2
    p -= q
    return p


def _inv(g):
    with np.errstate(divide="ignore"):
        return np.where(g > 0, 1.0 / np.where(g > 0, g, 1.0), np.inf)


def dual_function(c, r, c_min, i_min, p_max, lam_c, lam_r):
    """The Lagrange dual function D(λ_c, λ_r) of problem (41).

    Relaxing both rate constraints with multipliers λ_c, λ_r ≥ 0 (W per bit/s/Hz), the
    Lagrangian separates per subcarrier, and each subcarrier takes the cheaper side:

        D(λ_c, λ_r) = λ_c C_min + λ_r I_min + Σ_n min(v(λ_c, c_n), v(λ_r, r_n)),
        v(λ, g) = min_{0 ≤ P ≤ P_max} P − λ log2(1 + P g).

    The inner minimum is attained at P = clip(λ/ln2 − 1/g, 0, P_max) (stationarity
    1 − λ g / (ln2 (1 + P g)) = 0, then projection onto the box, the function being convex in P);
    v = 0 when g = 0 or λ = 0. D is concave (a minimum of affine functions of λ) and, by weak
    duality, D(λ) ≤ the optimum of (41) for every λ ≥ 0 (docs/model.md, ``irslc.dual_bound``).

    Parameters
    ----------
    c, r, c_min, i_min, p_max
        The instance of (41) (module docstring).
    lam_c, lam_r : float ≥ 0

    Returns
    -------
    float
    """
    c, r = _gains(c, r)
    vc = _v(float(lam_c), c, _inv(c), p_max)
    vr = _v(float(lam_r), r, _inv(r), p_max)
    return float(lam_c * c_min + lam_r * i_min + np.sum(np.minimum(vc, vr)))


# ---------------------------------------------------------------------------------------------
# 5. Its maximum


_GRID = 16  # intervals of the vectorised grids of the inner search


def _bracket(f, x, d):
    """A triple a ≤ m ≤ b in [0, ∞) with f(m) ≥ f(a), f(m) ≥ f(b) for the concave scalar f.

    Grows the triple x − d, x, x + d (doubling the step toward the better side); by concavity
    the maximum is then in [a, b]. If the left end reaches 0 with f(0) > f(m), m is halved until
    f(m) ≥ f(0) (a maximum at 0 itself ends with m at the smallest normal double).
    """
    m, fm = x, f(x)
    a = max(m - d, 0.0)
    b = m + d
    fa, fb = f(a), f(b)
    for _ in range(2100):
        if fb > fm:
            a, fa, m, fm = m, fm, b, fb
            d *= 2.0
            b = m + d
            fb = f(b)
        elif fa > fm:
            if a == 0.0:
                while fa > fm and m > np.finfo(float).tiny:
                    b, fb = m, fm
                    m = 0.5 * m
                    fm = f(m)
                return a, m, b
            b, fb, m, fm = m, fm, a, fa
            d *= 2.0
            a = max(m - d, 0.0)
            fa = f(a)
        else:
            return a, m, b
    raise RuntimeError("no maximum found: the function grows without bound")


def _golden_max(f, a, b, tol):
    """The maximum (x, f(x)) of the concave scalar f on [a, b], to width tol (golden section).

    ``search_ref.golden_max`` shrinks the bracket (values only, so the kinks of D do not
    matter); the end point 0 is compared at the end (a maximum at 0).
    """
    tol = max(tol, 8.0 * np.finfo(float).eps * max(abs(a), abs(b)))
    a, b, (x1, f1), (x2, f2) = golden_max(f, a, b, tol=tol)
    best = (x1, f1) if f1 >= f2 else (x2, f2)
    if a == 0.0:
        f0 = f(0.0)
        if f0 >= best[1]:
            best = (0.0, f0)
    return best


def _grid_bracket(F, x, d, k=_GRID):
    """[a, b] holding a maximiser of the concave vectorised F on [0, ∞), from the grid x ± d.

    On a sorted grid the maximiser of a concave function lies between the neighbours of the
    best grid point; while the best point is an end of the grid (other than 0) the grid is
    re-centred there and widened k times.
    """
    for _ in range(400):
        lo, hi = max(x - d, 0.0), x + d
        xs = np.linspace(lo, hi, k + 1)
        j = int(np.argmax(F(xs)))
        if j == k:
            x, d = hi, d * k
        elif j == 0 and lo > 0.0:
            x, d = lo, d * k
        else:
            return float(xs[max(j - 1, 0)]), float(xs[min(j + 1, k)])
    raise RuntimeError("no maximum found: the function grows without bound")


def _zoom_max(F, a, b, tol, k=_GRID):
    """Maximum of the concave vectorised F on [a, b]: grids of k + 1 points, each zoomed to the
    two cells around its best point (the same neighbour rule as `_grid_bracket`), until the
    width is ≤ tol or rounding stops the shrinking. Returns (x, F(x))."""
    while True:
        xs = np.linspace(a, b, k + 1)
        fs = F(xs)
        j = int(np.argmax(fs))
        na, nb = float(xs[max(j - 1, 0)]), float(xs[min(j + 1, k)])
        if b - a <= tol or (na <= a and nb >= b):
            return float(xs[j]), float(fs[j])
        a, b = na, nb


def _polish(D, lc, lr, val, sc, sr, directions=24):
    """Pattern search on D around (lc, lr): all 24 directions at once, the best improving one
    taken (and the step doubled), else the step divided by 4, from 1e-6 down to 1e-17 of the
    multipliers' scales; it ends only when no direction improves at any of those steps."""
    ang = 2 * np.pi * np.arange(directions) / directions
    dc, dr = np.cos(ang) * sc, np.sin(ang) * sr
    step = 1e-6
    while step > 1e-17:
        a = np.maximum(lc + step * dc, 0.0)
        b = np.maximum(lr + step * dr, 0.0)
        fv = D(a, b)
        j = int(np.argmax(fv))
        if fv[j] > val:
            lc, lr, val = float(a[j]), float(b[j]), float(fv[j])
            step = min(2.0 * step, 1e-6)
        else:
            step /= 4.0
    return lc, lr


def dual_max(c, r, c_min, i_min, p_max, rel_tol=1e-12):
    """max_{λ ≥ 0} D(λ_c, λ_r), by a nested search on values, then a 2-D pattern polish.

    D (see `dual_function`) is jointly concave, so φ(λ_c) = max_{λ_r ≥ 0} D(λ_c, λ_r) is
    concave too (partial maximisation). Both levels use values only — so the kinks of D, where
    a subcarrier changes side, do not matter — and bracketing rules that are exact for concave
    functions (the core bisects on supergradient signs instead):

    * outer, φ: a triple a < m < b with φ(m) ≥ φ(a), φ(b), grown from the scale
      ln2 (P_max / 50 + median 1/c) (`_bracket`), then Brent's method,
      ``scipy.optimize.minimize_scalar(method="brent", bracket=(a, m, b), tol=rel_tol)``
      (its stopping rule is rel_tol |x| + 1e-11 absolute; golden section if the triple ties);
    * inner, λ_r: grids of 17 points evaluated at once, each zoomed to the two cells around its
      best point — the maximiser of a concave function lies between the neighbours of the best
      point of any sorted grid (`_grid_bracket`, `_zoom_max`) — down to a width of rel_tol
      times the scale, warm-started from the previous inner maximiser with a window
      proportional to the move of λ_c (the bracket is verified, so warm starting cannot lose
      the maximum).

    A zero target makes D non-increasing in its multiplier (v is non-increasing in λ), which is
    then 0. A final pattern search (`_polish`) ends only when no direction improves the value.
    By weak duality the result is ≤ the optimum of (41), in particular ≤
    `exhaustive_threshold_min`. Not ``method="bounded"``: its stopping rule has a relative
    floor √ε |x| ≈ 1.5e-8 |x| — at a kink of D a value error of order 1e-8 relative.

    Parameters
    ----------
    c, r, c_min, i_min, p_max
        The instance of (41) (module docstring).
    rel_tol : float
        Width of the final brackets relative to the multipliers' scales.

    Returns
    -------
    value, lam_c, lam_r : float
        ``value`` = `dual_function` at (lam_c, lam_r).

    Raises
    ------
    ValueError
        If the time-sharing relaxation is infeasible (`lp_relaxation_feasible`): D is then
        unbounded above.
    """
    c, r = _gains(c, r)
    if not lp_relaxation_feasible(c, r, c_min, i_min, p_max):
        raise ValueError("the LP relaxation is infeasible: the dual is unbounded above")
    inv_c, inv_r = _inv(c), _inv(r)

    def scale(g, inv):
        return LN2 * (0.02 * p_max + (float(np.median(inv[g > 0])) if np.any(g > 0) else 0.0))

    s_c, s_r = scale(c, inv_c), scale(r, inv_r)
    memo = {}
    warm = [s_r, None]  # last inner maximiser, last λ_c

    def inner(lc):
        vc = _v(lc, c, inv_c, p_max)
        base = lc * c_min

        def psi(lrs):
            v = np.minimum(vc, _v(lrs[:, None], r, inv_r, p_max)).sum(axis=1)
            return base + lrs * i_min + v

        if i_min <= 0:
            lr, val = 0.0, float(psi(np.zeros(1))[0])
        else:
            x, last = warm
            if last is None:
                d = 0.5 * x
            else:  # a window proportional to the relative move of λ_c
                d = x * min(0.5, max(16.0 * abs(lc - last) / max(lc, last, 1e-12 * s_c), 1e-12))
            a, b = _grid_bracket(psi, x, max(d, 1e-12 * s_r))
            lr, val = _zoom_max(psi, a, b, rel_tol * max(s_r, x))
            warm[:] = [max(lr, 1e-12 * s_r), lc]
        memo[lc] = lr
        return lr, val

    def phi(lc):
        return inner(lc)[1]

    if c_min <= 0:
        lc = 0.0
        lr = inner(0.0)[0]
    else:
        a, m, b = _bracket(phi, s_c, 0.5 * s_c)
        try:  # Brent (parabolic steps, golden-section fallback) on the triple, values only
            res = minimize_scalar(lambda x: -phi(x), bracket=(a, m, b), method="brent", tol=rel_tol)
            lc = float(res.x)
        except ValueError:  # a tie in the triple (or a maximum at 0): golden section
            lc = _golden_max(phi, a, b, rel_tol * max(s_c, b))[0]
        lr = memo[lc] if lc in memo else inner(lc)[0]

    def dual_many(a, b):
        v = np.minimum(_v(a[:, None], c, inv_c, p_max), _v(b[:, None], r, inv_r, p_max))
        return a * c_min + b * i_min + v.sum(axis=1)

    val = float(dual_many(np.array([lc]), np.array([lr]))[0])
    lc, lr = _polish(dual_many, lc, lr, val, max(lc, 1e-3 * s_c), max(lr, 1e-3 * s_r))
    return dual_function(c, r, c_min, i_min, p_max, lc, lr), lc, lr


# ---------------------------------------------------------------------------------------------
# 6. Random instances


def random_instance(rng: np.random.Generator, n: int = ref.N):
    """A random instance of (41) with the gain spread of the paper preset.

    Gains (docs/model.md, calibration of the ``paper`` preset: SINR_com/SINR_rad spans about
    10^1.5–10^4.3, SINR_rad has median ≈ 1.7 per watt): r_n = ρ · U[0.5, 10] per watt (the
    spread of ``alloc_ref.instance``) with a common factor ρ = 10^U[−1, −0.2] per instance
    (median of r ≈ 1.3 per watt); c_n = κ · 10^U[1, 4] per watt with κ = 10^U[−0.5, 0.5] per
    instance (ratios ≈ 10^0.9–10^4.4). Targets: the preset's C_min = 200, I_min = 550 on a third
    of the draws, otherwise C_min ~ U[10, 400], I_min ~ U[50, 800]; P_max = 50 W (preset).
    Over 2000 draws at N = 128 (seed 2026): 86.9 % have a feasible threshold split, 1.3 % are
    infeasible for every threshold split but feasible in the time-sharing relaxation, and
    11.8 % are infeasible in the relaxation too.

    Parameters
    ----------
    rng : numpy.random.Generator
    n : int, number of subcarriers

    Returns
    -------
    c, r : (n,) arrays; c_min, i_min, p_max : float
    """
    kappa = 10.0 ** rng.uniform(-0.5, 0.5)
    rho = 10.0 ** rng.uniform(-1.0, -0.2)
    c = kappa * 10.0 ** rng.uniform(1.0, 4.0, n)
    r = rho * rng.uniform(0.5, 10.0, n)
    if rng.random() < 1.0 / 3.0:
        c_min, i_min = 200.0, 550.0
    else:
        c_min, i_min = float(rng.uniform(10.0, 400.0)), float(rng.uniform(50.0, 800.0))
    return c, r, c_min, i_min, ref.P_MAX


__all__ = [
    "dual_function",
    "dual_max",
    "exhaustive_threshold_min",
    "lp_relaxation_feasible",
    "random_instance",
    "threshold_splits",
]
