"""The tracker, the warm start, the posterior planner and the closed loop (docs/model.md §10)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import irslc
from irslc import tracking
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


@pytest.mark.parametrize("taps", [8, 0])
def test_the_loops_gains_and_oracle_are_link_gains_and_plan_allocation(taps):
    """The closed loop takes its planned and true gains, and its oracle, from ``gains_at`` and
    the per-trial constants (``_planned_and_actual``, ``_oracle``); they must be
    ``link_gains`` of the moved and the true trial and ``plan_allocation(s, trial)``'s plan,
    with and without scattered downlink taps, and whichever beam the cache saw last."""
    from irslc.tracking import _oracle, _planned_and_actual

    s = dataclasses.replace(S, n_downlink_taps=taps)
    for seed in (3, 4):
        t = irslc.draw_trial(s, seed)
        mean = t.ue_position + np.array([0.7, -0.4])
        for _ in range(2):  # the second round hits the caches
            planned, actual = _planned_and_actual(s, t, mean)
            d = float(irslc.localization.aoa_of(s, mean))
            want_p = irslc.link_gains(s, trial_at(s, t, mean), direction=d)
            want_a = irslc.link_gains(s, t, direction=d)
            for got, want in ((planned, want_p), (actual, want_a)):
                np.testing.assert_allclose(got.sinr_com, want.sinr_com, rtol=1e-12)
                np.testing.assert_allclose(got.sinr_rad, want.sinr_rad, rtol=1e-12)
                assert got.direction == want.direction
                assert got.beta == pytest.approx(want.beta, rel=1e-12)
            got_o, want_o = _oracle(s, t), irslc.plan_allocation(s, t).sweep.best
            assert got_o.feasible == want_o.feasible
            np.testing.assert_array_equal(got_o.gamma, want_o.gamma)
            np.testing.assert_allclose(got_o.power, want_o.power, rtol=1e-9, atol=1e-15)
            assert got_o.total == pytest.approx(want_o.total, rel=1e-10)


def test_plan_rates_are_the_sums_of_logs_of_a_plain_numpy_reference():
    """``_core.plan_rates`` (one log of a running product per sum, rust/gains.rs) against the
    textbook Σ log2(1 + P_n g_n) over each link's own subcarriers, with gains up to 1e60 per W
    so that the product passes the f64 range and the exponent bookkeeping runs."""
    from irslc import _core

    rng = np.random.default_rng(41)
    for n, s, top in [(128, 64, 3.0), (128, 32, 60.0), (7, 5, 1.0), (1, 3, 2.0)]:
        gamma = rng.random(n) < 0.6
        power = rng.random(n) * 2.0
        power[rng.random(n) < 0.1] = 0.0
        sc = 10 ** rng.uniform(-3, top, (s, n))
        sr = 10 ** rng.uniform(-3, top, (s, n))
        rate, mi = _core.plan_rates(gamma, power, sc, sr)
        want_rate = np.log2(1 + power[gamma] * sc[:, gamma]).sum(axis=1)
        want_mi = np.log2(1 + power[~gamma] * sr[:, ~gamma]).sum(axis=1)
        np.testing.assert_allclose(rate, want_rate, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(mi, want_mi, rtol=1e-13, atol=1e-13)


def test_the_planners_kernels_name_their_bad_arguments():
    from irslc import InvalidInputError, InvalidTypeError, _core

    g, p, a = np.array([True, False]), np.ones(2), np.ones((3, 2))
    with pytest.raises(InvalidInputError, match="^sinr_rad"):
        _core.plan_rates(g, p, a, np.ones((3, 3)))
    with pytest.raises(InvalidInputError, match="^power"):
        _core.plan_rates(g, np.ones(3), a, a)
    with pytest.raises(InvalidTypeError, match="^gamma"):
        _core.plan_rates(np.array([1, 0]), p, a, a)
    kw = dict(n_tx=8, n_rx=8.0, sense_noise=1e-12, los=(1.0, 0.0), com_noise=1e-11)
    one, two = np.ones(1), np.ones(2)
    with pytest.raises(InvalidInputError, match="^range"):
        _core.gains_at(one, two, one, two, two, np.zeros(2, complex), **kw)
    with pytest.raises(InvalidInputError, match="^scattered"):
        _core.gains_at(one, one, one, two, two, np.zeros(3, complex), **kw)
    with pytest.raises(InvalidInputError, match="^n_tx"):
        _core.gains_at(one, one, one, two, two, np.zeros(2, complex), **{**kw, "n_tx": 0})
    with pytest.raises(InvalidTypeError, match="^los"):
        _core.gains_at(one, one, one, two, two, np.zeros(2, complex), **{**kw, "los": 1j})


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
    x⁺ = x + P⁺ Hᵀ R⁻¹ ν (equal to the gain form for a linearised h), with the fix's error
    covariance R (1 + κ), κ = (σ²/ℓ₀²) the bias ratio of docs/model.md §10.2; the reported
    position covariance adds κ R_pos."""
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
    kappa = (0.01 + 0.02) / 2 / tracking.BIAS_LENGTH_M**2
    r_eff = r * (1 + kappa)
    p_info = np.linalg.inv(np.linalg.inv(p) + h.T @ np.linalg.solve(r_eff, h))
    np.testing.assert_allclose(tr.covariance, p_info, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        tr.state, x + p_info @ h.T @ np.linalg.solve(r_eff, z - zp), rtol=1e-9
    )
    tr.nis_scale = 1.0
    np.testing.assert_allclose(tr.position_covariance, p_info[:2, :2] + kappa * r[:2, :2])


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
    cov = measurement_covariance(S, e, fit, ambiguity=False)
    b = irslc.crlb(S, t, e)
    # at a fit a few cm from the truth the bound is nearly the truth's
    assert np.sqrt(np.trace(cov[:2, :2])) == pytest.approx(b.peb, rel=0.1)


def test_the_ambiguity_covariance_is_the_likelihood_weighted_second_moment():
    """docs/model.md §10.2, checked by its consequences: with the weights w = e^(−Λ/2) / Σ of
    the fix (Λ = 0) and of every alternative refitted from `alternative_states` whose likelihood
    ratio Λ (here from the two costs and σ²) is within the χ²₃ 0.999 quantile, the covariance R'
    is ⪰ w₀ R and every alternative's offset δ has δᵀ R'⁻¹ δ ≤ 1 / wᵢ. Trial 4's echo has a
    DR ↔ IDR exchange 13 m away that it cannot reject (Λ ≈ 7.5, weight ≈ 0.02)."""
    from irslc.tracking import _Fitter, alternative_states

    rng = np.random.default_rng(4)
    t = irslc.draw_trial(S, rng)
    e = irslc.simulate_echo(S, t, rng)
    fit = irslc.localization.fit_state(S, e, t.state_vector())
    r0 = measurement_covariance(S, e, fit, ambiguity=False)
    r1 = measurement_covariance(S, e, fit, ambiguity=True)
    z = np.r_[fit.position, fit.speed]
    fitter, alts = _Fitter(S, e), []
    for p0 in alternative_states(S, fit):
        alt = fitter(p0)
        lr = 2 * (alt.cost - fit.cost) / e.noise_variance
        if alt.converged and lr <= 16.26623619623813:
            alts.append((np.exp(-lr / 2), np.r_[alt.position, alt.speed] - z))
    total = 1 + sum(w for w, _ in alts)
    assert np.linalg.eigvalsh(r1 - r0 / total).min() >= -1e-12 * np.abs(r0).max()
    far = 0
    for w, d in alts:
        assert d @ np.linalg.solve(r1, d) <= total / w * (1 + 1e-9)
        far += np.linalg.norm(d[:2]) > 5 and w / total > 0.01
    assert far >= 1  # the exchange of this trial
    assert np.sqrt(np.trace(r1[:2, :2])) > 5 * np.sqrt(np.trace(r0[:2, :2]))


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


def test_posterior_plan_meets_the_order_statistic_on_its_samples():
    """§10.4: with S draws the plan must deliver on k = ⌈(S + 1) c⌉ of them (expected coverage
    k / (S + 1) ≥ c), so its reported sample coverage is at least k / S, above c itself."""
    t = irslc.draw_trial(S, 8)
    cov = np.diag([0.02, 0.01])
    for n, c in ((64, 0.9), (128, 0.95), (100, 0.99), (128, 0.999)):
        plan = plan_robust(S, t, t.ue_position, cov, confidence=c, n_samples=n, rng=2)
        n = max(n, int(np.ceil(c / (1 - c))))  # 999 draws at 0.999
        k = int(np.ceil((n + 1) * c))
        assert plan.allocation is not None
        assert plan.confidence >= k / n - 1e-12 > c - 1e-12, (n, c, plan.confidence)


def test_posterior_plan_falls_back_to_the_largest_feasible_margin():
    """§10.4: when no feasible plan reaches the confidence, the plan of largest feasible margin
    comes back (feasible, short of the confidence), not no plan."""
    t = irslc.draw_trial(S, 8)
    lo, hi = 0.0, 1.0  # the largest feasible margin at the mean, bisected
    while plan_robust(S, t, t.ue_position, None, confidence=None, margin=hi).allocation:
        lo, hi = hi, 2 * hi
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        ok = plan_robust(S, t, t.ue_position, None, confidence=None, margin=mid).allocation
        lo, hi = (mid, hi) if ok is not None else (lo, mid)
    f = (1 + lo) / 1.002  # targets with 0.2 % of headroom at the mean
    tight = S.replace(c_min_bits=S.c_min_bits * f, i_min_bits=S.i_min_bits * f)
    cov = np.diag([4.0, 4.0])  # a posterior of 2 m: needs far more than the headroom
    plan = plan_robust(tight, t, t.ue_position, cov, confidence=0.99, n_samples=64, rng=3)
    assert plan.allocation is not None and plan.allocation.feasible
    assert 0 < plan.margin < 0.002 and plan.confidence < 0.99
    # about the largest: 20 % more margin (5 % of bisection slack) is infeasible
    over = plan_robust(tight, t, t.ue_position, None, confidence=None, margin=1.2 * plan.margin)
    assert over.allocation is None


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
    tk = track(S, spliced, 3, max_coast=3, switch=False)
    st = list(tk.status)
    assert st[6:9] == ["gated"] * 3 and st[9] == "reinit"
    assert st[10] == "updated" and tk.position_error[-1] < 1.0
    # the frame the track is lost on a gated fix reports that fix (§10.5): it was right
    assert tk.position_error[7] > 10 and tk.position_error[8] < 1.0
    # with the second hypothesis (the default) the first gated fix starts it, the second agrees
    # with it and not with the track: the track switches one frame later (§10.2). The jump is
    # beyond a maneuver's reach of a confirmed track, so frame 6 reports the track's own
    # posterior (the fix is taken for an outlier until the next one agrees with it).
    tk = track(S, spliced, 3, max_coast=3)
    st = list(tk.status)
    assert st[6:8] == ["gated", "switched"] and st[8] == "updated"
    assert tk.position_error[6] > 10
    assert np.all(tk.position_error[7:] < 1.0)


def test_the_reported_mixture_has_the_moments_of_the_two_hypotheses():
    """`_mixture` (docs/model.md §10.2) against the sample moments of an equal mixture of two
    Gaussians, 4·10⁵ draws (a Monte Carlo reference: 5 standard errors)."""
    from irslc.tracking import _mixture

    m1, m2 = np.array([1.0, 2.0]), np.array([4.0, -1.0])
    p1, p2 = np.array([[0.5, 0.1], [0.1, 0.3]]), np.array([[2.0, -0.4], [-0.4, 1.0]])
    mean, cov = _mixture(m1, p1, m2, p2)
    rng = np.random.default_rng(5)
    n = 200_000
    x = np.vstack([rng.multivariate_normal(m1, p1, n), rng.multivariate_normal(m2, p2, n)])
    se = np.sqrt(np.diag(np.cov(x.T)) / (2 * n))
    assert np.all(np.abs(mean - x.mean(0)) < 5 * se)
    np.testing.assert_allclose(cov, np.cov(x.T), rtol=0.02, atol=0.01)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"confidence": 0.0}, "confidence"), ({"confidence": 1.0}, "confidence"),
     ({"confidence": float("nan")}, "confidence"), ({"confidence": 0.9, "margin": 0.1}, "margin"),
     ({"confidence": None, "margin": -0.1}, "margin"), ({"max_coast": 0}, "max_coast"),
     ({"gate": 0.5}, "gate"), ({"baselines": [float("inf")]}, "baselines"),
     ({"switch": 1}, "switch")],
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
    from irslc.experiments.tracking import CONFIDENCES, MARGINS

    assert set(summary["posterior"]) == {f"{c:g}" for c in CONFIDENCES}
    assert "0.002" in summary["fixed_margin"]
    assert isinstance(summary["dominance"]["all"], bool)
    assert set(summary["dominance"]["by_margin"]) == set(summary["fixed_margin"])
    rows = list(csv.DictReader(open(out / "track.csv")))
    assert len(rows) == 12 * (len(CONFIDENCES) + len(MARGINS))  # (UE, frame) × planners
    assert {"planner", "delivered", "energy_over_oracle", "nees", "mode"} <= set(rows[0])
    # delivery on the frames some plan can serve, per planner, from the CSV's own columns
    servable = summary["delivered_where_oracle_feasible"]
    assert len(servable) == len(CONFIDENCES) + len(MARGINS)
    for label, got in servable.items():
        mine = [int(r["delivered"]) for r in rows
                if r["planner"] == label and math.isfinite(float(r["energy_oracle_w"]))]  # fmt: skip
        assert got == pytest.approx(sum(mine) / len(mine)), label
    bad = sum(not math.isfinite(float(r["energy_oracle_w"])) for r in rows) // len(servable)
    assert summary["oracle_infeasible_frames"] == bad
    md = (out / "track_summary.md").read_text()
    assert f"No Algorithm 4 plan can serve {bad} of the 12 frames" in md
    assert 0 <= summary["relaxation_infeasible_frames"] <= bad
    # the UE-level interval of the mean NEES, from the CSV's own NEES column (one planner)
    from irslc.experiments.tracking import nees_ue_interval

    first = [r for r in rows if r["planner"] == "posterior 0.95"]
    per = np.array([[float(r["nees"]) for r in first if r["ue"] == str(u)] for u in (0, 1)])
    np.testing.assert_allclose(summary["nees_ue_interval_95"], nees_ue_interval(per), rtol=1e-9)
    above = np.mean(per > 13.815510557964274)
    assert summary["nees_above_999"] == pytest.approx(above)
    assert "the mean's own 95 % interval" in md
    # the matched filter on the same scenes (docs/model.md §10.2), judged by the same interval
    mf = summary["nees_matched_filter"]
    lo, hi = summary["nees_interval_95"]
    assert math.isfinite(mf["mean"]) and mf["inside_interval_95"] == (lo <= mf["mean"] <= hi)
    assert (
        f"An exactly consistent filter on the same scenes (docs/model.md §10.2) scores {mf['mean']:.2f}"
        in md
    )
    # and the tracker against it, paired by UE: centred on the difference of the two means
    # (equal track lengths; the matched filter has a value on every frame after its first fix)
    d_lo, d_hi = mf["difference_interval_95"]
    assert (d_lo + d_hi) / 2 == pytest.approx(per.mean() - mf["mean"], rel=1e-9, abs=1e-12)
    assert f"paired by UE, has the 95 % interval [{d_lo:.2f}, {d_hi:.2f}]" in md


@pytest.mark.parametrize(
    "flag, value", [("--ues", "0"), ("--frames", "0"), ("--seed", "-1"), ("--workers", "0")]
)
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


def test_reported_covariance_widens_with_large_innovations(monkeypatch):
    # the option NIS_WEIGHT > 0 (the default 0 leaves nis_scale at 1; docs/model.md §10.2)
    x0 = np.array([12.0, 25.0, 1.0, 2.0])
    tr = Tracker(S, x0.copy(), np.eye(4) * 0.01)
    zp, _ = tr._h(tr.state)
    assert tr.update(zp + 0.25 * np.ones(3), np.eye(3) * 0.01).accepted
    assert tr.nis_scale == 1.0
    monkeypatch.setattr(irslc.tracking, "NIS_WEIGHT", 0.2)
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
    bias = tr.consider  # κ R_pos of the last fix (§10.2), checked in the information-form test
    np.testing.assert_allclose(tr.position_covariance, tr.covariance[:2, :2] * tr.nis_scale + bias)
    # a consistent filter (NIS average below 1) reports its own covariance (and the bias)
    tr.nis_scale = 0.7
    np.testing.assert_array_equal(tr.position_covariance, tr.covariance[:2, :2] + bias)


_TRACK_DIGEST = """
import hashlib, numpy as np, irslc
s = irslc.Scenario()
trajs = [irslc.draw_trajectory(s, 4, rng=np.random.SeedSequence(5, spawn_key=(u,))) for u in range(2)]
tr = irslc.track(s, trajs, rng=11, extra_confidences=[0.99], baselines=[0.002])
h = hashlib.sha256()
for t in trajs:
    h.update(np.ascontiguousarray(t.positions).tobytes())
for k in ("position_error", "fix_error", "nees", "peb", "energy", "energy_oracle", "margin",
          "estimates", "fixes", "covariances", "extra_energy", "baseline_energy"):
    h.update(np.ascontiguousarray(getattr(tr, k)).tobytes())
h.update("".join(tr.mode.ravel()).encode() + "".join(tr.status.ravel()).encode())
print(h.hexdigest())
"""


@pytest.mark.parametrize("threads", [1, 2])
def test_a_track_is_bit_identical_whatever_the_thread_count(threads):
    """Issue 14: a trajectory and a whole track (2 UEs × 4 frames, with baselines and an extra
    confidence) are bit-identical for the same seed with 1 or 2 rayon threads, run in fresh
    interpreters, and equal to this process's run (the default thread count)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run([sys.executable, "-c", _TRACK_DIGEST], env=env, capture_output=True,
                         text=True, timeout=600, check=True).stdout.strip()  # fmt: skip
    here = {}
    exec(_TRACK_DIGEST.replace("print(h.hexdigest())", "digest = h.hexdigest()"), here)
    assert out == here["digest"]


def test_track_on_worker_processes_equals_one_process():
    """Issue 14 (UEs in parallel): the UEs on 2 spawned worker processes give the same Track,
    bit for bit, as one process (every UE carries its own streams)."""
    s = S
    trajs = [draw_trajectory(s, 3, np.random.SeedSequence(3, spawn_key=(u,))) for u in range(3)]
    one = track(s, trajs, 8, baselines=[0.002])
    two = track(s, trajs, 8, baselines=[0.002], workers=2)
    for f in dataclasses.fields(one):
        va, vb = getattr(one, f.name), getattr(two, f.name)
        if isinstance(va, np.ndarray) and f.name != "locate_seconds":
            np.testing.assert_array_equal(va, vb, err_msg=f.name)


def test_dominance_reads_the_posterior_curve_at_each_fixed_margin():
    """The fig8 check: a fixed-margin point is dominated when the posterior curve (linear
    between its points, margin 0 as its low end) costs no more at the same delivered fraction;
    a point beyond the posterior's highest delivered fraction is not."""
    from irslc.experiments.tracking import dominance

    post = {"0.9": {"delivered": 0.90, "median_overhead": 0.002},
            "0.99": {"delivered": 0.99, "median_overhead": 0.006}}  # fmt: skip
    fixed = {
        "0": {"delivered": 0.40, "median_overhead": 0.0},
        "0.002": {"delivered": 0.95, "median_overhead": 0.0045},  # curve: 0.00422
        "0.005": {"delivered": 0.97, "median_overhead": 0.005},
    }  # curve: 0.00511
    d = dominance(post, fixed)
    assert d["by_margin"]["0"]["dominated"] and d["by_margin"]["0.002"]["dominated"]
    assert d["by_margin"]["0.002"]["posterior_overhead"] == pytest.approx(0.002 + 0.004 * 5 / 9)
    assert not d["by_margin"]["0.005"]["dominated"] and not d["all"]
    fixed["0.02"] = {"delivered": 0.995, "median_overhead": 0.05}
    assert not dominance(post, {"0.02": fixed["0.02"]})["all"]  # beyond the curve


def test_locate_with_a_warm_start_says_which_path_ran():
    """Issue 14 item 3 through the public API: ``locate(warm_start=)`` fits once from a good
    prediction ("warm", as close as the full search) and falls back to the full search from a
    bad one ("cold"); the plain ``locate`` reports "cold"."""
    rng = np.random.default_rng(31)
    t = irslc.draw_trial(S, rng, distance=20.0)  # a strong echo: one basin near the truth
    e = irslc.simulate_echo(S, t, rng)
    p = t.state_vector()
    full = irslc.locate(S, e)
    assert full.mode == "cold"
    warm = irslc.locate(S, e, warm_start=p + np.r_[0.02, -0.02, 0.1, np.zeros(p.size - 3)])
    assert warm.mode == "warm" and warm.converged
    assert np.linalg.norm(warm.position - full.position) < 0.05
    bad = p.copy()
    bad[:2] = bad[:2] + np.array([-25.0, 5.0])  # across the cell: the fit fails the residual
    far = irslc.locate(S, e, warm_start=bad)
    assert far.mode == "cold"
    np.testing.assert_allclose(far.position, full.position, atol=1e-6)
    with pytest.raises(irslc.InvalidInputError, match="warm_start"):
        irslc.locate(S, e, warm_start=p[:3])
    with pytest.raises(irslc.InvalidInputError, match="warm_start"):
        irslc.locate(S, e, method="music", warm_start=p)


def test_plan_allocation_with_a_confidence_plans_on_the_posterior():
    """Issue 14 item 4 through the public API: ``plan_allocation(..., covariance=,
    confidence=)`` raises the targets by plan_robust's margin and reports the coverage."""
    t = irslc.draw_trial(S, 8)
    cov = np.diag([0.02, 0.01])
    est = t.ue_position + np.array([0.05, -0.03])
    naive = irslc.planning.plan_allocation(S, t, est)
    robust = irslc.planning.plan_allocation(S, t, est, covariance=cov, confidence=0.95, rng=4)
    ref = plan_robust(S, t, est, cov, confidence=0.95, rng=4)
    assert naive.margin == 0.0 and naive.coverage is None
    assert robust.margin == ref.margin > 0 and robust.coverage == ref.confidence >= 0.95
    assert robust.allocation.total == pytest.approx(ref.energy, rel=1e-12)
    assert robust.allocation.total > naive.allocation.total
    for kw, name in (({"confidence": 0.95}, "confidence"), ({"covariance": cov}, "confidence"),
                     ({"covariance": cov, "confidence": 1.0}, "confidence"),
                     ({"covariance": np.full((2, 2), np.nan), "confidence": 0.9}, "covariance"),
                     ({"covariance": -np.eye(2), "confidence": 0.9}, "covariance")):  # fmt: skip
        with pytest.raises(irslc.InvalidInputError, match=name):
            irslc.planning.plan_allocation(S, t, est, **kw)


# ----- session 6: the maneuver hypothesis and the measurement covariance at the prediction


def _at_d_min(s):
    """A filter sure of a UE at d_min moving inwards at 4.5 m/s (radial), and the fix of the
    frame after the reflection of docs/model.md §10.1: the same place, the radial speed flipped."""
    q0 = np.asarray(s.bs_position_m, dtype=float)
    u = np.array([np.cos(np.radians(60.0)), np.sin(np.radians(60.0))])
    u = u[0] * np.asarray(s.axis) + u[1] * np.asarray(s.normal)
    q = q0 + s.min_distance_m * u
    x = np.r_[q, -4.5 * u]
    p = np.diag([1e-6, 1e-6, 0.04, 0.04])
    r = np.diag([1e-6, 1e-6, 1e-4])
    return x, p, r, np.r_[q, 4.5]


def test_a_velocity_flip_at_the_boundary_passes_as_a_maneuver(monkeypatch):
    x, p, r, z = _at_d_min(S)
    monkeypatch.setattr(tracking, "MANEUVER", False)
    upd = Tracker(S, x.copy(), p.copy()).update(z, r)
    assert upd.status == "gated" and not upd.accepted
    monkeypatch.setattr(tracking, "MANEUVER", True)
    tr = Tracker(S, x.copy(), p.copy())
    upd = tr.update(z, r)
    assert upd.status == "maneuver" and upd.accepted and tr.coasting == 0
    # the same fold in NumPy, the information form on the maneuver-widened prediction
    # P + Q_m, Q_m = diag((T v_cap)², (T v_cap)², v_cap², v_cap²) (docs/model.md §10.2)
    dt, vc = S.frame_interval_s, tracking.speed_cap(S)
    pm = p + np.diag([(dt * vc) ** 2] * 2 + [vc**2] * 2)
    zp, h = Tracker(S, x.copy(), p.copy())._h(x)
    re = r * (1 + tracking.bias_ratio(r))
    pi = np.linalg.inv(np.linalg.inv(pm) + h.T @ np.linalg.solve(re, h))
    np.testing.assert_allclose(tr.covariance, pi, rtol=1e-7, atol=1e-15)
    # (rtol 1e-7: P + Q_m spans eight decades, which costs the inverses of the information
    # form their last digits)
    np.testing.assert_allclose(tr.state, x + pi @ h.T @ np.linalg.solve(re, z - zp), rtol=1e-7)
    assert tr.state[2:] @ (x[2:] / np.linalg.norm(x[2:])) < 0  # now moving outwards
    # a fix 2 m off is no reflection of a 10 ms step: still gated
    bad = z + np.array([2.0, 0.0, 0.0])
    assert Tracker(S, x.copy(), p.copy()).update(bad, r).status == "gated"


def _low_snr_fix():
    """A low-SNR frame of the default scenario (PEB at the truth 0.3–3 m) and its warm fix."""
    s = irslc.Scenario()
    rng = np.random.default_rng(20261216)
    while True:
        t = irslc.draw_trial(s, rng)
        if 0.3 < irslc.crlb(s, t, irslc.simulate_echo(s, t, rng, noise=False)).peb < 3.0:
            break
    e = irslc.simulate_echo(s, t, rng)
    loc = locate_warm(e, s, t.state_vector()).location
    return s, t, e, loc


def test_measurement_covariance_takes_the_larger_crlb_when_the_echo_cannot_tell():
    s, t, e, loc = _low_snr_fix()
    own = measurement_covariance(s, e, loc)
    r0 = own * 1.0
    # a tracker predicting the truth: at low SNR the echo cannot tell it from the fix
    x = np.r_[t.ue_position, t.ue_speed * (t.ue_position - s.bs_position_m) / t.ue_distance]
    tr = Tracker(s, x, np.eye(4) * 0.01)
    both = measurement_covariance(s, e, loc, tr)
    assert np.all(np.linalg.eigvalsh(both - own) > -1e-12 * np.abs(own).max())
    # the max also covers the CRLB at the prediction, computed here on its own
    p_pred = np.concatenate([tr.prior()[0], loc.idr_angles, loc.idr_lengths])
    h, _ = tracking._gains_at(s, e, p_pred)
    at_pred = tracking._crlb_block(s, e, p_pred, h)
    assert np.all(np.linalg.eigvalsh(both - at_pred) > -1e-9 * np.abs(at_pred).max())
    # a prediction 30 m off explains nothing of the echo: the fix's own CRLB stands
    far = Tracker(s, x + np.array([30.0, 0.0, 0.0, 0.0]), np.eye(4) * 0.01)
    np.testing.assert_array_equal(measurement_covariance(s, e, loc, far), r0)


def test_ekf_binding_names_bad_arguments():
    from irslc import _core

    cfg = _core.EkfConfig(bs=(0.0, 0.0), gate=16.27, gate_inflation=2.0, bias_length=0.5)
    x, p = np.zeros(4) + 1.0, np.eye(4)
    with pytest.raises(irslc.InvalidInputError, match="z"):
        _core.ekf_update(x, p, np.zeros(4), np.eye(3), cfg)
    with pytest.raises(irslc.InvalidInputError, match="covariance"):
        _core.ekf_predict(x, np.eye(3), 0.01, 1.0)
    with pytest.raises(irslc.InvalidInputError, match="config"):
        _core.ekf_update(x, p, np.zeros(3), np.eye(3), "cfg")
    with pytest.raises(irslc.InvalidInputError, match="gate"):
        _core.EkfConfig(bs=(0.0, 0.0), gate=-1.0, gate_inflation=2.0, bias_length=0.5)
    with pytest.raises(irslc.InvalidInputError, match="state"):
        _core.ekf_predict(np.zeros(4, np.float32), p, 0.01, 1.0)


@pytest.mark.parametrize("bad", ["nan_y", "inf_x", "shape_x", "fortran_y", "strided_y"])
def test_locate_warm_checks_the_echo_and_agrees_on_every_layout(bad):
    """The warm path's fast check (a C-contiguous complex128 echo goes to the core as it is, and
    the core checks its finiteness) must not let a bad echo through, and a valid echo in another
    layout gives the same fix."""
    from irslc.echo import Echo

    rng = np.random.default_rng(12)
    t = irslc.draw_trial(S, rng)
    e = irslc.simulate_echo(S, t, rng)
    p0 = t.state_vector()
    y, x = e.y.copy(), e.x.copy()
    if bad == "nan_y":
        y[1, 2, 3] = np.nan
    elif bad == "inf_x":
        x[0, 0, 0] = np.inf
    elif bad == "shape_x":
        x = x[:, :, :-1]
    if bad in ("nan_y", "inf_x", "shape_x"):
        eb = dataclasses.replace(e, y=y, x=x)
        with pytest.raises(irslc.InvalidInputError, match="^[yx]"):
            locate_warm(eb, S, p0)
        return
    if bad == "strided_y":  # the same values through a non-contiguous view
        y = np.repeat(y[..., None], 2, axis=-1)[..., 0]
        assert not y.flags.c_contiguous
    else:
        y = np.asfortranarray(y)
    eb = Echo(**{**{f.name: getattr(e, f.name) for f in dataclasses.fields(e)}, "y": y})
    a, b = locate_warm(e, S, p0), locate_warm(eb, S, p0)
    np.testing.assert_array_equal(a.location.position, b.location.position)
    assert a.location.cost == b.location.cost


def test_bias_ratio_is_capped_at_the_noise_level():
    """docs/model.md §10.2: κ = σ²/ℓ₀² below ℓ₀, KAPPA_MAX (1) beyond; NaN stays NaN. And the
    Rust update uses the same κ: a fix of σ = 30 m folds in with R (1 + 1), not R (1 + 900)."""
    l0 = tracking.BIAS_LENGTH_M
    small = np.diag([0.01, 0.03, 1.0])
    assert tracking.bias_ratio(small) == pytest.approx(0.02 / l0**2)
    assert tracking.bias_ratio(np.diag([900.0, 900.0, 1.0])) == tracking.KAPPA_MAX == 1.0
    assert math.isnan(tracking.bias_ratio(np.diag([np.nan, 1.0, 1.0])))
    tr = Tracker(S, np.array([0.0, 40.0, 1.0, 0.0]), np.diag([1e4, 1e4, 100.0, 100.0]))
    r = np.diag([900.0, 900.0, 4.0])
    tr.update(np.array([0.5, 40.5, 1.0]), r)
    assert np.allclose(tr.consider, tracking.KAPPA_MAX * r[:2, :2])


def _plain_prediction(s, x, p, q_scale):
    """The constant-velocity prediction written out in NumPy: F x, F P Fᵀ + Q with the exact
    discretisation of white acceleration (docs/model.md §10.1)."""
    dt, q = s.frame_interval_s, q_scale * s.accel_psd_m2s3
    f = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    qm = q * np.block([[dt**3 / 3 * np.eye(2), dt**2 / 2 * np.eye(2)],
                       [dt**2 / 2 * np.eye(2), dt * np.eye(2)]])  # fmt: skip
    return f @ x, f @ p @ f.T + qm


def test_a_prediction_past_the_sector_edge_is_mirrored_back_in():
    # a UE just inside the sector's edge angle_max, moving across it at 10 m/s: the trajectory
    # mirrors such a step across the edge's ray (docs/model.md §10.1), and so does the filter's
    # prediction (§10.2): the mean by the mirror D = diag(M, M), M = I − 2 n nᵀ (n normal to
    # the ray), the covariance D P Dᵀ
    s = irslc.Scenario()
    q0, ex, ey = (np.asarray(v, dtype=float) for v in (s.bs_position_m, s.axis, s.normal))
    amax = np.radians(s.angle_max_deg)
    a = amax - np.radians(0.2)
    u = np.cos(a) * ex + np.sin(a) * ey
    t = -np.sin(a) * ex + np.cos(a) * ey  # the direction of growing angle
    x = np.r_[q0 + 8.0 * u, 10.0 * t + 1.0 * u]
    rng = np.random.default_rng(3)
    b = rng.standard_normal((4, 4))
    p = b @ b.T * 1e-4 + np.diag([1e-4, 1e-4, 1e-2, 1e-2])
    tr = Tracker(s, x.copy(), p.copy(), q_scale=2.0)
    tr.predict()
    xp, pp = _plain_prediction(s, x, p, 2.0)
    n = -np.sin(amax) * ex + np.cos(amax) * ey
    m = np.eye(2) - 2 * np.outer(n, n)
    d = np.block([[m, np.zeros((2, 2))], [np.zeros((2, 2)), m]])
    c = np.r_[q0, 0.0, 0.0]
    np.testing.assert_allclose(tr.state, d @ (xp - c) + c, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.covariance, d @ pp @ d.T, rtol=1e-6, atol=1e-12)
    assert np.arctan2(*((tr.state[:2] - q0) @ np.c_[ey, ex])) < amax  # back inside
    # a prediction that stays inside is the plain one
    tr = Tracker(s, np.r_[q0 + 8.0 * u, 1.0 * u], p.copy(), q_scale=2.0)
    tr.predict()
    xp, pp = _plain_prediction(s, np.r_[q0 + 8.0 * u, 1.0 * u], p, 2.0)
    np.testing.assert_allclose(tr.state, xp, rtol=1e-14)
    np.testing.assert_allclose(tr.covariance, pp, rtol=1e-12, atol=1e-18)


def _synthetic_nees(s, seed, n_ues=30, n_frames=40):
    """Mean position NEES of the filter alone on drawn trajectories, its fixes drawn from
    N(h(truth), R) with a fixed R (σ 2 cm per axis, 0.3 m/s), q_f = q: the filter's model is
    the trajectory's, so the mean is χ²₂'s 2 up to the spread of a correlated sample."""
    import types

    q0 = np.asarray(s.bs_position_m, dtype=float)
    r = np.diag([0.02**2, 0.02**2, 0.3**2])
    chol = np.linalg.cholesky(r)
    out = []
    for g in np.random.default_rng(seed).spawn(n_ues):
        traj = draw_trajectory(s, n_frames, g)
        tr = None
        for q, v in zip(traj.positions, traj.velocities, strict=True):
            u = (q - q0) / np.linalg.norm(q - q0)
            z = np.r_[q, v @ u] + chol @ g.standard_normal(3)
            if tr is None:
                tr = Tracker.from_location(s, types.SimpleNamespace(position=z[:2], speed=z[2]),
                                           r, q_scale=1.0)  # fmt: skip
            else:
                tr.predict()
                tr.update(z, r)
            e = tr.state[:2] - q
            out.append(e @ np.linalg.solve(tr.covariance[:2, :2], e))
    return float(np.mean(out))


def test_the_filter_is_consistent_on_trajectories_that_reflect(monkeypatch):
    # a small cell (range 5–12 m) where about half the UEs reach a boundary within 40 frames;
    # with the reflection in the prediction the mean NEES is χ²₂'s 2 (measured 1.97–2.12 over
    # seeds 0–3 of this construction; the band allows four times that spread), without it the
    # reflected UEs drive it to about 15
    s = irslc.Scenario(cell_radius_m=12.0)
    assert 1.6 < _synthetic_nees(s, 11) < 2.6
    monkeypatch.setattr(tracking, "_reflected", lambda s, x, p: (x, p))
    assert _synthetic_nees(s, 11) > 5.0


def test_the_cores_exchange_moves_are_the_python_moves():
    """The warm fit's exchanges in one call of the core (``_core.fit_state(..., exchanges=True)``,
    Rust ``fit_with_exchanges``) against the same moves composed in Python from
    :func:`irslc.tracking.exchanged_states`: the fit, each exchange at the full search's settings
    (40 attempts, tol 1e-7), the least-cost one refined at the caller's settings when it beats
    the fit. The same states to round-off, on frames where exchanges run (paper preset), from
    the bench's kind of start (the truth plus tracker-sized errors) and from an exchanged start
    (where the exchange back wins)."""
    from irslc.tracking import _Fitter, exchanged_states

    def composed(fit, p0):
        loc, best = fit(p0), None
        for p_x in exchanged_states(s, loc):
            alt = fit(p_x, max_iter=40, tol=1e-7)
            if alt.cost < loc.cost and (best is None or alt.cost < best.cost):
                best = alt
        if best is not None:
            alt = fit(np.r_[best.position, best.speed, best.idr_angles, best.idr_lengths])
            if alt.converged and alt.cost < loc.cost:
                return alt, True
        return loc, False

    s = irslc.Scenario.paper()
    rng = np.random.default_rng(5150)
    k = s.n_scatterers
    scale = np.r_[0.02, 0.02, 0.5, np.full(k, np.radians(0.2)), np.full(k, 0.05)]
    n_exchanged = n_won = 0
    for t in irslc.draw_trials(s, 24, rng):
        e = irslc.simulate_echo(s, t, rng)
        fit = _Fitter(s, e)
        p0 = t.state_vector() + scale * rng.standard_normal(3 + 2 * k)
        moves = exchanged_states(s, fit(p0))
        n_exchanged += bool(moves)
        for start in [p0, *moves]:
            want, won = composed(fit, start)
            n_won += won
            core = fit(start, exchanges=True)
            got = np.r_[core.position, core.speed, core.idr_angles, core.idr_lengths]
            ref = np.r_[want.position, want.speed, want.idr_angles, want.idr_lengths]
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
            assert core.cost == pytest.approx(want.cost, rel=1e-12)
    # both branches ran (measured: exchanges on 8 of the 24 frames, 7 wins from exchanged starts)
    assert n_exchanged >= 3 and n_won >= 2, (n_exchanged, n_won)


def test_nees_ue_interval_is_students_t_over_the_per_ue_means():
    # reference: scipy's t quantile on the per-UE means, written out here (UEs independent,
    # frames within a UE not; docs/model.md §10.2)
    from scipy.stats import t as student_t

    from irslc.experiments.tracking import nees_ue_interval

    rng = np.random.default_rng(5)
    for u, tol in ((2, 1e-9), (3, 1e-9), (4, 2e-3), (6, 2e-3), (50, 1e-6), (400, 1e-9)):
        nees = rng.chisquare(2, size=(u, 30)) * rng.uniform(0.5, 2.0, size=(u, 1))
        m = nees.mean(axis=1)
        half = student_t.ppf(0.975, u - 1) * m.std(ddof=1) / np.sqrt(u)
        np.testing.assert_allclose(nees_ue_interval(nees), [m.mean() - half, m.mean() + half],
                                   rtol=tol)  # fmt: skip
    # a heavy-tailed UE widens it, which the frame-count interval does not see
    base = np.full((50, 50), 2.0)
    base[0, 0] = 2.0 + 50 * 1000.0
    lo, hi = nees_ue_interval(base)
    assert lo < 2.0 + 1000.0 / 50 < hi and hi - lo > 10
    assert all(np.isnan(nees_ue_interval(np.ones((1, 10)))))
    # an infinite NEES stays in: the mean is infinite and the interval holds no finite value
    sure = np.full((5, 4), 2.0)
    sure[1, 2] = np.inf
    assert nees_ue_interval(sure) == (np.inf, np.inf)
    # a frame without an estimate (NaN) leaves its UE's mean; a UE with none, the interval
    holes = rng.chisquare(2, size=(50, 30))
    holes[3, :5] = np.nan
    m = np.array([np.mean(row[np.isfinite(row)]) for row in holes])
    half = student_t.ppf(0.975, m.size - 1) * m.std(ddof=1) / np.sqrt(m.size)
    np.testing.assert_allclose(nees_ue_interval(holes), [m.mean() - half, m.mean() + half],
                               rtol=1e-6)  # fmt: skip
    holes[3] = np.nan
    m = np.delete(m, 3)
    half = student_t.ppf(0.975, m.size - 1) * m.std(ddof=1) / np.sqrt(m.size)
    np.testing.assert_allclose(nees_ue_interval(holes), [m.mean() - half, m.mean() + half],
                               rtol=1e-6)  # fmt: skip


def test_nees_difference_interval_is_the_paired_t_interval_of_the_per_ue_means():
    # reference: scipy's paired t-test and its confidence interval on the per-UE means, an
    # independent implementation (docs/model.md §10.2, the test against the matched filter)
    from scipy.stats import ttest_rel

    from irslc import InvalidInputError
    from irslc.experiments.tracking import nees_difference_interval

    rng = np.random.default_rng(8)
    for u, tol in ((3, 2e-3), (10, 2e-3), (50, 1e-5), (400, 1e-8)):
        a = rng.chisquare(2, size=(u, 40)) * rng.uniform(0.5, 2.0, size=(u, 1))
        b = rng.chisquare(2, size=(u, 30))
        ci = ttest_rel(a.mean(axis=1), b.mean(axis=1)).confidence_interval(0.95)
        np.testing.assert_allclose(nees_difference_interval(a, b), [ci.low, ci.high], rtol=tol,
                                   atol=1e-12)  # fmt: skip
    # it can fail: two filters of mean 2 are told apart from one of mean 1.6 (the size of the
    # tracker's measured caution) on 200 UEs; on 50 UEs of correlated tracks often not
    a = rng.chisquare(2, size=(200, 50))
    lo, hi = nees_difference_interval(0.8 * a, rng.chisquare(2, size=(200, 50)))
    assert hi < 0
    # and holds 0 for two filters of the same mean on 95 % of runs (400 runs: 0.95 ± 0.022)
    runs = [nees_difference_interval(rng.chisquare(2, size=(30, 10)),
                                     rng.chisquare(2, size=(30, 10))) for _ in range(400)]  # fmt: skip
    held = [lo <= 0 <= hi for lo, hi in runs]
    assert 0.92 <= np.mean(held) <= 0.98, np.mean(held)
    # NaN frames leave their UE's mean; a UE with none in either filter leaves the interval
    holes = a[:20].copy()
    holes[3, :5] = np.nan
    ref = rng.chisquare(2, size=(20, 50))
    ref[7] = np.nan
    keep = np.arange(20) != 7
    d = np.nanmean(holes, axis=1)[keep] - ref[keep].mean(axis=1)
    ci = ttest_rel(d, np.zeros_like(d)).confidence_interval(0.95)
    np.testing.assert_allclose(nees_difference_interval(holes, ref), [ci.low, ci.high],
                               rtol=2e-3)  # fmt: skip
    assert all(np.isnan(nees_difference_interval(a[:1], a[:1])))
    # an infinite NEES: infinite ends of its filter's sign, which hold no finite difference
    inf_a = a[:6].copy()
    inf_a[2, 3] = np.inf
    assert nees_difference_interval(inf_a, a[6:12]) == (np.inf, np.inf)
    assert nees_difference_interval(a[6:12], inf_a) == (-np.inf, -np.inf)
    assert all(np.isnan(nees_difference_interval(inf_a, inf_a)))
    with pytest.raises(InvalidInputError, match="nees and reference"):
        nees_difference_interval(a[:4], a[:5])
    with pytest.raises(InvalidInputError, match="nees and reference"):
        nees_difference_interval(a[0], a[0])


def test_the_consider_term_is_an_exponential_average_of_the_accepted_fixes_bias(monkeypatch):
    """docs/model.md §10.2: consider ← (1 − w) consider + w κ R_pos over the accepted fixes,
    started at the first; a gated fix leaves it; w = 1 keeps the last fix's alone."""
    x0 = np.array([12.0, 25.0, 1.0, 2.0])
    r1, r2 = np.diag([0.04, 0.09, 0.01]), np.diag([0.25, 0.16, 0.01])

    def kr(r):  # κ R_pos with κ = tr(R_pos) / 2 / ℓ₀², written out here
        return min((r[0, 0] + r[1, 1]) / 2 / tracking.BIAS_LENGTH_M**2, 1.0) * r[:2, :2]

    for w in (0.2, 1.0):
        monkeypatch.setattr(tracking, "CONSIDER_WEIGHT", w)
        tr = Tracker(S, x0.copy(), np.eye(4) * 0.01)
        assert tr.update(tr._h(tr.state)[0], r1).accepted
        np.testing.assert_allclose(tr.consider, kr(r1), rtol=1e-12)
        assert tr.update(tr._h(tr.state)[0], r2).accepted
        want = (1 - w) * kr(r1) + w * kr(r2)
        np.testing.assert_allclose(tr.consider, want, rtol=1e-12)
        z_far = tr._h(tr.state)[0] + np.array([50.0, 50.0, 0.0])
        assert tr.update(z_far, r1).status == "gated"
        np.testing.assert_allclose(tr.consider, want, rtol=1e-12)


def test_the_matched_filter_is_consistent_and_its_frames_are_correlated():
    """docs/model.md §10.2, the yardstick's own spread: the exactly consistent linear filter of
    ``experiments.tracking.matched_filter_nees`` has NEES mean 2 on every frame, so over 6 runs
    × 20 UEs × 30 frames the mean is 2 up to its spread (measured 0.08 from the per-UE sd of
    about 0.9 over √120; the band is four of those), and on the first frame (a flat prior: the
    first fix's own information) too. Its per-UE means vary far more than 4/F, the variance of
    a mean of F independent χ²₂ values: a track's frames are correlated, which is why the χ²
    interval over frames misses a consistent filter's mean. What the band catches (measured
    on copies of the filter): fixes' noise off by 1.5× (mean 1.41) or more, process noise off
    by 100× (4.54); it is blind to the process noise within 0.25–10× (2.28–1.89), which the
    CRLB's noise dominates over 30 frames."""
    from irslc import InvalidInputError
    from irslc.experiments.tracking import matched_filter_nees

    s = irslc.Scenario.paper()
    runs = []
    for seed in range(6):
        trajs = [draw_trajectory(s, 30, g) for g in np.random.default_rng(seed).spawn(20)]
        runs.append(matched_filter_nees(s, trajs, 100 + seed))
    nees = np.concatenate(runs)
    assert nees.shape == (120, 30)
    assert np.all(np.isfinite(nees)) and np.all(nees >= 0)
    assert abs(nees.mean() - 2.0) < 0.35
    assert abs(nees[:, 0].mean() - 2.0) < 0.75  # χ²₂ over 120 UEs: sd 2/√120 = 0.18
    assert np.var(nees.mean(axis=1), ddof=1) > 2 * 4 / 30
    # the same seed, the same values; another scenario's trajectories, a clear error
    again = matched_filter_nees(s, [draw_trajectory(s, 30, g)
                                    for g in np.random.default_rng(5).spawn(20)], 105)  # fmt: skip
    np.testing.assert_array_equal(again, runs[5])
    other = irslc.Scenario(cell_radius_m=12.0)
    with pytest.raises(InvalidInputError, match=r"^trajectories\[0\]: drawn in another"):
        matched_filter_nees(s, [draw_trajectory(other, 3, 1)])
    with pytest.raises(irslc.InvalidTypeError, match="^trajectories"):
        matched_filter_nees(s, 5)
    assert matched_filter_nees(s, draw_trajectory(s, 3, 1), 2).shape == (1, 3)  # one trajectory


def test_relaxation_infeasible_counts_the_frames_no_allocation_can_serve():
    """docs/model.md §10.5: a frame counts when even the LP relaxation with time sharing cannot
    meet both targets. Frames Algorithm 4 serves at the truth (plan_allocation's own verdict)
    never count; with a sum-rate target above the capacity of every subcarrier at P_max (the
    all-communication split, summed here), every marked frame counts; unmarked frames never.
    And a frame where Algorithm 4 is infeasible but the relaxation is not (a sensing target
    between the largest each can meet, found by bisection here) does not count."""
    from irslc.experiments.tracking import relaxation_infeasible
    from irslc.gains import link_gains
    from irslc.planning import plan_allocation

    s = irslc.Scenario.paper()
    traj = draw_trajectory(s, 4, 3)
    served = np.array([[plan_allocation(s, t).sweep.best.feasible for t in traj.trials]])
    assert served.any()
    assert relaxation_infeasible([traj], served) == 0
    caps = [np.sum(np.log2(1 + s.p_max_w * link_gains(s, t, direction=t.ue_angle).sinr_com))
            for t in traj.trials]  # fmt: skip
    hard = s.replace(c_min_bits=1.01 * max(caps))
    hard_traj = dataclasses.replace(traj, scenario=hard)
    marks = np.array([[True, False, True, True]])
    assert relaxation_infeasible([hard_traj], marks) == 3
    assert relaxation_infeasible([hard_traj], np.zeros((1, 4), bool)) == 0
    from irslc import InvalidInputError, InvalidTypeError

    with pytest.raises(InvalidInputError, match="^frames"):
        relaxation_infeasible([traj], np.ones((2, 4), bool))
    with pytest.raises(InvalidInputError, match="^frames"):
        relaxation_infeasible([traj], [[1, 0, 1, 1]])
    with pytest.raises(InvalidTypeError, match="^trajectories"):
        relaxation_infeasible(traj, marks)
    with pytest.raises(InvalidInputError, match="^trajectories"):
        relaxation_infeasible([traj, hard_traj], np.ones((2, 4), bool))  # two scenarios

    def alg4_ok(g, i):
        return irslc.minimize_energy(g.sinr_com, g.sinr_rad, c_min=s.c_min_bits, i_min=i,
                                     p_max=s.p_max_w).best.feasible  # fmt: skip

    def lp_ok(g, i):
        return irslc.dual_bound(g.sinr_com, g.sinr_rad, c_min=s.c_min_bits, i_min=i,
                                p_max=s.p_max_w).status != "infeasible"  # fmt: skip

    def largest(ok, g, lo, hi):  # the largest I_min with ok(g, I_min), ok monotone, to 1e-9
        while hi - lo > 1e-9 * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(g, mid) else (lo, mid)
        return lo

    window = None
    for k, t in enumerate(traj.trials):
        g = link_gains(s, t, direction=t.ue_angle)
        alg4 = largest(alg4_ok, g, s.i_min_bits, 1e5)
        lp = largest(lp_ok, g, s.i_min_bits, 1e5)
        assert lp >= alg4 * (1 - 1e-9)  # the relaxation meets every target a split meets
        if lp > alg4 * (1 + 1e-6):
            window = (k, 0.5 * (alg4 + lp))
            break
    assert window is not None, "no frame with a gap between Algorithm 4 and the relaxation"
    k, i_mid = window
    gap_traj = dataclasses.replace(traj, scenario=s.replace(i_min_bits=i_mid))
    gk = link_gains(s, traj.trials[k], direction=traj.trials[k].ue_angle)
    assert not alg4_ok(gk, i_mid) and lp_ok(gk, i_mid)
    one = np.zeros((1, 4), bool)
    one[0, k] = True
    assert relaxation_infeasible([gap_traj], one) == 0


def test_a_track_lost_without_fixes_reports_its_prediction_then_the_cell(monkeypatch):
    """docs/model.md §10.5: when no fix is usable (here from frame 4 on: the measurement
    covariance withheld, as for a singular FIM), the track coasts; on the frame it is lost it
    reports its coasted prediction (the last posterior, widened by coasting), and after it,
    with neither track nor fix, the second moment of the UE region about the search's point.
    Before this, that frame reported the unconverged search's point with σ = 1 m per axis
    (one frame of fresh seed 27182818 had NEES 3170 so)."""
    real = tracking.measurement_covariance
    calls = []

    def withheld(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs) if len(calls) <= 4 else None

    monkeypatch.setattr(tracking, "measurement_covariance", withheld)
    traj = draw_trajectory(S, 10, 8)
    tk = track(S, traj, 4, max_coast=3, switch=False)
    st = list(tk.status)
    assert st[:4] == ["init", "updated", "updated", "updated"]
    assert st[4:7] == ["no-fix"] * 3 and st[7] == "no-fix"  # lost at 6; 7 re-acquires nothing
    sig = tk.sigma
    assert sig[4] < sig[5] < sig[6] < 1.0  # the coasted prediction widens, frame by frame
    assert tk.nees[6] < 30 and tk.position_error[6] < 0.5
    cell = tracking.region_second_moment(S, tk.estimates[7])
    np.testing.assert_allclose(tk.covariances[7], cell, rtol=1e-12)
    assert sig[7] > 5.0


def test_the_region_second_moment_is_that_of_uniform_draws_over_the_ue_region():
    """region_second_moment (docs/model.md §10.5) against 4·10⁵ points drawn uniformly in the
    bounding box of the cell and kept when inside the UE region (range [d_min, R], angle
    [max(θ_min, −90°), θ_max] from the array axis), written out here: 5 standard errors."""
    s = S
    rng = np.random.default_rng(3)
    q0 = np.asarray(s.bs_position_m, dtype=float)
    ex, ey = np.asarray(s.axis, dtype=float), np.asarray(s.normal, dtype=float)
    pts = q0 + rng.uniform(-s.cell_radius_m, s.cell_radius_m, size=(400_000, 2))
    r = pts - q0
    d = np.hypot(r[:, 0], r[:, 1])
    ang = np.arctan2(r @ ey, r @ ex)
    lo = max(np.radians(s.angle_min_deg), -np.pi / 2)
    keep = (d >= s.min_distance_m) & (d <= s.cell_radius_m) & (ang >= lo)
    keep &= ang <= np.radians(s.angle_max_deg)
    q = pts[keep]
    point = np.array([3.0, 20.0])
    e = q - point
    want = e.T @ e / len(e)
    prods = np.stack([e[:, 0] ** 2, e[:, 0] * e[:, 1], e[:, 1] ** 2])
    se = prods.std(axis=1) / np.sqrt(len(e))
    got = tracking.region_second_moment(s, point)
    from irslc import InvalidInputError

    with pytest.raises(InvalidInputError, match="^point"):
        tracking.region_second_moment(s, [np.nan, 1.0])
    with pytest.raises(InvalidInputError, match="^point"):
        tracking.region_second_moment(s, [1.0])
    assert np.allclose(got, got.T)
    diff = np.abs(
        np.array([got[0, 0], got[0, 1], got[1, 1]]) - [want[0, 0], want[0, 1], want[1, 1]]
    )
    assert np.all(diff < 5 * se), (diff, se)


def test_the_outlier_hypothesis_is_bayes_rule_on_two_gaussians():
    """§10.4: w = ε N(z; x⁻, P + R + ℓ²I) / [(1 − ε) N(z; x⁻, P + R) + ε N(z; x⁻, P + R + ℓ²I)],
    written here with the Gaussian densities in full (2π factors included), and the position
    posterior under the hypothesis is the Kalman update with the noise R + ℓ² I."""

    def density(nu, s):
        return math.exp(-0.5 * nu @ np.linalg.solve(s, nu)) / (
            2 * math.pi * math.sqrt(np.linalg.det(s))
        )

    xp = np.array([3.0, 20.0])
    p = np.array([[0.5, 0.1], [0.1, 0.3]])
    r = np.array([[0.01, 0.0], [0.0, 0.02]])
    for z, eps, ell in [
        ((3.2, 20.1), 0.01, 2.0),
        ((4.5, 21.0), 0.006, 1.5),
        ((3.0, 20.0), 0.2, 3.0),
    ]:
        z = np.array(z)
        w, m, c = tracking.outlier_hypothesis(xp, p, z, r, share=eps, spread=ell)
        so = p + r + ell**2 * np.eye(2)
        a, b = (1 - eps) * density(z - xp, p + r), eps * density(z - xp, so)
        assert w == pytest.approx(b / (a + b), rel=1e-12)
        # the information form of the same update: (P⁻¹ + (R + ℓ²I)⁻¹)⁻¹
        cinfo = np.linalg.inv(np.linalg.inv(p) + np.linalg.inv(r + ell**2 * np.eye(2)))
        np.testing.assert_allclose(c, cinfo, rtol=1e-12)
        np.testing.assert_allclose(m, xp + cinfo @ np.linalg.solve(r + ell**2 * np.eye(2), z - xp),
                                   rtol=1e-12)  # fmt: skip
    # no outliers: weight 0; a fix far beyond P + R: the hypothesis takes over
    assert tracking.outlier_hypothesis(xp, p, xp + 0.1, r, share=0.0)[0] == 0.0
    assert tracking.outlier_hypothesis(xp, p, xp + 6.0, r, share=0.01, spread=2.0)[0] > 0.99
    for kw, name in [({"share": 1.0}, "share"), ({"share": math.nan}, "share"),
                     ({"spread": 0.0}, "spread"), ({"spread": math.inf}, "spread")]:  # fmt: skip
        with pytest.raises(irslc.InvalidInputError, match=f"^{name}"):
            tracking.outlier_hypothesis(xp, p, xp, r, **kw)


def test_the_planner_covers_the_outlier_hypothesis_with_its_share_of_draws():
    """A weight-0 hypothesis leaves the plan as it is (the same draws); one of weight 0.05, 2 m
    further out than the posterior mean, must be covered at confidence 0.99 (5 % of the draws
    lie there), so the plan costs more; the generator's stream goes on as without it; malformed
    triples raise an error naming `outlier`."""
    t = irslc.draw_trial(S, 8)
    cov = np.diag([0.02, 0.01])
    base = plan_robust(S, t, t.ue_position, cov, confidence=0.99, n_samples=256, rng=5)
    # 2 m further from the BS (at its origin): weaker gains there
    far = t.ue_position * (1 + 2.0 / np.linalg.norm(t.ue_position))
    same = plan_robust(S, t, t.ue_position, cov, confidence=0.99, n_samples=256, rng=5,
                       outlier=(0.0, far, np.eye(2)))  # fmt: skip
    assert same.energy == base.energy and same.margin == base.margin
    wide = plan_robust(S, t, t.ue_position, cov, confidence=0.99, n_samples=256, rng=5,
                       outlier=(0.05, far, 0.25 * np.eye(2)))  # fmt: skip
    assert wide.energy > base.energy and wide.margin > base.margin
    # the outlier draws reuse the core draws' normals: the stream goes on as without them
    g1, g2 = np.random.default_rng(6), np.random.default_rng(6)
    plan_robust(S, t, t.ue_position, cov, confidence=0.99, rng=g1,
                outlier=(0.05, far, 0.25 * np.eye(2)))  # fmt: skip
    plan_robust(S, t, t.ue_position, cov, confidence=0.99, rng=g2)
    assert g1.standard_normal() == g2.standard_normal()
    nan = np.full((2, 2), np.nan)
    not_pd = np.array([[1.0, 2.0], [2.0, 1.0]])
    bads = [(1.5, far, np.eye(2)), (0.1, far[:1], np.eye(2)), (0.1, far, nan), (0.1, far, not_pd),
            ("0.1", far, np.eye(2)), (True, far, np.eye(2)), (0.1, far), "w"]  # fmt: skip
    for bad in bads:
        with pytest.raises(irslc.InvalidInputError, match="^outlier"):
            plan_robust(S, t, t.ue_position, cov, confidence=0.99, outlier=bad)


def test_the_tracker_keeps_the_outlier_hypothesis_of_its_last_accepted_fix(monkeypatch):
    """With OUTLIER_SHARE > 0 an accepted update sets Tracker.outlier from the prediction, the
    fix and the covariance the update gave it; predict clears it; a gated fix sets none; with
    OUTLIER_SCALE_M > 0 the prior ε shrinks with the predicted spread."""
    monkeypatch.setattr(tracking, "OUTLIER_SHARE", 0.01)
    monkeypatch.setattr(tracking, "OUTLIER_SCALE_M", 0.0)
    tr = Tracker(S, np.array([0.0, 30.0, 0.0, 1.0]), np.diag([0.04, 0.04, 1.0, 1.0]))
    tr.predict()
    assert tr.outlier is None
    xp, pp = tr.state[:2].copy(), tr.covariance[:2, :2].copy()
    z, r = np.array([0.05, 30.02, 1.0]), np.diag([0.01, 0.01, 0.04])
    upd = tr.update(z, r)
    assert upd.accepted and tr.outlier is not None
    kappa = tracking.bias_ratio(r)
    want = tracking.outlier_hypothesis(xp, pp, z[:2], r[:2, :2] * (1 + kappa))
    assert tr.outlier[0] == want[0]
    np.testing.assert_array_equal(tr.outlier[1], want[1])
    np.testing.assert_array_equal(tr.outlier[2], want[2])
    tr.predict()
    assert tr.outlier is None
    assert not tr.update(np.array([40.0, 10.0, 1.0]), r).accepted
    assert tr.outlier is None
    # with σ₀ > 0 the prior ε scales with the predicted spread: ε σ⁻²/(σ⁻² + σ₀²)
    monkeypatch.setattr(tracking, "OUTLIER_SCALE_M", 0.3)
    tr.predict()
    var = float(np.trace(tr.position_covariance))
    xp, pp = tr.state[:2].copy(), tr.covariance[:2, :2].copy()
    assert tr.update(z, r).accepted
    eps = 0.01 * var / (var + 0.09)
    want = tracking.outlier_hypothesis(xp, pp, z[:2], r[:2, :2] * (1 + kappa), share=eps)
    assert (
        tr.outlier[0] == want[0]
        and tr.outlier[0]
        < 0.5 * tracking.outlier_hypothesis(xp, pp, z[:2], r[:2, :2] * (1 + kappa), share=0.01)[0]
    )


def test_an_appended_extra_confidence_leaves_the_others_planners_alone():
    """experiments.tracking.CONFIDENCES appends its finer points (session 16) so that the
    confidences before them keep their planner streams: one stream per extra confidence, in
    order (docs/model.md §10.5)."""
    s = irslc.Scenario.paper().replace(n_rx=4, n_scatterers=1)
    trajs = [irslc.draw_trajectory(s, 4, g) for g in np.random.default_rng(3).spawn(2)]
    a = irslc.track(s, trajs, rng=7, extra_confidences=[0.8, 0.99])
    b = irslc.track(s, trajs, rng=7, extra_confidences=[0.8, 0.99, 0.6])
    np.testing.assert_array_equal(a.extra_energy, b.extra_energy[..., :2])
    np.testing.assert_array_equal(a.extra_margin, b.extra_margin[..., :2])
    np.testing.assert_array_equal(a.energy, b.energy)
    # the stream matters: inserted in front instead, 0.6 takes the first extra stream, and its
    # margins are not those it had in the last position (the order is what keeps them)
    c = irslc.track(s, trajs, rng=7, extra_confidences=[0.6, 0.8, 0.99])
    assert not np.array_equal(c.extra_margin[..., 0], b.extra_margin[..., 2])


def test_worker_processes_run_the_callers_settings(monkeypatch):
    """A setting changed in the caller (here Q_SCALE) reaches track's spawned workers, whose
    modules start from the defaults (found by review: they ran the defaults)."""
    s = S
    trajs = [draw_trajectory(s, 5, np.random.SeedSequence(4, spawn_key=(u,))) for u in range(2)]
    default = track(s, trajs, 9)
    monkeypatch.setattr(tracking, "Q_SCALE", 4.0)
    one = track(s, trajs, 9)
    two = track(s, trajs, 9, workers=2)
    np.testing.assert_array_equal(one.nees, two.nees)
    np.testing.assert_array_equal(one.estimates, two.estimates)
    assert not np.array_equal(one.nees, default.nees)  # the setting matters on these frames


def test_applied_settings_are_per_block_restored_and_serialised(monkeypatch):
    """tracking.applied_settings: the block sees its settings, the module's come back (also
    after an exception), blocks in two threads do not see each other's, and numpy numbers are
    recorded as Python numbers."""
    import threading
    import time as _time

    base = tracking.tracker_settings()
    with pytest.raises(ZeroDivisionError), tracking.applied_settings({"Q_SCALE": 3.0}):
        assert tracking.Q_SCALE == 3.0
        _ = 1 / 0
    assert tracking.tracker_settings() == base
    seen: dict[float, list[float]] = {2.0: [], 5.0: []}

    def block(q):
        with tracking.applied_settings({"Q_SCALE": q}):
            for _ in range(20):
                seen[q].append(tracking.Q_SCALE)
                _time.sleep(0.001)

    threads = [threading.Thread(target=block, args=(q,)) for q in seen]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(v == [q] * 20 for q, v in seen.items()), seen
    assert tracking.tracker_settings() == base
    with pytest.raises(irslc.InvalidInputError, match="NOPE"):
        with tracking.applied_settings({"NOPE": 1}):
            pass
    monkeypatch.setattr(tracking, "PLAN_DOF", np.float32(5.0))
    monkeypatch.setattr(tracking, "CONFIRM_FIXES", np.int64(3))
    got = tracking.tracker_settings()
    assert got["PLAN_DOF"] == 5.0 and type(got["PLAN_DOF"]) is float
    assert got["CONFIRM_FIXES"] == 3 and type(got["CONFIRM_FIXES"]) is int


def test_summaries_are_strict_json(tmp_path):
    """write_json writes non-finite floats as null (JSON has no NaN or Infinity, and strict
    parsers refuse Python's tokens for them); irslc track's summary of one UE, whose intervals
    are undefined, parses strictly."""
    import json

    from irslc.cli import main
    from irslc.experiments.common import write_json

    def strict(text):
        def refuse(token):
            raise ValueError(f"non-standard JSON token {token}")

        return json.loads(text, parse_constant=refuse)

    write_json(tmp_path / "x.json", {"a": math.nan, "b": [math.inf, 1.0, (-math.inf,)], "c": 2})
    assert strict((tmp_path / "x.json").read_text()) == {"a": None, "b": [None, 1.0, [None]],
                                                          "c": 2}  # fmt: skip
    out = tmp_path / "one"
    assert main(["track", "--ues", "1", "--frames", "3", "--seed", "2", "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    summary = strict((out / "track_summary.json").read_text())
    assert summary["nees_ue_interval_95"] is None
    assert summary["nees_matched_filter"]["difference_interval_95"] is None
