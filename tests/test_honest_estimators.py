"""Issue 10 item 3: honest estimators (docs/model.md §4, *Honest output*). A zero or pure-noise
echo is not a target, a position the data cannot fix is not identifiable, and an echo far from
unit magnitude is rescaled, for all three methods."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import irslc
from irslc import InvalidInputError

S = irslc.Scenario.paper()
TRIAL = irslc.draw_trial(S, 1)
ECHO = irslc.simulate_echo(S, TRIAL, 2)
METHODS = ("proposed", "music", "esprit")


def _scaled(echo, factor, noise_variance=None):
    var = echo.noise_variance if noise_variance is None else noise_variance
    return dataclasses.replace(echo, y=echo.y * factor, noise_variance=var)


@pytest.mark.parametrize("method", METHODS)
def test_a_zero_echo_is_no_target(method):
    """Known failure esprit-zero-echo-converged-at-origin: ESPRIT returned the array origin
    marked converged, MUSIC a point."""
    loc = irslc.locate(S, _scaled(ECHO, 0.0), method=method)
    assert not loc.converged
    assert loc.reason.startswith("no target detected")
    assert np.all(np.isfinite(loc.position))
    # with σ² = 0 (noise-free) too: a zero echo is never a target
    assert not irslc.locate(S, _scaled(ECHO, 0.0, 0.0), method=method).converged


@pytest.mark.parametrize("method", METHODS)
def test_pure_noise_frames_are_no_target(method):
    """GLRT on the explained energy, P_FA ≤ 1e-3 by its union bound: 24 pure-noise frames of the
    scenario's noise variance, all flagged (docs/model.md §4: on 300 noise frames the largest T
    was well below the thresholds, 33.3 σ² for Algorithm 1 and 74.2 σ² for the baselines at
    8 + 8)."""
    rng = np.random.default_rng(20261216)
    var = S.sense_noise_variance_w
    trials = irslc.draw_trials(S, 24, 5)
    batch = irslc.simulate_echoes(S, trials, 6)
    noise = np.sqrt(var / 2) * (
        rng.standard_normal(batch.y.shape) + 1j * rng.standard_normal(batch.y.shape)
    )
    # a tuple (y, x) takes the scenario's noise variance
    out = irslc.locate_batch(S, (noise, batch.x), method=method)
    assert not np.any(out.converged)
    assert all(r.startswith("no target detected: explained energy") for r in out.reason)
    # the same frames with the target in them are detected and converge
    real = irslc.locate_batch(S, batch, method=method)
    assert np.all(real.converged), [
        r for r, c in zip(real.reason, real.converged, strict=True) if not c
    ]


def test_the_noise_variance_keyword():
    assert irslc.locate(S, ECHO).converged
    # a noise variance far above the echo's power: nothing is detected
    loud = irslc.locate(S, ECHO, noise_variance=1e6 * S.sense_noise_variance_w * 1e6)
    assert not loud.converged and loud.reason.startswith("no target detected")
    assert irslc.locate(S, ECHO, noise_variance=0.0).converged
    with pytest.raises(InvalidInputError, match="^noise_variance"):
        irslc.locate(S, ECHO, noise_variance=-1.0)
    with pytest.raises(InvalidInputError, match="^noise_variance"):
        irslc.locate_batch(S, (ECHO.y[None], ECHO.x[None]), noise_variance=np.nan)


@pytest.mark.parametrize("factor", [1e300, 1e-300])
@pytest.mark.parametrize("method", METHODS)
def test_an_echo_far_from_unit_magnitude_is_rescaled(method, factor):
    """Known failures music-huge-echo-converged-at-origin and core-subspace-huge-echo-nan:
    y · 1e300 overflowed the covariance. The estimate does not depend on the echo's scale (a
    power-of-two rescaling is exact; 1e±300 is not a power of two, so up to rounding)."""
    ref = irslc.locate(S, _scaled(ECHO, 1.0, 0.0), method=method)
    loc = irslc.locate(S, _scaled(ECHO, factor, 0.0), method=method)
    np.testing.assert_allclose(loc.position, ref.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(loc.gains, ref.gains * factor, rtol=1e-9)
    assert np.all(np.isfinite(loc.gains))
    if method == "proposed" and factor > 1:
        # ‖y − F ĥ‖² ≈ 1e-11 · 1e600 is beyond f64: inf, and then not "converged"
        assert loc.cost == np.inf and not loc.converged and "overflows" in loc.reason
    else:
        assert loc.converged, loc.reason
    # with the echo's own noise variance (1e-14 W), an echo 1e-300 times weaker is no target
    if factor < 1:
        assert not irslc.locate(S, _scaled(ECHO, factor), method=method).converged


def test_core_subspace_huge_echo_is_finite():
    e = irslc.simulate_echoes(S, [TRIAL], 2, noise=False)
    out = irslc._core.locate_batch(S.frame(), e.y * 1e300, e.x, "music", 2)
    fields = ("position", "speed", "aoa", "idr_lengths", "idr_angles", "gains")
    assert all(np.all(np.isfinite(getattr(out, f))) for f in fields)
    assert out.converged.tolist() == [True]


def test_one_plus_one_antennas_is_not_identifiable():
    """Known failure one-plus-one-antennas-converged-off: with one transmit and one receive
    antenna the echo fixes the range only (CRLB inf); Algorithm 1 said converged 64–71 m off."""
    s = S.replace(n_tx=1, n_rx=1)
    for seed in range(3):
        trial = irslc.draw_trial(s, seed)
        echo = irslc.simulate_echo(s, trial, seed + 10)
        assert not np.isfinite(irslc.crlb(s, trial, echo).peb)
        loc = irslc.locate(s, echo)
        assert not loc.converged
        assert loc.reason.startswith("not identifiable"), loc.reason
    # two receive antennas see the angle again
    s2 = S.replace(n_tx=1, n_rx=2)
    trial = irslc.draw_trial(s2, 0)
    assert not irslc.locate(s2, irslc.simulate_echo(s2, trial, 1)).reason.startswith(
        "not identifiable"
    )
