"""Allocation on the calibrated paper preset (issue 4 acceptance; docs/model.md §8).

200 UEs drawn per docs/model.md §2 with a fixed seed; the allocation is planned at the true UE (the
planning loop with estimates is tested in test_planning). The thresholds are the issue's.
"""

import numpy as np
import pytest

import irslc
from irslc.planning import plan_allocation

N_UE = 200


@pytest.fixture(scope="module")
def study():
    s = irslc.Scenario.paper()
    rng = np.random.default_rng(4242)
    rows = []
    for t in irslc.draw_trials(s, N_UE, rng):
        plan = plan_allocation(s, t)
        g = plan.planned
        kw = dict(c_min=s.c_min_bits, i_min=s.i_min_bits, p_max=s.p_max_w)
        r = {"plan": plan, "feasible": plan.sweep.best.feasible}
        if r["feasible"]:
            r["alg4"] = plan.sweep.best.total
            seed = int(rng.integers(2**63))  # RACA2 and RACA3 on the same draws (paired)
            for name in ("RACA1", "RACA2", "RACA3"):
                r[name] = irslc.raca(name, g.sinr_com, g.sinr_rad, rng=seed, draws=200, **kw)
            r["dual"] = irslc.dual_bound(g.sinr_com, g.sinr_rad, **kw)
        rows.append(r)
    return s, rows


def test_feasible_for_most_ues_and_interior_optimum(study):
    s, rows = study
    feasible = np.mean([r["feasible"] for r in rows])
    etas = [r["plan"].sweep.best_eta for r in rows if r["feasible"]]
    print(
        f"feasible {feasible:.3f}; η* median {np.median(etas):.4g}, range {min(etas):.3g}–{max(etas):.3g}"
    )
    assert feasible >= 0.90
    # The exact optimum lies inside the preset's grid [1, 1e7] of the figures (never at an edge),
    # and is an interior split: neither all-communication nor all-sensing.
    grid = s.etas
    for r in rows:
        if r["feasible"]:
            sw = r["plan"].sweep
            lo, hi = sw.best_eta_interval
            assert grid[0] < lo and hi < grid[-1]
            assert 0 < sw.best_index < len(sw.etas) - 1


def test_fig7_ordering_and_dual_bound(study):
    _, rows = study
    ok = [r for r in rows if r["feasible"]]
    alg4 = np.array([r["alg4"] for r in ok])
    raca = {n: np.array([r[n].median_total for r in ok]) for n in ("RACA1", "RACA2", "RACA3")}
    lower = np.array([r["dual"].lower for r in ok])
    gap = alg4 / lower - 1
    med = {n: np.nanmedian(v) for n, v in raca.items()}
    print(
        f"median total power: Alg.4 {np.median(alg4):.1f} W, RACA1 {med['RACA1']:.1f} W,"
        f" RACA2 {med['RACA2']:.1f} W, RACA3 {med['RACA3']:.1f} W; dual bound"
        f" {np.median(lower):.1f} W; Alg.4 gap to bound median {np.median(gap):.2e},"
        f" p90 {np.percentile(gap, 90):.2e}; RACA2/3 infeasible share median"
        f" {np.median([r['RACA2'].infeasible_share for r in ok]):.2f}/"
        f"{np.median([r['RACA3'].infeasible_share for r in ok]):.2f}"
    )
    # the bound is below every method on every instance
    for r, lo in zip(ok, lower, strict=True):
        assert lo <= r["alg4"] * (1 + 1e-12)
        for n in ("RACA1", "RACA2", "RACA3"):
            assert np.all(r[n].totals[r[n].feasible] >= lo * (1 - 1e-12))
        assert r["dual"].allocation.feasible
    # the paper's Fig. 7 claims (docs/model.md §6.6): per UE, Algorithm 4 <= RACA1 (both exact
    # over every split; water-filling beats uniform power on each) and RACA2 <= RACA3 (paired
    # medians over the same draws); hence also at the median over UEs.
    assert np.all(alg4 <= raca["RACA1"] * (1 + 1e-12))
    assert np.all(raca["RACA2"] <= raca["RACA3"])
    assert np.median(alg4) <= med["RACA1"]
    assert med["RACA2"] <= med["RACA3"]
