"""Optimality of the one-subset solvers: KKT on >= 1000 random instances, bisection vs exact.

Instances: hypothesis (600 examples) plus a seeded loop (500), each solved by the exact sorted
algorithm and by bisection; both must satisfy the KKT conditions of
min Σ P s.t. Σ log2(1 + P g) ≥ R, 0 ≤ P ≤ P_max to 1e-9 relative and agree to 1e-9 relative.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irslc import _core

try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import alloc_ref as ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import alloc_ref as ref


def _solve_both(g, target, p_max):
    g = np.ascontiguousarray(g, dtype=np.float64)
    e = _core.alloc_subset(g, target, p_max, "exact")
    b = _core.alloc_subset(g, target, p_max, "bisection")
    return g, e, b


def _check_instance(g, target, p_max):
    g, e, b = _solve_both(g, target, p_max)
    cap = float(np.sum(np.log1p(p_max * g)) / np.log(2.0))
    assert e.feasible == b.feasible
    if cap >= target * (1 + 1e-12):
        assert e.feasible
    if cap < target * (1 - 1e-12):
        assert not e.feasible
    if not e.feasible:
        return
    for name, out in (("exact", e), ("bisection", b)):
        bad = ref.check_kkt(g, out.power, out.level, target, p_max)
        assert not bad, f"{name}: {bad}"
        floor = 16 * g.size * np.finfo(float).eps  # absolute rounding of a log2 sum, bits
        assert out.achieved >= target * (1 - 1e-12)
        assert ref.rate(g, out.power) >= target * (1 - 1e-12) - floor
        assert out.total == pytest.approx(out.power.sum(), rel=1e-14, abs=0)
    # P_n = λ − 1/g_n is formed at the scale of λ: an absolute floor of 8 N ε λ (W) covers the
    # cancellation when the optimum is tiny (targets ~1e-6 bits); it is ~1e-13 W otherwise.
    floor = 8 * g.size * np.finfo(float).eps * e.level
    assert abs(e.total - b.total) <= 1e-9 * e.total + floor
    # Per subcarrier, relative to the allocation's scale: near the capacity one free subcarrier
    # carries dP/dR = λ ln 2 (W per bit), so rounding of the rate sum moves it by ~1e-9 W.
    np.testing.assert_allclose(b.power, e.power, rtol=0, atol=1e-9 * e.power.max() + floor)


gains = st.lists(
    st.one_of(
        st.floats(-4.0, 4.0).map(lambda x: 10.0**x),
        st.just(0.0),
        st.sampled_from([1.0, 2.0]),  # ties
    ),
    min_size=1,
    max_size=160,
)


@settings(max_examples=600, deadline=None)
@given(g=gains, frac=st.floats(1e-6, 1.0), p_max=st.floats(0.01, 200.0))
def test_kkt_and_agreement_hypothesis(g, frac, p_max):
    g = np.array(g)
    cap = float(np.sum(np.log1p(p_max * g)) / np.log(2.0))
    if cap == 0:
        return
    _check_instance(g, frac * cap, p_max)


def test_kkt_and_agreement_seeded():
    rng = np.random.default_rng(20261214)
    for k in range(500):
        n = int(rng.integers(1, 300))
        g = 10.0 ** rng.uniform(-1.0, 2.0, n) if k % 2 else rng.uniform(0.5, 10.0, n)
        p_max = 50.0
        cap = float(np.sum(np.log1p(p_max * g)) / np.log(2.0))
        # Spread the targets from nearly zero to exactly the capacity (all capped).
        frac = [1e-4, 0.01, 0.2, 0.5, 0.9, 0.999, 1.0][k % 7]
        _check_instance(g, frac * cap, p_max)


def test_kkt_checker_detects_a_wrong_level():
    # The check must be able to fail: perturb an optimal allocation.
    g = np.array([0.5, 2.0, 8.0, 30.0])
    _, e, _ = _solve_both(g, 6.0, 50.0)
    assert not ref.check_kkt(g, e.power, e.level, 6.0, 50.0)
    p = e.power.copy()
    p[-1] *= 1 + 1e-6
    assert ref.check_kkt(g, p, e.level, 6.0, 50.0)
    assert ref.check_kkt(g, e.power, e.level * (1 + 1e-6), 6.0, 50.0)


def test_uniform_is_the_least_equal_power():
    rng = np.random.default_rng(5)
    for _ in range(200):
        g = 10.0 ** rng.uniform(-1.0, 2.0, int(rng.integers(1, 130)))
        target = rng.uniform(0.01, 0.99) * float(np.sum(np.log1p(50.0 * g)) / np.log(2.0))
        u = _core.alloc_subset(g, target, 50.0, "uniform")
        p = u.level
        assert np.all(u.power == p)
        assert ref.rate(g, np.full_like(g, p)) >= target * (1 - 1e-12)
        assert ref.rate(g, np.full_like(g, p * (1 - 1e-9))) < target
        w = _core.alloc_subset(g, target, 50.0, "exact")
        assert w.total <= u.total * (1 + 1e-12)
