"""Per-subcarrier link gains over the full band (docs/model.md §5, eqs. (5), (9), (11); D3, D4).

Both SINRs are per unit transmit power on the subcarrier (W⁻¹), the form the allocation
problem (41) uses: rate = log2(1 + P_n · SINR_n).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

from irslc._util import InvalidInputError, brief_repr, check_list, check_scalar, require
from irslc.geometry import steering, subcarrier_frequencies
from irslc.scenario import Scenario
from irslc.trial import Trial


@dataclass(frozen=True, eq=False)
class LinkGains:
    """The per-watt SINRs of every subcarrier of one frame (docs/model.md §5).

    For T trials (:func:`link_gains` of a list) each field has a leading axis of T.

    Attributes
    ----------
    sinr_rad : (N,) or (T, N) float64, 1/W
        Sensing SINR per watt, eq. (9) with D3's coherent IDR sum.
    sinr_com : (N,) or (T, N) float64, 1/W
        Communication SINR per watt, eq. (11) on the D4 Rician downlink.
    direction : float or (T,) float64, rad
        The beam direction used (from the array axis).
    beta : float or (T,) float64
        Large-scale gain β = 10^{−PL/10} of eq. (5) (linear, dimensionless).
    """

    sinr_rad: np.ndarray
    sinr_com: np.ndarray
    direction: float
    beta: float

    def __repr__(self) -> str:
        return brief_repr(self, "sinr_rad", "sinr_com", "direction", "beta")


@overload
def path_loss_db(scenario: Scenario, distance: float, shadowing_db: float) -> float: ...
@overload
def path_loss_db(scenario: Scenario, distance: np.ndarray, shadowing_db: float) -> np.ndarray: ...
def path_loss_db(scenario: Scenario, distance: Any, shadowing_db: float) -> Any:
    """Return the path loss of eq. (5), PL = 20 log10(4π f_c d_0 / c) + 10 ε log10(d / d_0) + ζ.

    Parameters
    ----------
    scenario : Scenario
        Gives f_c, c, d_0 and ε.
    distance : float or numpy.ndarray, m
        d, the BS–UE distance (an array gives PL elementwise, of its shape).
    shadowing_db : float, dB
        ζ, the shadowing of the trial.

    Returns
    -------
    float or numpy.ndarray
        PL in dB (β = 10^{−PL/10}, docs/model.md §5), a float for a float `distance`.
    """
    s = scenario
    pl = (
        20 * np.log10(4 * np.pi * s.carrier_hz * s.ref_distance_m / s.speed_of_light_mps)
        + 10 * s.pathloss_exponent * np.log10(distance / s.ref_distance_m)
        + shadowing_db
    )
    return pl if isinstance(distance, np.ndarray) else float(pl)


def idr_sum(scenario: Scenario, trial: Trial, f: np.ndarray) -> np.ndarray:
    """Return D3's coherent sum Σ_{k≥1} α_k e^{−j2π(f_n−f_d)τ_k} b_n(θ_k) of the IDR echoes.

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trial : Trial
        The scene (its IDR paths k = 1..K).
    f : (S,) float64 ndarray, Hz
        Subcarrier frequencies f_n (baseband offsets).

    Returns
    -------
    (S, N_R) complex128 ndarray
        The sum on each subcarrier of ``f`` (docs/model.md §5, D3).
    """
    s = scenario
    fd = trial.doppler(s)
    idr = np.zeros((f.size, s.n_rx), complex)
    for k in range(1, trial.n_scatterers + 1):
        phase = np.exp(-2j * np.pi * (f - fd) * trial.delays[k])
        idr += trial.alphas[k] * phase[:, None] * steering(s, s.n_rx, trial.aoas[k], f)
    return idr


def rician_factor(scenario: Scenario, trial: Trial) -> tuple[float, float]:
    """Return D4's Rician factor κ and the LoS weight √(κ/(κ+1)) (docs/model.md §5).

    Parameters
    ----------
    scenario : Scenario
        Gives ``rician_k_db``.
    trial : Trial
        The scene (κ is inf when it has no scattered taps).

    Returns
    -------
    kappa : float
        κ, linear (inf without scattered taps).
    los : float
        √(κ/(κ+1)) (1 when κ is inf).
    """
    kf = 10 ** (scenario.rician_k_db / 10)
    if trial.tap_gains.size == 0:
        kf = np.inf
    los = np.sqrt(kf / (kf + 1)) if np.isfinite(kf) else 1.0
    return kf, los


def scattered_taps(
    scenario: Scenario, trial: Trial, f: np.ndarray, kf: float, start: np.ndarray
) -> np.ndarray:
    """Return ``start`` plus D4's scattered downlink √(1/(κ+1)) Σ_l g_l e^{−j2π f_n τ_l} a_n^H(φ_l).

    The taps are added one by one in order; nothing is added when κ is infinite
    (docs/model.md §5).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trial : Trial
        The scene (its taps g_l, τ_l, φ_l).
    f : (S,) float64 ndarray, Hz
        Subcarrier frequencies f_n.
    kf : float
        κ, linear (from :func:`rician_factor`).
    start : (S, N_T) complex128 ndarray
        The LoS part the taps are added to.

    Returns
    -------
    (S, N_T) complex128 ndarray
        The rows h_com,n^H / √β.
    """
    s = scenario
    h = start
    if np.isfinite(kf):
        for g, tau, ang in zip(trial.tap_gains, trial.tap_delays, trial.tap_angles, strict=True):
            h = h + np.sqrt(1 / (kf + 1)) * g * np.exp(-2j * np.pi * f * tau)[:, None] * np.conj(
                steering(s, s.n_tx, ang, f)
            )
    return h


def _link_gains_batch(scenario: Scenario, trials: Any, direction: Any) -> LinkGains:
    """:func:`link_gains` of each of T trials, stacked (docs/model.md §5)."""
    ts = check_list("trial", trials, "irslc.Trial")
    if direction is None or np.ndim(direction) == 0:
        dirs = [direction] * len(ts)
    else:
        dirs = check_list("direction", direction, "angles (rad)")
        if len(dirs) != len(ts):
            raise InvalidInputError(f"direction: expected {len(ts)} angles, got {len(dirs)}")
    one = []
    for i, (t, d) in enumerate(zip(ts, dirs, strict=True)):
        require(f"trial[{i}]", t, Trial, "an irslc.Trial")
        one.append(link_gains(scenario, t, direction=d))
    n = scenario.n_carriers
    return LinkGains(
        sinr_rad=np.array([g.sinr_rad for g in one], dtype=float).reshape(len(one), n),
        sinr_com=np.array([g.sinr_com for g in one], dtype=float).reshape(len(one), n),
        direction=np.array([g.direction for g in one], dtype=float),  # type: ignore[arg-type]
        beta=np.array([g.beta for g in one], dtype=float),  # type: ignore[arg-type]
    )


def link_gains(
    scenario: Scenario,
    trial: Trial | Sequence[Trial],
    *,
    direction: float | Sequence[float] | np.ndarray | None = None,
) -> LinkGains:
    """SINR_rad,n and SINR_com,n for n = 1..N with the beams w_n = a_n(direction)/√N_T.

    SINR_rad,n = ``|α_0|² ‖b_n(θ_0)‖² G_n / (‖Σ_{k≥1} α_k e^{−j2π(f_n−f_d)τ_k} b_n(θ_k)‖² G_n
    + σ_R² Δf)`` with ``G_n = |a_n^H(φ) w_n|²`` (eq. (9) read as D3);
    SINR_com,n = ``|h_com,n^H w_n|² / (σ_C² Δf + I_n)`` with the Rician downlink of D4:
    h_com,n^H = √β [√(κ/(κ+1)) a_n^H(φ) + √(1/(κ+1)) Σ_l g_l e^{−j2π f_n τ_l} a_n^H(φ_l)].

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trial : Trial or sequence of T Trial
        The scene, or T scenes (then every field of the result has a leading axis of T:
        ``sinr_rad`` and ``sinr_com`` (T, N), ``direction`` and ``beta`` (T,)).
    direction : float or sequence of T float, rad, optional
        The beam direction; default the true UE angle. The allocation is planned at the
        *estimated* direction θ̂_0 (eq. 37) and evaluated at the true one (docs/model.md §6.1).
        For T trials, one direction for all or T of them.

    Returns
    -------
    LinkGains
        ``sinr_rad`` and ``sinr_com`` (N,) in 1/W, the problem (41) form:
        rate = log2(1 + P_n · SINR_n).

    Raises
    ------
    InvalidInputError
        A non-finite ``direction``, or a number of directions other than 1 or T.
    InvalidTypeError
        ``scenario`` or a trial of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> g = irslc.link_gains(s, irslc.draw_trial(s, 1))
    >>> g.sinr_com.shape, g.sinr_rad.shape  # the N subcarriers
    ((128,), (128,))
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    if not isinstance(trial, Trial):
        return _link_gains_batch(scenario, trial, direction)
    s = scenario
    phi = trial.ue_angle
    direction = phi if direction is None else check_scalar("direction", direction)
    f = subcarrier_frequencies(s, s.n_carriers)
    nt, nr = s.n_tx, s.n_rx
    w = steering(s, nt, direction, f) / np.sqrt(nt)  # (N, N_T)
    a_ue = steering(s, nt, phi, f)
    g_tx = np.abs(np.sum(np.conj(a_ue) * w, axis=1)) ** 2
    idr = idr_sum(s, trial, f)
    signal = np.abs(trial.alphas[0]) ** 2 * nr * g_tx
    sinr_rad = signal / (np.sum(np.abs(idr) ** 2, axis=1) * g_tx + s.sense_noise_variance_w)
    # D4: Rician frequency-selective downlink
    beta = 10 ** (-path_loss_db(s, trial.ue_distance, trial.shadowing_db) / 10)
    kf, los = rician_factor(s, trial)
    h = scattered_taps(s, trial, f, kf, los * np.conj(a_ue))  # rows h_com,n^H / √β, (N, N_T)
    gain = beta * np.abs(np.sum(h * w, axis=1)) ** 2
    sinr_com = gain / (s.com_noise_variance_w + s.interference_w)
    return LinkGains(
        sinr_rad=sinr_rad, sinr_com=sinr_com, direction=float(direction), beta=float(beta)
    )
