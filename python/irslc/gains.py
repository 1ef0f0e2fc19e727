"""Per-subcarrier link gains over the full band (docs/model.md §5, eqs. (5), (9), (11); D3, D4).

Both SINRs are per unit transmit power on the subcarrier (W⁻¹), the form the allocation
problem (41) uses: rate = log2(1 + P_n · SINR_n).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from irslc._util import InvalidInputError, brief_repr, check_list, check_scalar, require
from irslc.geometry import steering, subcarrier_frequencies
from irslc.scenario import Scenario
from irslc.trial import Trial


@dataclass(frozen=True, eq=False)
class LinkGains:
    """Attributes:
    sinr_rad: (N,) sensing SINR per watt, D3's coherent IDR sum (W⁻¹).
    sinr_com: (N,) communication SINR per watt on the D4 Rician downlink (W⁻¹).
    direction: the beam direction used (rad).
    beta: large-scale gain β = 10^{−PL/10} of eq. (5).

    For T trials (:func:`link_gains` of a list) each field has a leading axis of T.
    """

    sinr_rad: np.ndarray
    sinr_com: np.ndarray
    direction: float
    beta: float

    def __repr__(self) -> str:
        return brief_repr(self, "sinr_rad", "sinr_com", "direction", "beta")


def path_loss_db(scenario: Scenario, distance: float, shadowing_db: float) -> float:
    """Eq. (5): PL = 20 log10(4π f_c d_0 / c) + 10 ε log10(d / d_0) + ζ (dB)."""
    s = scenario
    pl: float = (
        20 * np.log10(4 * np.pi * s.carrier_hz * s.ref_distance_m / s.speed_of_light_mps)
        + 10 * s.pathloss_exponent * np.log10(distance / s.ref_distance_m)
        + shadowing_db
    )
    return pl


def idr_sum(scenario: Scenario, trial: Trial, f: np.ndarray) -> np.ndarray:
    """D3: the coherent sum Σ_{k≥1} α_k e^{−j2π(f_n−f_d)τ_k} b_n(θ_k) of the IDR echoes on each
    subcarrier of ``f`` (Hz): complex (len(f), N_R)."""
    s = scenario
    fd = trial.doppler(s)
    idr = np.zeros((f.size, s.n_rx), complex)
    for k in range(1, trial.n_scatterers + 1):
        phase = np.exp(-2j * np.pi * (f - fd) * trial.delays[k])
        idr += trial.alphas[k] * phase[:, None] * steering(s, s.n_rx, trial.aoas[k], f)
    return idr


def rician_factor(scenario: Scenario, trial: Trial) -> tuple[float, float]:
    """D4: the Rician factor κ (linear; inf without scattered taps) and the LoS weight √(κ/(κ+1))."""
    kf = 10 ** (scenario.rician_k_db / 10)
    if trial.tap_gains.size == 0:
        kf = np.inf
    los = np.sqrt(kf / (kf + 1)) if np.isfinite(kf) else 1.0
    return kf, los


def scattered_taps(
    scenario: Scenario, trial: Trial, f: np.ndarray, kf: float, start: np.ndarray
) -> np.ndarray:
    """D4: ``start`` plus the scattered downlink √(1/(κ+1)) Σ_l g_l e^{−j2π f_n τ_l} a_n^H(φ_l),
    complex (len(f), N_T), added tap by tap in order (nothing is added when κ is infinite)."""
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

    Args:
        trial: one :class:`Trial`, or a sequence of T trials (then every field of the result
            has a leading axis of T: ``sinr_rad`` and ``sinr_com`` (T, N), ``direction`` and
            ``beta`` (T,)).
        direction: the beam direction (rad); default the true UE angle. The allocation is
            planned at the *estimated* direction θ̂_0 (eq. 37) and evaluated at the true one.
            For T trials, one direction for all or T of them.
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
