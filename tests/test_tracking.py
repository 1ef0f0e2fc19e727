"""The tracker, the warm start, the posterior planner and the closed loop (docs/model.md §10)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import irslc
from irslc.planning import trial_at
from irslc.tracking import (
    Tracker,
    gains_at,
    idr_lengths_at,
    locate_warm,
    measurement_covariance,
    plan_robust,
    residual_ok,
    track,
)
from irslc.trajectory import Trajectory, draw_trajectory

S = irslc.Scenario.paper()


def test_gains_at_equals_link_gains_of_the_moved_trial():
    t = irslc.draw_trial(S, 5)
    rng = np.random.default_rng(1)
    q = t.ue_position + rng.normal(scale=2.0, size=(12, 2))
    direction = t.ue_angle + 0.02
    sc, sr = gains_at(S, t, q, direction)
    for i in range(len(q)):
        g = irslc.link_gains(S, trial_at(S, t, q[i]), direction=direction)
        np.testing.assert_allclose(sc[i], g.sinr_com, rtol=1e-12)
        np.testing.assert_allclose(sr[i], g.sinr_rad, rtol=1e-12)


def test_idr_lengths_are_carried_exactly_over_true_buildings():
    tr = draw_trajectory(S, 40, 3)
    a, b = tr.trials[0], tr.trials[39]
    got = idr_lengths_at(S, a.ue_position, a.aoas[1:], a.path_lengths[1:], b.ue_position)
    np.testing.assert_allclose(got, b.path_lengths[1:], rtol=1e-10)


def test_measurement_jacobian_matches_finite_differences():
    tr = Tracker(S, np.array([10.0, 20.0, 3.0, -4.0]), np.eye(4))
    _, jac = tr._h(tr.state)
    num = np.zeros((3, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = 1e-6
        num[:, j] = (tr._h(tr.state + e)[0] - tr._h(tr.state - e)[0]) / 2e-6
    np.testing.assert_allclose(jac, num, atol=1e-8)


def test_kalman_update_equals_the_information_form():
    """One update against an independent formula: P⁺ = (P⁻¹ + Hᵀ R⁻¹ H)⁻¹ and
    x⁺ = x + P⁺ Hᵀ R⁻¹ ν (equal to the gain form for a linearised h)."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 4))
    p = a @ a.T + np.eye(4)
    x = np.array([12.0, 25.0, 1.0, 2.0])
    tr = Tracker(S, x.copy(), p.copy())
    zp, h = tr._h(x)
    r = np.diag([0.01, 0.02, 0.5])
    z = zp + np.array([0.05, -0.03, 0.2])
    upd = tr.update(z, r)
    assert upd.accepted and upd.status == "updated"
    p_info = np.linalg.inv(np.linalg.inv(p) + h.T @ np.linalg.solve(r, h))
    np.testing.assert_allclose(tr.covariance, p_info, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(tr.state, x + p_info @ h.T @ np.linalg.solve(r, z - zp), rtol=1e-9)


def test_gate_rejects_an_outlier_and_the_track_coasts():
    tr = Tracker(S, np.array([12.0, 25.0, 1.0, 2.0]), np.eye(4) * 0.01)
    before = tr.state.copy()
    upd = tr.update(np.array([18.0, 25.0, 1.5]), np.eye(3) * 0.01)  # 6 m off: NIS ≈ 1800
    assert not upd.accepted and upd.status == "gated" and upd.nis > 1000
    np.testing.assert_array_equal(tr.state, before)
    assert tr.coasting == 1
    tr.predict()
    np.testing.assert_allclose(tr.state[:2], before[:2] + S.frame_interval_s * before[2:])


def test_warm_fit_is_accepted_on_a_good_start_and_rejected_on_a_bad_one():
    rng = np.random.default_rng(21)
    t = irslc.draw_trial(S, rng)
    e = irslc.simulate_echo(S, t, rng)
    p_true = t.state_vector()
    good = locate_warm(e, S, p_true + np.r_[0.05, -0.05, 0.2, np.zeros(2 * S.n_scatterers)])
    assert good.mode == "warm" and good.location.converged
    assert np.linalg.norm(good.location.position - t.ue_position) < 0.5
    assert residual_ok(S, e, good.location.cost)
    # the prediction of another UE (33–48 m away): the single fit cannot explain this echo, the
    # residual test fails and the full search finds the UE (three draws)
    for seed in (1, 2, 3):
        r = np.random.default_rng(seed)
        a, b = irslc.draw_trial(S, r), irslc.draw_trial(S, r)
        eb = irslc.simulate_echo(S, b, r)
        fix = locate_warm(eb, S, a.state_vector(), prior=a.state_vector()[:3])
        assert fix.mode == "cold"
        assert np.linalg.norm(fix.location.position - b.ue_position) < 0.5


def test_measurement_covariance_is_the_crlb_at_the_state():
    rng = np.random.default_rng(4)
    t = irslc.draw_trial(S, rng)
    e = irslc.simulate_echo(S, t, rng)
    fit = irslc.localization.fit_state(S, e, t.state_vector())
    cov = measurement_covariance(S, e, fit)
    b = irslc.crlb(S, t, e)
    # at a fit a few cm from the truth the bound is nearly the truth's
    assert np.sqrt(np.trace(cov[:2, :2])) == pytest.approx(b.peb, rel=0.1)


def test_posterior_plan_delivers_with_the_stated_confidence():
    """The planner's claim checked on fresh posterior draws (not its own samples)."""
    t = irslc.draw_trial(S, 8)
    cov = np.array([[0.02, 0.005], [0.005, 0.01]]) ** 1  # m²
    plan = plan_robust(S, t, t.ue_position, cov, confidence=0.9, n_samples=256, rng=1)
    assert plan.allocation is not None and plan.margin > 0
    rng = np.random.default_rng(99)
    q = t.ue_position + rng.multivariate_normal(np.zeros(2), cov, size=2000)
    sc, sr = gains_at(S, t, q, float(irslc.localization.aoa_of(S, t.ue_position)))
    a = plan.allocation
    rate = np.sum(np.log2(1 + a.power[a.gamma] * sc[:, a.gamma]), axis=1)
    mi = np.sum(np.log2(1 + a.power[~a.gamma] * sr[:, ~a.gamma]), axis=1)
    frac = np.mean((rate >= S.c_min_bits * (1 - 1e-12)) & (mi >= S.i_min_bits * (1 - 1e-12)))
    assert frac >= 0.9 - 3 * np.sqrt(0.09 / 256)  # the sample-average error of S = 256
    # the least margin: 10 % less misses the confidence on the planner's own samples
    lower = plan_robust(S, t, t.ue_position, cov, confidence=None, margin=0.9 * plan.margin,
                        n_samples=256, rng=1)  # fmt: skip
    assert lower.energy <= plan.energy
    at_mean = plan_robust(S, t, t.ue_position, None, confidence=None, margin=0.0)
    assert at_mean.energy < plan.energy


def _small_run(seed=5, **kw):
    rng = np.random.default_rng(seed)
    trajs = [draw_trajectory(S, 8, rng) for _ in range(2)]
    return trajs, track(S, trajs, rng, **kw)


def test_track_runs_the_loop_and_is_reproducible():
    trajs, a = _small_run()
    _, b = _small_run()
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray) and f.name != "locate_seconds":
            np.testing.assert_array_equal(va, vb, err_msg=f.name)
    assert a.delivered.shape == (2, 8) and a.mode[0, 0] == "cold" and a.status[0, 0] == "init"
    assert np.mean(a.mode[:, 1:] == "warm") > 0.5
    np.testing.assert_array_equal(a.truth, np.array([t.positions for t in trajs]))
    assert np.all(np.isfinite(a.energy_oracle)) and np.all(a.energy > 0)
    assert len(repr(a)) < 300
    df = a.to_frame()
    assert len(df) == 16 and {"ue", "frame", "delivered", "mode"} <= set(df.columns)


def test_the_planner_does_not_change_the_tracking():
    _, a = _small_run(confidence=0.95)
    _, b = _small_run(confidence=None, margin=0.01, baselines=[0.0, 0.005])
    np.testing.assert_array_equal(a.position_error, b.position_error)
    np.testing.assert_array_equal(a.estimates, b.estimates)
    assert b.baseline_delivered.shape == (2, 8, 2)
    assert np.all(b.baseline_energy[..., 1] >= b.baseline_energy[..., 0])
    np.testing.assert_array_equal(b.margin, 0.01)


def test_a_lost_track_reinitialises_with_a_status():
    """A UE that jumps 10+ m (two trajectories spliced): every fix is gated out, the track coasts
    `max_coast` frames, then restarts cold and tracks again."""
    a, b = draw_trajectory(S, 6, 31), draw_trajectory(S, 10, 32)
    assert np.linalg.norm(a.positions[-1] - b.positions[0]) > 10
    spliced = Trajectory(S, a.trials + b.trials, np.r_[a.positions, b.positions],
                         np.r_[a.velocities, b.velocities], S.frame_interval_s * np.arange(16))  # fmt: skip
    tk = track(S, spliced, 3, max_coast=3)
    st = list(tk.status)
    assert st[6:9] == ["gated"] * 3 and st[9] == "reinit"
    assert st[10] == "updated" and tk.position_error[-1] < 1.0


@pytest.mark.parametrize(
    "kwargs, name",
    [({"confidence": 0.0}, "confidence"), ({"confidence": 1.0}, "confidence"),
     ({"confidence": float("nan")}, "confidence"), ({"confidence": 0.9, "margin": 0.1}, "margin"),
     ({"confidence": None, "margin": -0.1}, "margin"), ({"max_coast": 0}, "max_coast"),
     ({"gate": 0.5}, "gate"), ({"baselines": [float("inf")]}, "baselines")],
)  # fmt: skip
def test_bad_track_input(kwargs, name):
    tr = draw_trajectory(S, 2, 1)
    with pytest.raises(irslc.InvalidInputError, match=name):
        track(S, tr, 0, **kwargs)


def test_a_trajectory_of_another_scenario_is_refused():
    tr = draw_trajectory(S.replace(n_tx=4), 2, 1)
    with pytest.raises(irslc.InvalidInputError, match="trajectory: drawn in another scenario"):
        track(S, tr, 0)
    with pytest.raises(irslc.InvalidInputError, match="trajectory"):
        track(S, [], 0)


def test_non_finite_covariances_are_refused():
    loc = irslc.localization.Location(np.array([10.0, 20.0]), 1.0, 1.0, np.zeros(3, complex),
                                      np.zeros(2), np.zeros(2), 1, True, "", 0.0, "proposed")  # fmt: skip
    with pytest.raises(irslc.InvalidInputError, match="cov"):
        Tracker.from_location(S, loc, np.full((3, 3), np.inf))
    t = irslc.draw_trial(S, 1)
    with pytest.raises(irslc.InvalidInputError, match="covariance"):
        plan_robust(S, t, t.ue_position, np.array([[np.nan, 0], [0, 1.0]]))


def test_irslc_track_writes_the_figure_table_and_summary(tmp_path):
    import csv
    import json

    from irslc.cli import main

    out = tmp_path / "trk"
    assert main(["track", "--ues", "2", "--frames", "6", "--seed", "3", "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    assert (out / "track.png").stat().st_size > 10_000
    summary = json.loads((out / "track_summary.json").read_text())
    assert summary["ues"] == 2 and summary["frames"] == 6 and summary["seed"] == 3
    assert set(summary["posterior"]) == {"0.5", "0.8", "0.9", "0.95", "0.99"}
    assert "0.002" in summary["fixed_margin"]
    rows = list(csv.DictReader(open(out / "track.csv")))
    assert len(rows) == 12 * (5 + 7)  # (UE, frame) × planners
    assert {"planner", "delivered", "energy_over_oracle", "nees", "mode"} <= set(rows[0])


@pytest.mark.parametrize("flag, value", [("--ues", "0"), ("--frames", "0"), ("--seed", "-1")])
def test_irslc_track_bad_flags(capsys, flag, value):
    from irslc.cli import main

    assert main(["track", flag, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0]


def test_nees_interval_matches_scipy():
    from scipy.stats import chi2

    from irslc.experiments.tracking import nees_interval

    for n in (20, 50, 2500):
        np.testing.assert_allclose(nees_interval(n), chi2.ppf([0.025, 0.975], 2 * n) / n, rtol=1e-3)


def test_reported_covariance_widens_with_large_innovations():
    x0 = np.array([12.0, 25.0, 1.0, 2.0])
    tr = Tracker(S, x0.copy(), np.eye(4) * 0.01)
    r = np.eye(3) * 0.01
    nis = []
    for _ in range(5):  # innovations well above their covariance, still inside the 0.999 gate
        tr.state, tr.covariance = x0.copy(), np.eye(4) * 0.01
        zp, _ = tr._h(tr.state)
        upd = tr.update(zp + 0.25 * np.ones(3), r)
        assert upd.accepted
        nis.append(upd.nis)
    expected = 1.0
    for v in nis:  # the exponential average of NIS / 3
        expected = 0.8 * expected + 0.2 * v / 3
    assert tr.nis_scale == pytest.approx(expected) and tr.nis_scale > 1.5
    np.testing.assert_allclose(tr.position_covariance, tr.covariance[:2, :2] * tr.nis_scale)
    # a consistent filter (NIS average below 1) reports its own covariance
    tr.nis_scale = 0.7
    np.testing.assert_array_equal(tr.position_covariance, tr.covariance[:2, :2])
