"""A UE that moves: a nearly-constant-velocity trajectory through a fixed scene (docs/model.md §10.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from irslc._util import as_rng, check_int, require
from irslc.scenario import Scenario
from irslc.trial import Trial, _array_angle, draw_trial

#: Most frames one trajectory may hold.
MAX_FRAMES = 10**6


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A UE's path through one scene, frame by frame (docs/model.md §10.1).

    ``len(trajectory)`` is the number of frames F.

    Attributes
    ----------
    scenario : Scenario
        The cell it was drawn in (``irslc.track`` refuses a trajectory of another scenario).
    trials : list[Trial]
        One scene per frame: the buildings are fixed, the paths (delays, AoAs, α_k), the radial
        speed, the shadowing and the downlink taps follow the UE.
    positions : (F, 2) float64, m
        True UE positions Q_UE in the world frame.
    velocities : (F, 2) float64, m/s
        True UE velocities; the radial speed of frame f is ``trials[f].ue_speed``.
    times : (F,) float64, s
        f · T_f.
    """

    scenario: Scenario
    trials: list[Trial]
    positions: np.ndarray
    velocities: np.ndarray
    times: np.ndarray

    def __len__(self) -> int:
        return len(self.trials)

    def __repr__(self) -> str:
        return (
            f"Trajectory({len(self)} frames, T_f = {self.scenario.frame_interval_s:g} s, from"
            f" {np.round(self.positions[0], 2).tolist()} to {np.round(self.positions[-1], 2).tolist()} m)"
        )


def speed_cap(scenario: Scenario) -> float:
    """The largest UE speed of a trajectory, ``max(|v_min|, |v_max|)``.

    Parameters
    ----------
    scenario : Scenario
        Supplies the speed range [v_min, v_max] (``speed_min_mps``, ``speed_max_mps``), m/s.

    Returns
    -------
    float
        ``max(|v_min|, |v_max|)`` (m/s).
    """
    return max(abs(scenario.speed_min_mps), abs(scenario.speed_max_mps))


def _polar_basis(scenario: Scenario, q: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Range, angle from the array axis, and the radial / tangential unit vectors at q."""
    q0 = np.array(scenario.bs_position_m)
    r = q - q0
    d = float(np.linalg.norm(r))
    u = r / d
    ex, ey = np.array(scenario.axis), np.array(scenario.normal)
    a = float(np.arctan2(r @ ey, r @ ex))
    t = np.array([-u @ ey, u @ ex]) @ np.stack([ex, ey])  # u turned by +90° in the array frame
    return d, a, u, t


def _clearly_inside(scenario: Scenario, q: np.ndarray) -> bool:
    """Whether q is inside the UE region by a margin (1e-9 relative) that no rounding of
    :func:`_keep_inside`'s own test can cross (in plain floats: the fast path of every step of
    a trajectory and of the tracker's prediction, docs/model.md §10.1–10.2)."""
    q0x, q0y, exx, exy, eyx, eyy, d_lo, d_hi, a_lo, a_hi = _region_of(scenario)
    rx, ry = float(q[0]) - q0x, float(q[1]) - q0y
    d = math.hypot(rx, ry)
    a = math.atan2(rx * eyx + ry * eyy, rx * exx + ry * exy)
    return d_lo < d < d_hi and a_lo < a < a_hi


#: (scenario, the constants of :func:`_clearly_inside`) of the last scenario seen, replaced as
#: one tuple (a frozen scenario, kept by identity; a thread never reads one scenario's
#: constants under another's key)
_REGION: tuple[Any, Any] = (None, None)


def _region_of(s: Scenario) -> tuple[float, ...]:
    """Q_BS, e_x, e_y and the bounds of :func:`_clearly_inside` (range and angle, 1e-9 inside)."""
    global _REGION
    last = _REGION
    if last[0] is s:
        out: tuple[float, ...] = last[1]
        return out
    tol = 1e-9
    amin, amax = math.radians(s.angle_min_deg), math.radians(s.angle_max_deg)
    out = (*map(float, s.bs_position_m), *s.axis, *s.normal, s.min_distance_m * (1 + tol),
           s.cell_radius_m * (1 - tol), max(amin, -0.5 * math.pi) + tol, amax - tol)  # fmt: skip
    _REGION = (s, out)
    return out


def _keep_inside(scenario: Scenario, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reflect a step that left the annulus [d_min, R] × [angle_min, angle_max] back in
    (mirror the position across the boundary, flip the velocity component normal to it);
    (q, v) themselves when q is inside."""
    s = scenario
    if _clearly_inside(s, q):
        return q, v
    q0 = np.array(s.bs_position_m)
    ex, ey = np.array(s.axis), np.array(s.normal)
    lo, hi = s.min_distance_m, s.cell_radius_m
    amin, amax = np.radians(s.angle_min_deg), np.radians(s.angle_max_deg)
    for _ in range(8):  # a step crosses at most a few boundaries
        d, a, u, t = _polar_basis(s, q)
        vr, vt = v @ u, v @ t
        moved = False
        if d > hi:
            d, vr, moved = 2 * hi - d, -abs(vr), True
        elif d < lo:
            d, vr, moved = 2 * lo - d, abs(vr), True
        if a > amax or a < -np.pi / 2:  # behind the array on the far side counts as past amax
            a, vt, moved = 2 * amax - (a if a > 0 else a + 2 * np.pi), -abs(vt), True
        elif a < amin:
            a, vt, moved = 2 * amin - a, abs(vt), True
        if not moved:
            return q, v
        q = q0 + d * (np.cos(a) * ex + np.sin(a) * ey)
        _, _, u, t = _polar_basis(s, q)
        v = vr * u + vt * t
    return q, v


def _tap_correlation(scenario: Scenario, moved: float) -> float:
    """Correlation of the scattered downlink taps over ``moved`` metres: exp(−Δd / (λ/2))."""
    return float(np.exp(-moved / (0.5 * scenario.wavelength_m)))


def _scene_at(scenario: Scenario, first: Trial, q: np.ndarray, v: np.ndarray, shadow: float,
              taps: np.ndarray) -> Trial:  # fmt: skip
    """The trial of the fixed scene ``first`` with the UE at q moving at v."""
    s = scenario
    q0 = np.array(s.bs_position_m)
    d0 = float(np.linalg.norm(q - q0))
    scat = first.scatterers
    lengths = np.empty(first.n_scatterers + 1)
    lengths[0] = 2 * d0
    lengths[1:] = d0 + np.linalg.norm(q - scat, axis=1) + np.linalg.norm(scat - q0, axis=1)
    aoas = first.aoas.copy()
    aoas[0] = _array_angle(s, q)[1]
    # each path's carrier phase follows its length (ω_k + 2π ΔL_k / λ), the magnitude 1/L²
    phase = np.angle(first.alphas) + 2 * np.pi * (lengths - first.path_lengths) / s.wavelength_m
    alphas = np.exp(1j * phase) / lengths**2
    tap_angles = np.clip(first.tap_angles + (aoas[0] - first.aoas[0]), 1e-3, np.pi - 1e-3)
    return Trial(
        ue_position=q.copy(), ue_speed=float(v @ ((q - q0) / d0)), ue_distance=d0,
        ue_angle=float(aoas[0]), scatterers=scat, path_lengths=lengths,
        delays=lengths / s.speed_of_light_mps, aoas=aoas, alphas=alphas, shadowing_db=shadow,
        tap_gains=taps, tap_delays=first.tap_delays, tap_angles=tap_angles,
    )  # fmt: skip


def draw_trajectory(
    scenario: Scenario, n_frames: int, rng: np.random.Generator | int | None = None
) -> Trajectory:
    """Draw a UE trajectory of ``n_frames`` frames (docs/model.md §10.1).

    The first frame is :func:`irslc.draw_trial` (UE, buildings, phases, shadowing, taps); the
    UE's speed is drawn uniformly in [max(0, v_min), v_cap] (v_cap = ``max(|v_min|, |v_max|)``)
    with a uniform heading. Then, every T_f = ``scenario.frame_interval_s``, the state
    (x, y, vₓ, v_y) moves by the nearly-constant-velocity model with white acceleration of
    spectral density q = ``scenario.accel_psd_m2s3``; the speed is capped at v_cap, and a step
    that leaves the UE region (range [d_min, R], angle sector) is reflected back in. The
    shadowing follows an AR(1) with correlation exp(−Δd / ``shadowing_corr_m``) over the
    distance moved Δd, the scattered downlink taps one with exp(−Δd / (λ/2)).

    Parameters
    ----------
    scenario : Scenario
        The cell (its motion fields ``frame_interval_s``, ``accel_psd_m2s3``,
        ``shadowing_corr_m`` and the speed range).
    n_frames : int in [1, 10⁶]
        F, the number of frames.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of every draw (the first frame's scene first).

    Returns
    -------
    Trajectory
        F scenes of one fixed set of buildings, with the true positions, velocities and times.

    Raises
    ------
    InvalidInputError
        ``n_frames`` outside [1, 10⁶], a negative seed.
    InvalidTypeError
        ``scenario``, ``n_frames`` or ``rng`` of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> traj = irslc.draw_trajectory(s, 5, 1)
    >>> len(traj), traj.positions.shape, float(traj.times[1])  # T_f = 10 ms
    (5, (5, 2), 0.01)
    """
    s = require("scenario", scenario, Scenario, "an irslc.Scenario")
    n = check_int("n_frames", n_frames, low=1, high=MAX_FRAMES)
    rng = as_rng(rng)
    first = draw_trial(s, rng)
    vcap = speed_cap(s)
    speed = rng.uniform(max(0.0, s.speed_min_mps), vcap)
    heading = rng.uniform(-np.pi, np.pi)
    v = speed * np.array([np.cos(heading), np.sin(heading)])
    q = first.ue_position.astype(float).copy()
    dt, qpsd = s.frame_interval_s, s.accel_psd_m2s3
    # exact discretisation of white acceleration over dt, per axis: [[dt³/3, dt²/2], [dt²/2, dt]]
    cov = qpsd * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    chol = np.linalg.cholesky(cov + 1e-300 * np.eye(2)) if qpsd > 0 else np.zeros((2, 2))
    sigma_sh = np.sqrt(s.shadowing_var_db2)
    shadow, taps = first.shadowing_db, first.tap_gains.copy()
    trials = [_scene_at(s, first, q, v, shadow, taps)]
    positions, velocities = [q.copy()], [v.copy()]
    for _ in range(n - 1):
        w = chol @ rng.standard_normal((2, 2))  # rows: position, velocity noise; cols: x, y
        q_new = q + dt * v + w[0]
        v_new = v + w[1]
        sp = float(np.linalg.norm(v_new))
        if sp > vcap:
            v_new *= vcap / sp
        q_new, v_new = _keep_inside(s, q_new, v_new)
        moved = float(np.linalg.norm(q_new - q))
        rho = float(np.exp(-moved / s.shadowing_corr_m))
        shadow = rho * shadow + np.sqrt(1 - rho**2) * sigma_sh * rng.standard_normal()
        rt = _tap_correlation(s, moved)
        nt = taps.size
        fresh = (rng.normal(size=nt) + 1j * rng.normal(size=nt)) / np.sqrt(2 * max(nt, 1))
        taps = rt * taps + np.sqrt(1 - rt**2) * fresh
        q, v = q_new, v_new
        trials.append(_scene_at(s, first, q, v, float(shadow), taps.copy()))
        positions.append(q.copy())
        velocities.append(v.copy())
    return Trajectory(
        scenario=s, trials=trials, positions=np.array(positions),
        velocities=np.array(velocities), times=dt * np.arange(n),
    )  # fmt: skip
