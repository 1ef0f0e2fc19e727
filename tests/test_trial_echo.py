"""Trials, echoes and link gains through the public API."""

import numpy as np
import pytest

import irslc
from irslc import Scenario, draw_trial, draw_trials, link_gains, simulate_echo, simulate_echoes


def _same_trial(a, b):
    return (
        all(
            np.array_equal(getattr(a, f), getattr(b, f))
            for f in (
                "ue_position",
                "scatterers",
                "path_lengths",
                "alphas",
                "tap_gains",
                "tap_delays",
            )
        )
        and a.ue_speed == b.ue_speed
    )


def test_same_seed_bit_identical_different_seed_different():
    s = Scenario.paper()
    a = draw_trial(s, 11)
    b = draw_trial(s, np.random.default_rng(11))
    c = draw_trial(s, 12)
    assert _same_trial(a, b)
    assert not _same_trial(a, c)
    ea = simulate_echo(s, a, 5)
    eb = simulate_echo(s, b, 5)
    ec = simulate_echo(s, a, 6)
    assert np.array_equal(ea.y, eb.y) and np.array_equal(ea.x, eb.x)
    assert not np.array_equal(ea.y, ec.y)


def test_geometry_per_model(rng):
    s = Scenario.paper()
    for t in draw_trials(s, 200, rng):
        assert s.min_distance_m <= t.ue_distance <= s.cell_radius_m
        assert np.radians(s.angle_min_deg) <= t.ue_angle <= np.radians(s.angle_max_deg)
        assert t.ue_position[1] > 0  # in front of the array (default frame)
        assert np.all(np.linalg.norm(t.scatterers - t.ue_position, axis=1) >= 1.0)
        assert np.all(t.path_lengths[1:] >= t.path_lengths[0] - 1e-9)  # DR first
        assert np.all(np.abs(t.alphas[1:]) <= np.abs(t.alphas[0]) + 1e-18)  # DR strongest
        assert s.speed_min_mps <= t.ue_speed <= s.speed_max_mps
    t = draw_trial(s, rng, distance=30.0, angle=np.radians(20))
    assert t.ue_distance == pytest.approx(30.0)
    assert np.degrees(t.ue_angle) == pytest.approx(20.0)
    with pytest.raises(irslc.InvalidInputError, match="angle"):
        draw_trial(s, rng, angle=4.0)
    # SPEC 7: None is fresh entropy; a wrong type or a negative seed names the argument.
    assert isinstance(draw_trial(s, None), type(t))
    with pytest.raises(irslc.InvalidTypeError, match="rng"):
        draw_trial(s, "seed")
    with pytest.raises(irslc.InvalidInputError, match="rng"):
        draw_trial(s, -1)


def test_rotated_array_frame(rng):
    s = Scenario.paper().replace(bs_position_m=(10.0, -3.0), bs_axis_deg=30.0)
    t = draw_trial(s, rng, distance=20.0, angle=np.radians(40.0))
    r = t.ue_position - np.array([10.0, -3.0])
    assert np.linalg.norm(r) == pytest.approx(20.0)
    assert np.degrees(np.arctan2(r[1], r[0])) == pytest.approx(70.0)


def test_noise_variance_matches_report():
    s = Scenario.paper()
    t = draw_trial(s, 3)
    n = 130  # 130 frames x 800 samples > 1e4
    trials = [t] * n
    noisy = simulate_echoes(s, trials, 9)
    clean = simulate_echoes(s, trials, 9, noise=False)  # same symbols: same rng stream order
    assert np.array_equal(noisy.x, clean.x)
    d = (noisy.y - clean.y).ravel()
    assert d.size >= 10_000
    assert np.mean(np.abs(d) ** 2) == pytest.approx(noisy.noise_variance, rel=0.05)
    assert abs(np.mean(d.real**2) - np.mean(d.imag**2)) < 0.05 * noisy.noise_variance
    assert clean.noise_variance == 0.0


def test_batch_equals_single():
    s = Scenario.paper().replace(n_scatterers=1)
    trials = draw_trials(s, 4, 2)
    batch = simulate_echoes(s, trials, 8, noise=False)
    for i, t in enumerate(trials):
        one = simulate_echo(s, t, 0, noise=False, prior_direction=float(batch.prior_direction[i]))
        # the steered x differs by the random symbols; rebuild the echo from batch.x instead
        f = irslc._core.columns(s.frame(), batch.x[i], t.state_vector())
        y = (f @ t.equivalent_gains(s)).reshape(one.y.shape)
        np.testing.assert_allclose(batch.y[i], y, rtol=0, atol=1e-12 * np.abs(y).max())


def test_paper_beam_and_shapes():
    s = Scenario.paper().replace(beam="paper")
    t = draw_trial(s, 1)
    e = simulate_echo(s, t, 1)
    assert e.y.shape == (10, 10, 8) and e.x.shape == (10, 10, 8) and e.beam == "paper"
    np.testing.assert_allclose(
        e.x[0, 0], np.sqrt(s.sensing_power_w) * np.exp(-1j * np.pi * np.arange(8)) / np.sqrt(10)
    )
    with pytest.raises(irslc.InvalidInputError, match="beam"):
        simulate_echo(s, t, 1, beam="omni")


def test_k_mismatch_raises():
    t = draw_trial(Scenario.paper(), 1)
    with pytest.raises(irslc.InvalidInputError, match="K"):
        simulate_echo(Scenario.paper().replace(n_scatterers=1), t, 1)


def test_link_gains_shapes_and_selectivity():
    s = Scenario.paper()
    t = draw_trial(s, 4)
    g = link_gains(s, t)
    assert g.sinr_rad.shape == g.sinr_com.shape == (s.n_carriers,)
    assert np.all(g.sinr_rad > 0) and np.all(g.sinr_com > 0)
    # D4: the Rician downlink spreads the gain ratio across the band by several times
    ratio = g.sinr_com / g.sinr_rad
    assert ratio.max() / ratio.min() > 3
    # a flat downlink (no scattered taps) with a matched beam gives N_T β / noise exactly
    flat = s.replace(n_downlink_taps=0)
    tf = draw_trial(flat, 4)
    gf = link_gains(flat, tf)
    np.testing.assert_allclose(
        gf.sinr_com, s.n_tx * gf.beta / (s.com_noise_variance_w + s.interference_w), rtol=1e-12
    )
    # no buildings: sensing SINR = |α_0|² N_R G_n / noise with G_n = N_T for a matched beam
    k0 = s.replace(n_scatterers=0)
    t0 = draw_trial(k0, 4)
    g0 = link_gains(k0, t0)
    want = np.abs(t0.alphas[0]) ** 2 * s.n_rx * s.n_tx / s.sense_noise_variance_w
    np.testing.assert_allclose(g0.sinr_rad, want, rtol=1e-12)


def test_cli_simulate(capsys):
    from irslc.cli import main

    assert main(["simulate", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "UE" in out and "SINR" in out and "DR" in out
    assert main(["simulate", "--config", "/nonexistent.toml"]) == 2


def test_readme_python_example_runs():
    """The README's API example is executed as written."""
    import pathlib
    import re

    text = (pathlib.Path(__file__).parents[1] / "README.md").read_text()
    block = re.search(r"## Python API\n\n```python\n(.*?)```", text, re.S).group(1)
    exec(compile(block, "README.md", "exec"), {})
