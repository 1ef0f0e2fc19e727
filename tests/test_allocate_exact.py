"""Issue 9: the exact Algorithm 4 (every distinct η-split, docs/model.md §6.4) and an honest dual
bound (docs/model.md §6.7), checked against the independent references of
``tests/reference/alloc_exact_ref.py`` (brute-force split enumeration, SciPy's ``linprog`` for the
LP relaxation, nested Brent for the dual maximum) on fresh random instances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irslc.allocation import allocate, dual_bound, minimize_energy, raca

try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import alloc_exact_ref as xref
    from reference import alloc_ref as ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import alloc_exact_ref as xref
    from tests.reference import alloc_ref as ref


def _kw(c_min, i_min, p_max):
    return {"c_min": c_min, "i_min": i_min, "p_max": p_max}


def _threshold_best(c, r, c_min, i_min, p_max):
    """Least feasible total over the reference's enumeration of threshold splits, each powered by
    the package's water-filling on that explicit split (so only the enumeration is compared)."""
    best, feasible_any = np.inf, False
    for gamma, _, _ in xref.threshold_splits(c, r):
        a = allocate(c, r, subcarriers=gamma, **_kw(c_min, i_min, p_max))
        if a.feasible:
            feasible_any = True
            best = min(best, a.total)
    return best, feasible_any


def test_exact_sweep_equals_the_threshold_minimum(seed):
    """400 instances here (the closing note of issue 9 reports the 2000-instance run)."""
    rng = np.random.default_rng(seed + 9)
    missed, feasible = 0, 0
    for _ in range(400):
        c, r, c_min, i_min, p_max = xref.random_instance(rng)
        s = minimize_energy(c, r, **_kw(c_min, i_min, p_max))
        best, any_ok = _threshold_best(c, r, c_min, i_min, p_max)
        assert len(s.etas) <= len(c) + 1
        if any_ok:
            feasible += 1
            if not s.best.feasible:
                missed += 1
                continue
            assert s.best.feasible
            assert s.best.total == pytest.approx(best, rel=1e-9)
        else:
            assert not s.best.feasible
    assert missed == 0
    assert feasible >= 100  # the generator yields a fair share of feasible instances


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 40),
    seed=st.integers(0, 2**32 - 1),
    c_frac=st.floats(0.0, 0.9),
    i_frac=st.floats(0.0, 0.9),
)
def test_exact_sweep_equals_an_independent_exhaustive_minimum(n, seed, c_frac, i_frac):
    """Hypothesis: random gains (with ties and zeros) and targets; the reference enumerates the
    threshold splits and water-fills them by its own bisection — no code shared with the core."""
    rng = np.random.default_rng(seed)
    c = 10 ** rng.uniform(0, 4, n)
    r = rng.uniform(0.5, 10, n)
    if n > 3:
        c[1] = 3.0 * r[1]
        c[2] = 3.0 * r[2]  # a tie in the ratio
        r[3] = 0.0  # never leaves communication
    p_max = 50.0
    cap_c = np.log1p(p_max * c).sum() / np.log(2)
    cap_r = np.log1p(p_max * r).sum() / np.log(2)
    c_min, i_min = c_frac * cap_c, i_frac * cap_r
    s = minimize_energy(c, r, **_kw(c_min, i_min, p_max))
    best, gamma, any_ok = xref.exhaustive_threshold_min(c, r, c_min, i_min, p_max)
    assert (s.best.feasible) == any_ok
    if any_ok:
        assert s.best.total == pytest.approx(best, rel=1e-9)


def test_intervals_cover_every_eta_and_name_the_split(rng):
    c, r, c_min, i_min, p_max = xref.random_instance(rng)
    s = minimize_energy(c, r, **_kw(c_min, i_min, p_max))
    ref_splits = xref.threshold_splits(c, r)
    assert len(s.etas) == len(ref_splits)
    assert s.eta_lo[0] == 0.0 and s.eta_hi[-1] == np.inf
    np.testing.assert_array_equal(np.nextafter(s.eta_hi[:-1], np.inf), s.eta_lo[1:])
    assert np.all((s.eta_lo <= s.etas) & (s.etas <= s.eta_hi))
    assert np.all(np.diff(s.n_com) < 0)  # nested, each split distinct
    for k in range(len(s.etas)):
        for eta in {s.eta_lo[k], s.etas[k], min(s.eta_hi[k], 1e300)}:
            assert int(np.count_nonzero(c >= eta * r)) == s.n_com[k]
    if s.best.feasible:
        lo, hi = s.best_eta_interval
        assert lo <= s.best_eta <= hi
        a = allocate(c, r, eta=s.best_eta, **_kw(c_min, i_min, p_max))
        assert a.feasible and a.total == pytest.approx(s.best.total, rel=1e-12)


def test_exact_sweep_never_worse_than_the_preset_grid(rng):
    """The 200-point grid only samples the splits: it is never better, and often worse."""
    etas = np.geomspace(1.0, 1e7, 200)
    worse = 0
    for _ in range(200):
        c, r, c_min, i_min, p_max = xref.random_instance(rng)
        ex = minimize_energy(c, r, **_kw(c_min, i_min, p_max))
        grid = minimize_energy(c, r, etas=etas, **_kw(c_min, i_min, p_max))
        if grid.best.feasible:
            assert ex.best.feasible
            assert ex.best.total <= grid.best.total * (1 + 1e-12)
            worse += ex.best.total < grid.best.total * (1 - 1e-9)
    assert worse > 0


def test_raca1_is_exact_too_and_algorithm4_beats_it(rng):
    for _ in range(20):
        c, r, c_min, i_min, p_max = xref.random_instance(rng)
        kw = _kw(c_min, i_min, p_max)
        s = minimize_energy(c, r, **kw)
        r1 = raca("RACA1", c, r, **kw)
        u = minimize_energy(c, r, power="uniform", **kw)
        assert r1.eta == u.best_eta
        if s.best.feasible and u.best.feasible:
            assert s.best.total <= u.best.total * (1 + 1e-12)


def test_user_grid_still_available_and_reports_intervals():
    c, r = ref.instance(np.random.default_rng(3))
    s = minimize_energy(c, r, etas=ref.ETAS, c_min=200.0, i_min=300.0, p_max=ref.P_MAX)
    np.testing.assert_array_equal(s.etas, ref.ETAS)
    assert np.all((s.eta_lo <= s.etas) & (s.etas <= s.eta_hi))


# ---------------------------------------------------------------------------------------------
# The dual bound


def test_dual_reports_every_lp_infeasible_instance(seed):
    rng = np.random.default_rng(seed + 91)
    infeasible = 0
    for _ in range(800):
        c, r, c_min, i_min, p_max = xref.random_instance(rng)
        d = dual_bound(c, r, **_kw(c_min, i_min, p_max))
        if xref.lp_relaxation_feasible(c, r, c_min, i_min, p_max):
            assert d.converged and d.status == "optimal" and np.isfinite(d.lower), d.message
        else:
            infeasible += 1
            assert not d.converged and d.status == "infeasible" and d.lower == np.inf
            assert "infeasible" in d.message
            assert not d.allocation.feasible
    assert infeasible >= 10


def test_jointly_infeasible_but_each_side_alone_feasible():
    """The landed code said converged=True here: each target fits the whole band, not both."""
    g = np.full(8, 1 / 50)  # 1 bit per subcarrier at P_max on either side
    d = dual_bound(g, g, c_min=5.0, i_min=4.0, p_max=50.0)
    assert not d.converged and d.lower == np.inf and d.status == "infeasible"
    ok = dual_bound(g, g, c_min=4.5, i_min=3.5, p_max=50.0)
    assert ok.converged and np.isfinite(ok.lower)


def test_dual_maximum_matches_an_independent_maximiser(seed):
    """250 instances here (the closing note of issue 9 reports the 1000-instance run)."""
    rng = np.random.default_rng(seed + 92)
    worst, checked = 0.0, 0
    while checked < 250:
        c, r, c_min, i_min, p_max = xref.random_instance(rng)
        if not xref.lp_relaxation_feasible(c, r, c_min, i_min, p_max):
            continue
        d = dual_bound(c, r, **_kw(c_min, i_min, p_max))
        value, _, _ = xref.dual_max(c, r, c_min, i_min, p_max)
        # lower is max D less a rounding allowance, so it may sit a hair below the maximiser.
        rel = (value - d.lower) / max(abs(value), 1e-300)
        worst = max(worst, rel)
        assert rel <= 1e-6, (checked, d.lower, value)
        # and it is no higher than the dual function allows (it is a value of D).
        assert d.lower <= value * (1 + 1e-9) + 1e-12
        checked += 1
    print(f"dual max vs independent maximiser: worst relative shortfall {worst:.2e}")
