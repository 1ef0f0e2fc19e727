"""Issue 13 item 4: result objects have short reprs, status/message, a non-None ``Sweep.best``
and ``to_frame()`` tables."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import irslc
from irslc._util import REPR_LIMIT

S = irslc.Scenario.paper()
TRIAL = irslc.draw_trial(S, 11)
ECHO = irslc.simulate_echo(S, TRIAL, 12)
GAINS = irslc.link_gains(S, TRIAL)
KW = dict(c_min=S.c_min_bits, i_min=S.i_min_bits, p_max=S.p_max_w)
# targets no split can meet: 1e6 bit/s/Hz on a few subcarriers at P_max
NEVER = dict(c_min=1e6, i_min=1e6, p_max=1.0)
G = np.array([1.0, 4.0, 2.0, 0.5])


@pytest.fixture(scope="module")
def results():
    batch = irslc.simulate_echoes(S, irslc.draw_trials(S, 3, 5), 6)
    sweep = irslc.minimize_energy(GAINS.sinr_com, GAINS.sinr_rad, **KW)
    return {
        "Trial": TRIAL,
        "Echo": ECHO,
        "Echo(batch)": batch,
        "LinkGains": GAINS,
        "Bound": irslc.crlb(S, TRIAL, ECHO),
        "Location": irslc.locate(S, ECHO, method="music"),
        "LocationBatch": irslc.locate_batch(S, batch, method="music"),
        "Allocation": sweep.best,
        "Sweep": sweep,
        "DualBound": irslc.dual_bound(GAINS.sinr_com, GAINS.sinr_rad, **KW),
        "Raca": irslc.raca("RACA2", GAINS.sinr_com, GAINS.sinr_rad, draws=5, rng=1, **KW),
        "Plan": irslc.planning.plan_allocation(S, TRIAL),
    }


@pytest.mark.parametrize(
    "name",
    ["Trial", "Echo", "Echo(batch)", "LinkGains", "Bound", "Location", "LocationBatch",
     "Allocation", "Sweep", "DualBound", "Raca", "Plan"],
)  # fmt: skip
def test_repr_is_short_and_names_the_class(results, name):
    obj = results[name]
    r = repr(obj)
    assert len(r) < REPR_LIMIT, r
    assert r.startswith(type(obj).__name__ + "(")
    assert "array(" not in r and "\n" not in r  # no array dump


def test_repr_shows_shapes_and_key_scalars():
    r = repr(ECHO)
    assert f"({S.n_sense_subcarriers}, {S.n_symbols}, {S.n_rx})" in r and "beam='" in r
    assert f"{irslc.crlb(S, TRIAL, ECHO).peb:.4g}" in repr(irslc.crlb(S, TRIAL, ECHO))


def test_allocation_status_and_message():
    ok = irslc.allocate(G, G[::-1], eta=1.0, c_min=0.5, i_min=0.5, p_max=10.0)
    assert ok.feasible and ok.status == "feasible" and "both targets met" in ok.message
    bad = irslc.allocate(G, G[::-1], eta=1.0, **NEVER)
    assert not bad.feasible and bad.status == "infeasible"
    assert bad.failed in bad.message and "short by" in bad.message


def test_sweep_best_is_never_none():
    sw = irslc.minimize_energy(G, G[::-1], **NEVER)
    assert sw.best is not None and not sw.best.feasible
    assert sw.status == "infeasible" and "no η" in sw.message
    assert sw.best_index is None and sw.best_eta is None and sw.best_eta_interval is None
    # the least-shortfall point: no point of the sweep falls shorter
    j = int(np.argmin(sw.shortfall))
    assert sw.best.shortfall_com + sw.best.shortfall_rad == pytest.approx(sw.shortfall[j])
    assert sw.best.eta == sw.etas[j]
    # the same on a grid, and for uniform power
    grid = irslc.minimize_energy(G, G[::-1], etas=[0.1, 1.0, 10.0], power="uniform", **NEVER)
    assert not grid.best.feasible and grid.best.eta in (0.1, 1.0, 10.0)
    good = irslc.minimize_energy(G, G[::-1], c_min=0.5, i_min=0.5, p_max=10.0)
    assert good.status == "optimal" and good.best.feasible and "η* in" in good.message


def test_infeasible_plan_is_not_delivered():
    s = S.replace(c_min_bits=1e5, i_min_bits=1e5)
    plan = irslc.planning.plan_allocation(s, TRIAL)
    assert plan.sweep.status == "infeasible" and not plan.allocation.feasible
    assert not plan.delivered and plan.rate == 0.0


def test_raca1_infeasible_keeps_no_allocation():
    r = irslc.raca("RACA1", G, G[::-1], **NEVER)
    assert r.allocation is None and r.infeasible_share == 1.0 and np.isnan(r.median_total)
    assert r.sweep.best is not None and not r.sweep.best.feasible


def test_sweep_to_frame():
    sw = irslc.minimize_energy(G, G[::-1], c_min=0.5, i_min=0.5, p_max=10.0)
    df = sw.to_frame()
    assert len(df) == sw.etas.size
    assert list(df.columns) == ["eta", "eta_lo", "eta_hi", "n_com", "n_rad", "p_com", "p_rad",
                                "total", "feasible", "shortfall", "best"]  # fmt: skip
    np.testing.assert_array_equal(df["total"].to_numpy(), sw.total)
    assert df["best"].sum() == 1 and df["best"].to_numpy()[sw.best_index]


def test_location_batch_to_frame(results):
    b = results["LocationBatch"]
    df = b.to_frame()
    assert len(df) == len(b)
    np.testing.assert_array_equal(df["x"].to_numpy(), b.position[:, 0])
    np.testing.assert_array_equal(df["converged"].to_numpy(), b.converged)
    assert df["reason"].tolist() == list(b.reason) and set(df["method"]) == {"music"}


def test_to_frame_without_pandas_says_so(monkeypatch, results):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match="LocationBatch.to_frame needs pandas"):
        results["LocationBatch"].to_frame()
    with pytest.raises(ImportError, match="Sweep.to_frame needs pandas.*pip install pandas"):
        results["Sweep"].to_frame()
