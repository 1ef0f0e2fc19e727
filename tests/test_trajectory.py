"""The moving UE of docs/model.md §10.1: a trajectory stays in the scene, its paths follow the UE
over fixed buildings, its statistics are the model's, and it is reproducible."""

from __future__ import annotations

import numpy as np
import pytest

import irslc
from irslc.trajectory import Trajectory, draw_trajectory, speed_cap

S = irslc.Scenario.paper()


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_stays_in_the_region_with_capped_speed(seed):
    # a fast, agile UE over 20 s so that it meets the boundaries many times
    s = S.replace(accel_psd_m2s3=50.0, frame_interval_s=0.05)
    tr = draw_trajectory(s, 400, seed)
    q = tr.positions - np.array(s.bs_position_m)
    d = np.linalg.norm(q, axis=1)
    ang = np.degrees(np.arctan2(q[:, 1], q[:, 0]))
    assert np.all(d >= s.min_distance_m - 1e-9) and np.all(d <= s.cell_radius_m + 1e-9)
    assert np.all(ang >= s.angle_min_deg - 1e-9) and np.all(ang <= s.angle_max_deg + 1e-9)
    assert np.all(np.linalg.norm(tr.velocities, axis=1) <= speed_cap(s) + 1e-9)
    # it does move around: more than a cell radius in total
    assert np.sum(np.linalg.norm(np.diff(tr.positions, axis=0), axis=1)) > s.cell_radius_m


def test_paths_follow_the_ue_over_fixed_buildings():
    tr = draw_trajectory(S, 50, 11)
    q0 = np.array(S.bs_position_m)
    for t, q, v in zip(tr.trials, tr.positions, tr.velocities, strict=True):
        np.testing.assert_array_equal(t.scatterers, tr.trials[0].scatterers)
        d = np.linalg.norm(q - q0)
        lengths = (
            d + np.linalg.norm(q - t.scatterers, axis=1) + np.linalg.norm(t.scatterers - q0, axis=1)
        )
        np.testing.assert_allclose(t.path_lengths, np.r_[2 * d, lengths], rtol=1e-13)
        np.testing.assert_allclose(np.abs(t.alphas), 1 / t.path_lengths**2, rtol=1e-12)
        ang = np.arccos((q - q0) @ np.array(S.axis) / d)
        assert t.ue_angle == pytest.approx(ang, abs=1e-12)
        assert t.ue_speed == pytest.approx(v @ (q - q0) / d, abs=1e-12)  # the radial speed
        np.testing.assert_allclose(t.delays, t.path_lengths / S.speed_of_light_mps, rtol=1e-15)


def test_motion_statistics_are_the_nearly_constant_velocity_model():
    """Velocity increments over one frame have variance q T_f per axis and are white (a large
    cell and a high speed cap; the rare reflected steps are left out)."""
    s = S.replace(cell_radius_m=5000.0, speed_max_mps=100.0, speed_min_mps=0.0,
                  accel_psd_m2s3=4.0, frame_interval_s=0.02)  # fmt: skip
    dv = np.concatenate([np.diff(draw_trajectory(s, 400, seed).velocities, axis=0)
                         for seed in range(5)])  # fmt: skip
    expected = s.accel_psd_m2s3 * s.frame_interval_s
    keep = np.all(np.abs(dv) < 8 * np.sqrt(expected), axis=1)  # a reflection flips ~v
    assert keep.mean() > 0.99
    var = dv[keep].var(axis=0)
    # ~1990 increments per axis: the sample variance is within 10 % with probability > 0.999
    np.testing.assert_allclose(var, expected, rtol=0.1)
    assert abs(np.corrcoef(dv[keep][:-1, 0], dv[keep][1:, 0])[0, 1]) < 0.1  # white


def test_shadowing_correlation_follows_distance_moved():
    s = S.replace(shadowing_corr_m=1e6)  # no decorrelation over a trajectory
    tr = draw_trajectory(s, 30, 2)
    sh = np.array([t.shadowing_db for t in tr.trials])
    assert np.ptp(sh) < 0.01 * np.sqrt(s.shadowing_var_db2)
    s2 = S.replace(shadowing_corr_m=1e-3)  # decorrelates within a frame
    sh2 = np.array([t.shadowing_db for t in draw_trajectory(s2, 400, 2).trials])
    assert sh2.std() == pytest.approx(np.sqrt(s2.shadowing_var_db2), rel=0.15)


def test_reproducible_and_seed_dependent():
    a, b = draw_trajectory(S, 20, 9), draw_trajectory(S, 20, 9)
    np.testing.assert_array_equal(a.positions, b.positions)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        np.testing.assert_array_equal(ta.tap_gains, tb.tap_gains)
        np.testing.assert_array_equal(ta.alphas, tb.alphas)
    assert not np.array_equal(a.positions, draw_trajectory(S, 20, 10).positions)
    assert isinstance(a, Trajectory) and len(a) == 20 and len(repr(a)) < 300


@pytest.mark.parametrize(
    "kwargs, name",
    [({"n_frames": 0}, "n_frames"), ({"n_frames": 10**7}, "n_frames"), ({"n_frames": 2.5}, "n_frames"),
     ({"rng": -1}, "rng")],
)  # fmt: skip
def test_bad_input(kwargs, name):
    args = {"n_frames": 5} | kwargs
    with pytest.raises(irslc.InvalidInputError, match=name):
        draw_trajectory(S, **args)
    with pytest.raises(irslc.InvalidInputError, match="scenario"):
        draw_trajectory(None, 5)


@pytest.mark.parametrize(
    "field, value",
    [("frame_interval_s", 0.0), ("frame_interval_s", 100.0), ("accel_psd_m2s3", -1.0),
     ("accel_psd_m2s3", float("nan")), ("shadowing_corr_m", 0.0)],
)  # fmt: skip
def test_scenario_fields_are_validated(field, value):
    with pytest.raises(irslc.InvalidInputError, match=field):
        S.replace(**{field: value})
