"""An independent general convex solver (cvxpy + CLARABEL, exponential cone) reaches the same
total power as the water-filling of Algorithm 3 on the same split, to 1e-6 relative."""

from __future__ import annotations

import numpy as np
import pytest

from irslc.allocation import allocate, minimize_energy

cp = pytest.importorskip("cvxpy")


try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import alloc_ref as ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import alloc_ref as ref
P_MAX = ref.P_MAX


def convex_subset(g, target, p_max, uniform=False):
    """min Σ P s.t. Σ log(1 + g P) ≥ target ln 2, 0 ≤ P ≤ P_max, by a conic solver."""
    if target == 0:
        return 0.0
    if uniform:
        p = cp.Variable()
        cons = [cp.sum(cp.log(1 + g * p)) >= target * np.log(2.0), p >= 0, p <= p_max]
        obj = cp.Minimize(len(g) * p)
    else:
        p = cp.Variable(len(g))
        cons = [cp.sum(cp.log(1 + cp.multiply(g, p))) >= target * np.log(2.0), p >= 0, p <= p_max]
        obj = cp.Minimize(cp.sum(p))
    prob = cp.Problem(obj, cons)
    prob.solve(solver=cp.CLARABEL)  # default tolerances (1e-8)
    assert prob.status == "optimal", prob.status
    return float(prob.value)


@pytest.mark.parametrize("power", ["waterfill", "uniform"])
def test_convex_solver_agrees_on_each_split(power):
    rng = np.random.default_rng(12)
    done = 0
    while done < 20:
        sc, sr = ref.instance(rng)
        c_min, i_min = ref.targets(rng)
        eta = float(rng.choice(ref.ETAS))
        a = allocate(sc, sr, eta=eta, c_min=c_min, i_min=i_min, p_max=P_MAX, power=power)
        if not a.feasible:
            continue
        u = power == "uniform"
        total = convex_subset(sc[a.gamma], c_min, P_MAX, u) + convex_subset(
            sr[~a.gamma], i_min, P_MAX, u
        )
        assert a.total == pytest.approx(total, rel=1e-6)
        done += 1


def test_convex_solver_agrees_on_the_sweep_optimum():
    rng = np.random.default_rng(13)
    etas = np.geomspace(0.05, 50.0, 12)
    done = 0
    while done < 3:
        sc, sr = ref.instance(rng)
        c_min, i_min = ref.targets(rng)
        s = minimize_energy(sc, sr, etas=etas, c_min=c_min, i_min=i_min, p_max=P_MAX)
        if not s.best.feasible:
            continue
        totals = []
        for eta in etas:
            gamma = sc >= eta * sr
            caps = (np.log1p(P_MAX * sc[gamma]).sum(), np.log1p(P_MAX * sr[~gamma]).sum())
            if caps[0] / np.log(2) < c_min or caps[1] / np.log(2) < i_min:
                continue
            totals.append(
                convex_subset(sc[gamma], c_min, P_MAX) + convex_subset(sr[~gamma], i_min, P_MAX)
            )
        assert s.best.total == pytest.approx(min(totals), rel=1e-6)
        done += 1
