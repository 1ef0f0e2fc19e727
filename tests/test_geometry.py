"""irslc.geometry: the one home of the array geometry (docs/model.md §2–§3)."""

import numpy as np
import pytest

import irslc
from irslc import echo, gains, geometry, localization, planning, trial

S = irslc.Scenario.paper()


def test_every_module_uses_the_one_geometry():
    # issue 11 Deliver 4: no borrowed or duplicated copies
    assert echo.steering is geometry.steering
    assert gains.steering is geometry.steering
    assert echo.subcarrier_frequencies is geometry.subcarrier_frequencies
    assert localization.aoa_of is geometry.aoa_of
    assert planning.aoa_of is geometry.aoa_of
    assert trial.to_world is geometry.to_world


def test_subcarrier_frequencies_eq2():
    f = geometry.subcarrier_frequencies(S)
    assert f.shape == (S.n_sense_subcarriers,)
    np.testing.assert_allclose(f, np.arange(1, S.n_sense_subcarriers + 1) * S.subcarrier_spacing_hz)
    assert geometry.subcarrier_frequencies(S, 3).shape == (3,)


def test_steering_eq3_4():
    f = geometry.subcarrier_frequencies(S)
    a = geometry.steering(S, 8, np.pi / 2, f)
    assert a.shape == (f.size, 8)
    np.testing.assert_allclose(a, 1.0, atol=1e-12)  # broadside: cos = 0
    phi = 0.7
    kappa = 2 * np.pi * (S.carrier_hz + f) * S.element_spacing_m / S.speed_of_light_mps
    np.testing.assert_allclose(geometry.wavenumbers(S, f), kappa, rtol=1e-15)
    ref = np.exp(-1j * kappa[:, None] * np.arange(8)[None, :] * np.cos(phi))
    np.testing.assert_allclose(geometry.steering(S, 8, phi, f), ref, rtol=0, atol=1e-12)
    # a ULA sees cos θ only: θ and π − θ give conjugate vectors
    np.testing.assert_allclose(geometry.steering(S, 8, np.pi - phi, f), ref.conj(), atol=1e-12)


@pytest.mark.parametrize("axis_deg", [0.0, 30.0, -75.0])
def test_world_array_round_trip(axis_deg):
    s = S.replace(bs_axis_deg=axis_deg, bs_position_m=(3.0, -2.0))
    d = np.array([5.0, 20.0, 100.0])
    a = np.radians([10.0, 90.0, 170.0])
    q = geometry.to_world(s, d, a)
    assert q.shape == (3, 2)
    dd, aa = geometry.array_polar(s, q)
    np.testing.assert_allclose(dd, d, rtol=1e-13)
    np.testing.assert_allclose(aa, a, rtol=1e-12)
    np.testing.assert_allclose(geometry.aoa_of(s, q), a, rtol=1e-12)
    np.testing.assert_allclose(geometry.array_depth(s, q), d * np.sin(a), rtol=1e-12)
    # behind the array the depth is negative, the angle the mirror's
    back = 2 * np.array(s.bs_position_m) - q
    assert np.all(geometry.array_depth(s, back) < 0)


def test_trial_angles_are_aoa_of_positions():
    t = irslc.draw_trial(S.replace(n_scatterers=2), 3)
    assert t.ue_angle == geometry.aoa_of(S, t.ue_position)
    np.testing.assert_array_equal(t.aoas[1:], geometry.aoa_of(S, t.scatterers))
