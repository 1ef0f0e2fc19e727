"""One Monte Carlo draw of the scene: UE, buildings, paths and the downlink (docs/model.md §2, §5)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from irslc._util import InvalidInputError, as_rng, brief_repr, check_int, check_scalar, require
from irslc.geometry import aoa_of, array_polar, to_world
from irslc.scenario import Scenario


@dataclass(frozen=True, eq=False)
class Trial:
    """A drawn scene: the UE, the K buildings, the K + 1 paths and the downlink taps.

    Positions are in the world frame (m); angles in radians from the array axis (the array
    frame, docs/model.md §2). Path k = 0 is the direct reflection (DR) off the UE, k = 1..K the
    indirect reflections (IDR) BS → UE → building k → BS. The arrays are read-only.

    Attributes
    ----------
    ue_position : (2,) float64, m
        UE position Q_UE.
    ue_speed : float, m/s
        Radial speed v_UE; Doppler f_d = 2 v f_c / c.
    ue_distance : float, m
        ‖Q_UE − Q_BS‖.
    ue_angle : float, rad
        φ = θ_0.
    scatterers : (K, 2) float64, m
        Building positions Q_k.
    path_lengths : (K+1,) float64, m
        Round-trip path lengths c·τ_k; [0] is the DR, 2‖Q_UE − Q_BS‖.
    delays : (K+1,) float64, s
        τ_k.
    aoas : (K+1,) float64, rad
        Arrival angles θ_k; θ_0 = φ.
    alphas : (K+1,) complex128
        Path gains α_k = e^{jω_k} / (c τ_k)², ω_k ~ U[−π, π) (Section V).
    shadowing_db : float, dB
        ζ of eq. (5), ζ ~ N(0, σ_ζ²).
    tap_gains : (L,) complex128
        Gains g_l of the scattered downlink taps (D4, docs/model.md §5), E Σ|g_l|² = 1.
    tap_delays : (L,) float64, s
        Excess delays τ_l of the taps.
    tap_angles : (L,) float64, rad
        Departure angles φ_l of the taps.
    """

    ue_position: np.ndarray
    ue_speed: float
    ue_distance: float
    ue_angle: float
    scatterers: np.ndarray
    path_lengths: np.ndarray
    delays: np.ndarray
    aoas: np.ndarray
    alphas: np.ndarray
    shadowing_db: float
    tap_gains: np.ndarray
    tap_delays: np.ndarray
    tap_angles: np.ndarray

    def __post_init__(self) -> None:
        for name in (
            "ue_position",
            "scatterers",
            "path_lengths",
            "delays",
            "aoas",
            "alphas",
            "tap_gains",
            "tap_delays",
            "tap_angles",
        ):
            getattr(self, name).setflags(write=False)

    def __repr__(self) -> str:
        return brief_repr(self, "ue_distance", "ue_angle", "ue_speed", "n_scatterers",
                          ue_position=tuple(float(v) for v in self.ue_position),
                          n_taps=int(self.tap_gains.size))  # fmt: skip

    @property
    def n_scatterers(self) -> int:
        """K, the number of buildings (IDR paths)."""
        return int(self.scatterers.shape[0])

    def doppler(self, scenario: Scenario) -> float:
        """The UE's Doppler shift f_d = 2 v f_c / c (docs/model.md §3).

        Parameters
        ----------
        scenario : Scenario
            Gives f_c and c.

        Returns
        -------
        float
            f_d in Hz.
        """
        return 2.0 * self.ue_speed * scenario.carrier_hz / scenario.speed_of_light_mps

    def state_vector(self) -> np.ndarray:
        """The true state p of the location problem (docs/model.md §4).

        Returns
        -------
        (3 + 2K,) float64 ndarray
            p = (x_UE, y_UE, v_UE, θ_1..θ_K, c τ_1..c τ_K) in m, m/s, rad and m.
        """
        return np.concatenate(
            [self.ue_position, [self.ue_speed], self.aoas[1:], self.path_lengths[1:]]
        ).astype(np.float64)

    def equivalent_gains(self, scenario: Scenario) -> np.ndarray:
        """The equivalent channel h_k = α_k e^{j2π f_d τ_k} (docs/model.md §4).

        Parameters
        ----------
        scenario : Scenario
            Gives f_c and c (for f_d).

        Returns
        -------
        (K+1,) complex128 ndarray
            h_0 (the DR) to h_K.
        """
        out: np.ndarray = self.alphas * np.exp(2j * np.pi * self.doppler(scenario) * self.delays)
        return out


# trajectory.py's name for the array-frame polar map (now in irslc.geometry)
_array_angle = array_polar


def _uniform_in_cell(
    scenario: Scenario, rng: np.random.Generator, n: int
) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = scenario.min_distance_m, scenario.cell_radius_m
    dist = np.sqrt(rng.uniform(lo**2, hi**2, size=n))  # uniform by area
    ang = np.radians(rng.uniform(scenario.angle_min_deg, scenario.angle_max_deg, size=n))
    return dist, ang


def check_ue_distance(scenario: Scenario, name: str, distance: Any) -> float:
    """Check a UE range one may place the UE at: within a decade of the cell's annulus.

    The range must lie in [d_min / 10, 10 R], so that the path gains 1/(2d)² and the echo stay
    finite and meaningful (a subnormal range gave inf gains; docs/model.md §2).

    Parameters
    ----------
    scenario : Scenario
        Gives d_min and R.
    name : str
        The argument name the error starts with.
    distance : float, m
        The range to check.

    Returns
    -------
    float
        ``distance`` as a float.

    Raises
    ------
    InvalidInputError
        ``distance`` outside [d_min / 10, 10 R] or not finite, naming ``name``.
    InvalidTypeError
        ``distance`` is not a real number.
    """
    d = check_scalar(name, distance)
    lo, hi = scenario.min_distance_m / 10, 10 * scenario.cell_radius_m
    if not lo <= d <= hi:
        raise InvalidInputError(
            f"{name}: the UE range must be in [{lo!r}, {hi!r}] m (Scenario.min_distance_m / 10"
            f" to 10 Scenario.cell_radius_m), got {d!r}"
        )
    return d


def _fixed(scenario: Scenario, distance: Any, angle: Any) -> tuple[float | None, float | None]:
    """The checked ``distance`` and ``angle`` arguments of :func:`draw_trial` (None = drawn)."""
    if distance is not None:
        distance = check_ue_distance(scenario, "distance", distance)
    if angle is not None:
        angle = check_scalar("angle", angle)
        if not 0.0 < angle < np.pi:
            raise InvalidInputError(f"angle: must be in (0, π) rad, got {angle}")
    return distance, angle


def draw_trial(
    scenario: Scenario,
    rng: np.random.Generator | int | None = None,
    *,
    distance: float | None = None,
    angle: float | None = None,
) -> Trial:
    """Draw one scene per docs/model.md §2 (and the downlink taps of D4, §5).

    The UE is uniform by area in the half-annulus [d_min, R] × [angle_min, angle_max], the K
    buildings likewise (at least ``scatterer_clearance_m`` from the UE), the speed uniform in
    [speed_min, speed_max]; the draws come in a fixed order (docs/model.md §7, *Randomness*), so
    a seed reproduces a trial bit for bit.

    Parameters
    ----------
    scenario : Scenario
        The cell.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of every draw.
    distance : float, m, optional
        Fix the UE range instead of drawing it uniformly by area; in [d_min / 10, 10 R]
        (:func:`check_ue_distance`).
    angle : float in (0, π), rad, optional
        Fix the UE angle φ (from the array axis), e.g. ``np.radians(20)`` (Fig. 2).

    Returns
    -------
    Trial
        The scene.

    Raises
    ------
    InvalidInputError
        ``distance`` outside [d_min / 10, 10 R], ``angle`` outside (0, π), a negative seed.
    InvalidTypeError
        ``scenario``, ``rng``, ``distance`` or ``angle`` of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> t = irslc.draw_trial(s, 7, distance=20.0)
    >>> t.ue_distance, t.n_scatterers, t.aoas.shape
    (20.0, 2, (3,))
    """
    s = require("scenario", scenario, Scenario, "an irslc.Scenario")
    rng = as_rng(rng)
    distance, angle = _fixed(s, distance, angle)
    d_ue, a_ue = _uniform_in_cell(s, rng, 1)
    if distance is not None:
        d_ue = np.array([distance])
    if angle is not None:
        a_ue = np.array([angle])
    q_ue = to_world(s, d_ue, a_ue)[0]
    speed = float(rng.uniform(s.speed_min_mps, s.speed_max_mps))
    k = s.n_scatterers
    scat = np.empty((k, 2))
    for i in range(k):
        for _ in range(10_000):
            d, a = _uniform_in_cell(s, rng, 1)
            q = to_world(s, d, a)[0]
            if np.linalg.norm(q - q_ue) >= s.scatterer_clearance_m:
                break
        else:  # pragma: no cover - the clearance is tiny compared with the cell
            raise InvalidInputError("scatterer_clearance_m: no building position found in the cell")
        scat[i] = q
    q_bs = np.array(s.bs_position_m)
    d0 = float(np.linalg.norm(q_ue - q_bs))
    lengths = np.empty(k + 1)
    lengths[0] = 2.0 * d0
    lengths[1:] = d0 + np.linalg.norm(q_ue - scat, axis=1) + np.linalg.norm(scat - q_bs, axis=1)
    aoas = np.empty(k + 1)
    aoas[0] = aoa_of(s, q_ue)
    if k:
        aoas[1:] = aoa_of(s, scat)
    omega = rng.uniform(-np.pi, np.pi, size=k + 1)
    alphas = np.exp(1j * omega) / lengths**2
    shadow = float(rng.normal(0.0, np.sqrt(s.shadowing_var_db2)))
    n_taps = s.n_downlink_taps
    tap_gains = (rng.normal(size=n_taps) + 1j * rng.normal(size=n_taps)) / np.sqrt(
        2 * max(n_taps, 1)
    )
    tap_delays = rng.exponential(s.delay_spread_s, size=n_taps)
    tap_angles = np.clip(
        aoas[0] + np.radians(s.angular_spread_deg) * rng.normal(size=n_taps), 1e-3, np.pi - 1e-3
    )
    return Trial(
        ue_position=q_ue,
        ue_speed=speed,
        ue_distance=d0,
        ue_angle=float(aoas[0]),
        scatterers=scat,
        path_lengths=lengths,
        delays=lengths / s.speed_of_light_mps,
        aoas=aoas,
        alphas=alphas,
        shadowing_db=shadow,
        tap_gains=tap_gains,
        tap_delays=tap_delays,
        tap_angles=tap_angles,
    )


def draw_trials(
    scenario: Scenario,
    n: int,
    rng: np.random.Generator | int | None = None,
    *,
    distance: float | None = None,
    angle: float | None = None,
) -> list[Trial]:
    """Draw ``n`` independent scenes from one generator (see :func:`draw_trial`).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    n : int ≥ 0
        Number of scenes.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of every draw (the scenes are drawn one after the other from it).
    distance : float, m, optional
        Fix every UE's range (see :func:`draw_trial`).
    angle : float in (0, π), rad, optional
        Fix every UE's angle.

    Returns
    -------
    list of Trial
        ``n`` scenes.

    Raises
    ------
    InvalidInputError
        A negative ``n``, or a bad ``distance`` or ``angle`` (checked even for ``n = 0``).
    InvalidTypeError
        ``scenario``, ``n``, ``rng``, ``distance`` or ``angle`` of the wrong type.
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    n = check_int("n", n, low=0, high=10**9)
    rng = as_rng(rng)
    _fixed(scenario, distance, angle)  # checked even when n = 0
    return [draw_trial(scenario, rng, distance=distance, angle=angle) for _ in range(int(n))]
