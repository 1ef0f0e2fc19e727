"""Location sensing: Algorithm 1 acceptance on the calibrated paper preset (issue 3).

Monte Carlo studies use fixed seeds and >= 200 trials per cell; the numbers they assert are the
acceptance criteria of the issue, not values tuned to the code.
"""

import numpy as np
import pytest

import irslc
from irslc.bound import crlb
from irslc.localization import draw_prior, locate, locate_batch

N_TRIALS = 200


def _study(n_ant: int, seed: int):
    s = irslc.Scenario.paper().replace(n_tx=n_ant, n_rx=n_ant)
    rng = np.random.default_rng(seed)
    trials = irslc.draw_trials(s, N_TRIALS, rng)
    echoes = irslc.simulate_echoes(s, trials, rng)
    truth = np.array([[*t.ue_position, t.ue_speed] for t in trials])
    pebs = np.array([crlb(s, t, echoes[i]).peb for i, t in enumerate(trials)])
    priors = np.array([draw_prior(s, t, rng) for t in trials])
    return s, trials, echoes, truth, pebs, priors


@pytest.fixture(scope="module", params=[8, 4], ids=["8+8", "4+4"])
def study(request):
    return _study(request.param, seed=1000 + request.param)


def test_noise_free_recovery_from_automatic_initialiser():
    s = irslc.Scenario.paper()
    rng = np.random.default_rng(77)
    trials = irslc.draw_trials(s, N_TRIALS, rng)
    echoes = irslc.simulate_echoes(s, trials, rng, noise=False)
    est = locate_batch(s, echoes)
    truth = np.array([[*t.ue_position, t.ue_speed] for t in trials])
    pos_err = np.linalg.norm(est.position - truth[:, :2], axis=1)
    speed_err = np.abs(est.speed - truth[:, 2])
    ok = (pos_err <= 1e-6) & (speed_err <= 1e-6)
    print(
        f"noise-free K=2 8+8: recovered {ok.mean():.3f}; failures' errors {np.sort(pos_err[~ok])}"
    )
    assert ok.mean() >= 0.95


@pytest.mark.parametrize("mode", ["prior", "auto"])
def test_efficiency_against_the_bound(study, mode):
    s, trials, echoes, truth, pebs, priors = study
    est = locate_batch(s, echoes, priors=priors if mode == "prior" else None)
    err = np.linalg.norm(est.position - truth[:, :2], axis=1)
    ratio = err / pebs
    rmse, rms_peb = np.sqrt(np.mean(err**2)), np.sqrt(np.mean(pebs**2))
    outliers = np.mean(ratio > 10)
    print(
        f"{s.n_tx}+{s.n_rx} {mode}: median err/PEB {np.median(ratio):.3f}, RMSE/RMS-PEB"
        f" {rmse / rms_peb:.3f}, outliers {outliers:.3f}, median PEB {np.median(pebs):.4f} m"
    )
    assert np.median(ratio) <= 1.3
    assert rmse <= 1.5 * rms_peb
    if mode == "auto":
        assert outliers <= 0.05


def test_calibrated_preset_peb_in_paper_range():
    """docs/model.md §8: the median PEB for 8 + 8 antennas falls in 0.05–0.2 m (the paper's range)."""
    _, _, _, _, pebs, _ = _study(8, seed=5)
    assert 0.05 <= np.median(pebs) <= 0.2


def test_single_locate_matches_batch_and_accepts_arrays():
    s = irslc.Scenario.paper()
    t = irslc.draw_trial(s, 3)
    e = irslc.simulate_echo(s, t, 4)
    prior = draw_prior(s, t, 5)
    one = locate(s, e, prior=prior)
    arr = locate(s, e.y, x=e.x, prior=prior)
    np.testing.assert_array_equal(one.position, arr.position)
    assert one.aoa == pytest.approx(np.arccos(one.position[0] / np.linalg.norm(one.position)))
    assert (
        one.gains.shape == (3,) and one.idr_angles.shape == (2,) and one.idr_lengths.shape == (2,)
    )
    assert isinstance(one.converged, bool) and isinstance(one.reason, str)


def test_not_converging_is_a_status_not_an_error():
    s = irslc.Scenario.paper()
    rng = np.random.default_rng(9)
    noise = np.sqrt(s.sense_noise_variance_w / 2) * (
        rng.standard_normal((20, 10, 10, 8)) + 1j * rng.standard_normal((20, 10, 10, 8))
    )
    x = np.stack([irslc.transmit_block(s, rng, direction=1.0) for _ in range(20)])
    est = locate_batch(s, (noise, x))  # pure noise: no UE at all
    assert len(est) == 20 and len(est.reason) == 20
    assert est.converged.dtype == bool
    t = irslc.draw_trial(s, 1)
    e = irslc.simulate_echo(s, t, 1)
    capped = locate(s, e, prior=draw_prior(s, t, 2), max_iter=1)
    assert capped.converged is False and capped.reason == "max_iter reached"


@pytest.mark.parametrize(
    "kwargs,arg",
    [
        ({"method": "capon"}, "method"),
        ({"prior": [1.0, np.nan, 0.0]}, "prior"),
        ({"prior": [1.0, -5.0, 0.0]}, "prior"),
        ({"prior": [1.0, 5.0]}, "prior"),
        ({"max_iter": 0}, "max_iter"),
        ({"tol": -1.0}, "tol"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(kwargs, arg):
    s = irslc.Scenario.paper()
    t = irslc.draw_trial(s, 3)
    e = irslc.simulate_echo(s, t, 4)
    with pytest.raises(irslc.InvalidInputError, match=arg):
        locate(s, e, **kwargs)


def test_bad_frames_raise_value_error_naming_them():
    s = irslc.Scenario.paper()
    t = irslc.draw_trial(s, 3)
    e = irslc.simulate_echo(s, t, 4)
    y = e.y.copy()
    y[0, 0, 0] = np.nan
    with pytest.raises(irslc.InvalidInputError, match="y"):
        locate(s, y, x=e.x)
    with pytest.raises(irslc.InvalidInputError, match="x"):
        locate(s, e.y, x=np.full_like(e.x, np.inf))
    with pytest.raises(irslc.InvalidInputError, match="y"):
        locate(s, e.y[:, :, :4], x=e.x)
    with pytest.raises(irslc.InvalidInputError, match="x"):
        locate(s, e.y)
    k1 = s.replace(n_scatterers=1)
    with pytest.raises(irslc.InvalidInputError, match="K"):
        crlb(k1, t, e)
    with pytest.raises(irslc.InvalidInputError, match="method"):
        locate(s, e, method="nope")


@pytest.mark.parametrize("method", ["music", "esprit"])
@pytest.mark.parametrize("n_ant", [8, 4])
def test_baselines_recover_a_single_noise_free_path(method, n_ant):
    s = irslc.Scenario.paper().replace(n_scatterers=0, n_tx=n_ant, n_rx=n_ant)
    rng = np.random.default_rng(31)
    trials = irslc.draw_trials(s, 40, rng)
    est = locate_batch(s, irslc.simulate_echoes(s, trials, rng, noise=False), method=method)
    err = np.linalg.norm(est.position - np.array([t.ue_position for t in trials]), axis=1)
    assert err.max() <= 1e-6


N_FIG3 = 1000


@pytest.fixture(scope="module", params=[8, 4], ids=["8+8", "4+4"])
def fig3_study(request):
    """The Fig. 3 comparison's frames: N_FIG3 UEs per array (same seed scheme as ``study``).

    1000 rather than 200 trials: the 90th percentile of a heavy-tailed error is a noisy
    statistic. At 4 + 4 with 200 trials its paired-bootstrap 95 % interval for Algorithm 1 minus
    MUSIC was [−0.84, +1.66] m around +0.18 m (seed 1004: 3.01 m vs 2.82 m), i.e. a coin toss;
    with 1000 trials the same comparison is resolved.
    """
    n_ant = request.param
    s = irslc.Scenario.paper().replace(n_tx=n_ant, n_rx=n_ant)
    rng = np.random.default_rng(1000 + n_ant)
    trials = irslc.draw_trials(s, N_FIG3, rng)
    echoes = irslc.simulate_echoes(s, trials, rng)
    return s, echoes, np.array([t.ue_position for t in trials])


def test_proposed_beats_music_and_esprit(fig3_study):
    """The paper's Fig. 3 claim, on the same frames: median and 90th-percentile location error,
    automatic initialiser (no prior), at 8 + 8 and 4 + 4."""
    s, echoes, truth = fig3_study
    stats = {}
    for method in ("proposed", "music", "esprit"):
        est = locate_batch(s, echoes, method=method)
        err = np.linalg.norm(est.position - truth, axis=1)
        stats[method] = (np.median(err), np.percentile(err, 90))
    print(
        f"{s.n_tx}+{s.n_rx}, {N_FIG3} trials: "
        + ", ".join(f"{m} median {a:.4f} m p90 {b:.4f} m" for m, (a, b) in stats.items())
    )
    for m in ("music", "esprit"):
        assert stats["proposed"][0] < stats[m][0]
        assert stats["proposed"][1] < stats[m][1]
