"""pytest-benchmark: Algorithm 4 (``minimize_energy``, Rust) against the NumPy reference and a
general convex solver on the same instance, in the same run; plus water-filling at N = 128 and
the dual bound through Python.

Opt-in (outside ``testpaths``): ``pytest benches/test_bench_allocate.py --benchmark-enable``.
Instance: N = 128, SINR_com log-uniform on [0.1, 100] /W, SINR_rad uniform on [0.5, 10] /W,
P_max = 50 W, C_min = 200, I_min = 300 bit/s/Hz, 100-point geometric η grid on [0.02, 50].
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from irslc import _core
from irslc.allocation import allocate, dual_bound, minimize_energy


def _load_ref():
    path = Path(__file__).parents[1] / "tests" / "reference" / "alloc_ref.py"
    spec = importlib.util.spec_from_file_location("alloc_ref", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ref = _load_ref()
RNG = np.random.default_rng(2026)
SC, SR = ref.instance(RNG)
C_MIN, I_MIN, P_MAX = 200.0, 300.0, 50.0
ETAS = ref.ETAS
EXPECTED = minimize_energy(SC, SR, etas=ETAS, c_min=C_MIN, i_min=I_MIN, p_max=P_MAX).best.total


def _cvxpy_sweep(sc, sr, etas, c_min, i_min, p_max):
    """Algorithm 4 with each subset solved by cvxpy/CLARABEL (identical splits solved once)."""
    import cvxpy as cp

    cache = {}

    def subset(g, target):
        key = g.tobytes(), target
        if key not in cache:
            if np.log1p(p_max * g).sum() / np.log(2) < target:
                cache[key] = np.inf
            else:
                p = cp.Variable(len(g))
                c = [
                    cp.sum(cp.log(1 + cp.multiply(g, p))) >= target * np.log(2),
                    p >= 0,
                    p <= p_max,
                ]
                prob = cp.Problem(cp.Minimize(cp.sum(p)), c)
                prob.solve(solver=cp.CLARABEL)
                cache[key] = prob.value
        return cache[key]

    totals = [subset(sc[sc >= e * sr], c_min) + subset(sr[sc < e * sr], i_min) for e in etas]
    return float(np.min(totals))


@pytest.mark.benchmark(group="minimize_energy N=128, 100 etas")
def test_minimize_energy_rust(benchmark):
    s = benchmark(minimize_energy, SC, SR, etas=ETAS, c_min=C_MIN, i_min=I_MIN, p_max=P_MAX)
    assert s.best.total == EXPECTED


@pytest.mark.benchmark(group="minimize_energy N=128, 100 etas")
def test_minimize_energy_numpy_reference(benchmark):
    totals, best = benchmark(ref.minimize_energy, SC, SR, ETAS, C_MIN, I_MIN, P_MAX)
    assert totals[best] == pytest.approx(EXPECTED, rel=1e-9)


@pytest.mark.benchmark(group="minimize_energy N=128, 100 etas")
def test_minimize_energy_numpy_batched(benchmark):
    totals = benchmark(ref.minimize_energy_batched, SC, SR, ETAS, C_MIN, I_MIN, P_MAX)
    assert np.nanmin(totals) == pytest.approx(EXPECTED, rel=1e-9)


@pytest.mark.benchmark(group="minimize_energy N=128, 100 etas")
def test_minimize_energy_cvxpy(benchmark):
    pytest.importorskip("cvxpy")
    best = benchmark.pedantic(
        _cvxpy_sweep, args=(SC, SR, ETAS, C_MIN, I_MIN, P_MAX), rounds=2, iterations=1
    )
    assert best == pytest.approx(EXPECTED, rel=1e-6)


@pytest.mark.benchmark(group="waterfill N=128")
def test_waterfill_core_binding(benchmark):
    target = 0.4 * np.log1p(P_MAX * SC).sum() / np.log(2)
    out = benchmark(_core.alloc_subset, SC, target, P_MAX, "exact")
    assert out.feasible


@pytest.mark.benchmark(group="waterfill N=128")
def test_waterfill_allocate(benchmark):
    a = benchmark(allocate, SC, SR, eta=1.0, c_min=C_MIN, i_min=I_MIN, p_max=P_MAX)
    assert a.feasible


@pytest.mark.benchmark(group="waterfill N=128")
def test_waterfill_numpy_reference(benchmark):
    target = 0.4 * np.log1p(P_MAX * SC).sum() / np.log(2)
    _, _, ok = benchmark(ref.waterfill, SC, target, P_MAX)
    assert ok


@pytest.mark.benchmark(group="dual bound N=128")
def test_dual_bound(benchmark):
    d = benchmark(dual_bound, SC, SR, c_min=C_MIN, i_min=I_MIN, p_max=P_MAX)
    assert d.lower <= EXPECTED


# Issue 10: the dual bound at N = 10⁴, 10⁵, 10⁶ (the goal: ≤ 0.1 s at 10⁵ and ≤ 1.5 s at 10⁶),
# recovery included, on the instance above scaled to N (targets ∝ N, as the criterion group
# `dual_bound` of benches/alloc.rs). CPU time: `--benchmark-timer time.process_time`.
@pytest.mark.parametrize("n", [10**4, 10**5, 10**6])
@pytest.mark.benchmark(group="dual bound large N")
def test_dual_bound_large(benchmark, n):
    rng = np.random.default_rng(3)
    sc, sr = 10 ** rng.uniform(-1.0, 2.0, n), rng.uniform(0.5, 10.0, n)
    kw = dict(c_min=200.0 * n / 128, i_min=300.0 * n / 128, p_max=P_MAX)
    rounds = {10**4: 20, 10**5: 10, 10**6: 3}[n]
    d = benchmark.pedantic(dual_bound, args=(sc, sr), kwargs=kw, rounds=rounds, iterations=1)
    assert d.status == "optimal" and d.lower <= d.upper


# Issue 9: the exact sweep (every distinct split) beside the preset's 200-point η grid, on the
# preset's own link gains (one UE of Scenario.paper(), seed 9), in the same run.
def _preset_gains():
    import irslc

    s = irslc.Scenario.paper()
    g = irslc.link_gains(s, irslc.draw_trial(s, np.random.default_rng(9)))
    return s, g


PRESET, PRESET_GAINS = _preset_gains()
PRESET_KW = dict(c_min=PRESET.c_min_bits, i_min=PRESET.i_min_bits, p_max=PRESET.p_max_w)


@pytest.mark.benchmark(group="minimize_energy N=128: exact vs 200-point grid")
def test_minimize_energy_exact(benchmark):
    g = PRESET_GAINS
    s = benchmark(minimize_energy, g.sinr_com, g.sinr_rad, **PRESET_KW)
    assert len(s.etas) <= len(g.sinr_com) + 1


@pytest.mark.benchmark(group="minimize_energy N=128: exact vs 200-point grid")
def test_minimize_energy_grid200(benchmark):
    g = PRESET_GAINS
    s = benchmark(minimize_energy, g.sinr_com, g.sinr_rad, etas=PRESET.etas, **PRESET_KW)
    exact = minimize_energy(g.sinr_com, g.sinr_rad, **PRESET_KW)
    assert exact.best.total <= s.best.total * (1 + 1e-12)
