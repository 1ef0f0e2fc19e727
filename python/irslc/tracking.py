"""Serve a moving UE over time (docs/model.md §10): an EKF tracker fed by Algorithm 1, warm-started
fits, and allocations planned on the posterior so that they deliver their QoS.

The closed loop of :func:`track`, per frame: predict → steer the sensing beam at the predicted
direction → sense → locate (warm from the prediction, else the full search) → update the filter
→ plan Algorithm 4 on the posterior → deliver on the true gains.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from irslc import _core
from irslc._util import (
    InvalidInputError,
    InvalidTypeError,
    as_rng,
    check_bool,
    check_int,
    check_list,
    check_scalar,
    finite_array,
    import_pandas,
    require,
)
from irslc.allocation import Allocation, _best_plan
from irslc.echo import Echo, simulate_echo
from irslc.gains import LinkGains, idr_sum, path_loss_db, rician_factor, scattered_taps
from irslc.geometry import aoa_of, steering, subcarrier_frequencies, wavenumbers
from irslc.localization import Location, locate
from irslc.scenario import Scenario
from irslc.trajectory import Trajectory, _clearly_inside, _keep_inside, _region_of, speed_cap
from irslc.trial import Trial

#: What SPEC 7 accepts for ``rng``.
RngLike = np.random.Generator | np.random.SeedSequence | int | None

#: The largest confidence a posterior plan takes: it draws at least c / (1 − c) posterior
#: samples (§10.4), a million at this bound.
MAX_CONFIDENCE = 1.0 - 1e-6
#: χ² quantiles with 3 degrees of freedom (the innovation gate): P(χ²₃ > q) = 1 − p.
_CHI2_3 = {0.99: 11.344866730144373, 0.999: 16.26623619623813, 0.9999: 21.10751347883065}
#: z of the warm fit's residual test: cost/σ² ≤ n + z √n over n complex samples (§10.3).
RESIDUAL_Z = 3.0
#: Covariance inflation after a gated fix (§10.2).
GATE_INFLATION = 2.0
#: Weight of the newest NIS in the tracker's consistency average, which widens the reported
#: covariance by max(1, average / 3); 0 (the default since session 16): no widening (§10.2).
NIS_WEIGHT = 0.0
#: The filter's process noise over the trajectory model's: 1 (since session 16), the model's
#: own density (§10.2).
Q_SCALE = 1.0
#: ℓ₀ (m) of the fixes' persistent bias: a fix of per-axis CRLB σ errs, beyond the CRLB, by a
#: bias of variance κ R with κ = σ²/ℓ₀² that does not average out over frames (§10.2).
BIAS_LENGTH_M = 1.0
#: The largest bias ratio κ: the second-order model holds while σ < ℓ₀; beyond it the bias is
#: taken at the noise level (§10.2; as ``KAPPA_MAX`` of rust/track.rs).
KAPPA_MAX = 1.0
#: Weight of the newest accepted fix in the consider term's exponential average (1: the last
#: fix's κ R_pos alone; §10.2).
CONSIDER_WEIGHT = 1.0
#: Whether a gated fix is tried again under the maneuver hypothesis (§10.2; measured, not the
#: default: it did not improve delivery on fresh seeds).
MANEUVER = False
#: Whether the closed loop takes the measurement covariance as the larger of the CRLB at the fix
#: and at the prediction when the echo cannot tell them apart (§10.2; measured, not the
#: default, for the same reason).
PREDICTION_CRLB = False
#: Accepted fixes after which a track is confirmed: before, a gated fix may as well be right and
#: the track wrong (a wrong acquisition fix; §10.2).
CONFIRM_FIXES = 2
#: Whether the measurement covariance covers the alternatives a single frame cannot tell from the
#: fix (:func:`alternative_states`; §10.2).
AMBIGUITY = True
#: Degrees of freedom of the planner's Student-t posterior (None: Gaussian; §10.4).
PLAN_DOF: float | None = 10.0
#: Largest prior probability ε that an accepted fix is an outlier: a wrong optimum that the
#: residual test and the gate let through, off the truth by far more than its covariance says
#: (0: the planner ignores that hypothesis; §10.4, *the outlier hypothesis*).
OUTLIER_SHARE = 0.05
#: Per-axis spread (m) of such a fix about the truth (§10.4).
OUTLIER_SPREAD_M = 2.0
#: σ₀ (m) of the outlier prior's dependence on the prediction: ε = OUTLIER_SHARE σ⁻²/(σ⁻² + σ₀²),
#: σ⁻² the trace of the predicted (reported) position covariance (a tight prediction gates the
#: outliers out); 0 for ε = OUTLIER_SHARE everywhere (§10.4).
OUTLIER_SCALE_M = 0.3


# ----------------------------------------------------------------------------------------------
# link gains at many positions at once (the posterior samples of the planner)


def gains_at(
    scenario: Scenario, trial: Trial, positions: np.ndarray, direction: float
) -> tuple[np.ndarray, np.ndarray]:
    """SINR_com,n and SINR_rad,n per W with the UE moved to each of many positions.

    The rest of the scene is as in ``trial`` and the beams point at ``direction``. Equal to
    ``link_gains(s, trial_at(s, trial, q), direction=direction)`` for each q (the UE's angle,
    range and DR gain follow q; buildings, IDR paths, shadowing and taps are kept), vectorised
    over the positions (docs/model.md §10.4).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    trial : Trial
        The scene whose UE is moved.
    positions : numpy.ndarray
        The UE positions q (m), shape (S, 2) (a single (2,) position is taken as S = 1).
    direction : float
        The beam direction θ_w (rad from e_x) of both beams.

    Returns
    -------
    sinr_com : numpy.ndarray
        SINR_com,n per W of subcarrier power (1/W), float64 shape (S, N), N = ``n_carriers``.
    sinr_rad : numpy.ndarray
        SINR_rad,n per W (1/W), float64 shape (S, N).
    """
    s = scenario
    q = np.atleast_2d(np.asarray(positions, dtype=float))
    q0 = np.array(s.bs_position_m)
    d = np.linalg.norm(q - q0, axis=1)
    phi = aoa_of(s, q)
    kappa, idr_power, scattered, los = _fixed_links(s, trial, direction)
    # per position and subcarrier in Rust (rust/gains.rs): A_n = Σ_t e^{jκ_n t (cos φ − cos θ_w)}
    # / √N_T, the moved DR's |α_0| = 1 / (2 d)², SINR_rad and SINR_com of §5 (hw = LoS · A_n +
    # the scattered part)
    sinr_com, sinr_rad = _core.gains_at(
        np.ascontiguousarray(np.cos(phi) - np.cos(direction)),
        np.ascontiguousarray(d),
        np.ascontiguousarray(10 ** (-path_loss_db(s, d, trial.shadowing_db) / 10)),
        kappa,
        idr_power,
        scattered,
        n_tx=s.n_tx,
        n_rx=float(s.n_rx),
        sense_noise=float(s.sense_noise_variance_w),
        los=los,
        com_noise=float(s.com_noise_variance_w + s.interference_w),
    )
    return sinr_com, sinr_rad


#: (scenario, trial, its constants of :func:`_trial_links`) of the last call, replaced as one
#: tuple (frozen objects kept by identity: a frame asks for its trial's constants at two beam
#: directions, the posterior mean's and, for the oracle, the truth's, and a thread never reads
#: one frame's constants under another's key)
_TRIAL: tuple[Any, ...] = (None, None, None)
#: the same for (scenario, trial, direction, the constants of :func:`_fixed_links`)
_LINKS: tuple[Any, ...] = (None, None, None, None)


def _trial_links(
    s: Scenario, trial: Trial
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, tuple[float, float]]:
    """What of the gains moves neither with the UE nor with the beam (docs/model.md §10.4):
    κ_n, the IDR power Σ_k |echo_k,n|² per subcarrier, the scattered downlink rows
    √(1/(κ+1)) Σ_l g_l e^{−j2π f_n τ_l} a_n^H(φ_l) (N, N_T) (None without scattered taps) and
    the Rician LoS factor as (re, im)."""
    global _TRIAL
    last = _TRIAL
    if last[0] is s and last[1] is trial:
        out: tuple[np.ndarray, np.ndarray, np.ndarray | None, tuple[float, float]] = last[2]
        return out
    f = subcarrier_frequencies(s, s.n_carriers)
    kappa = np.ascontiguousarray(wavenumbers(s, f), dtype=np.float64)
    idr_power = np.ascontiguousarray(np.sum(np.abs(idr_sum(s, trial, f)) ** 2, axis=1))
    kf, los = rician_factor(s, trial)
    taps = None
    if np.isfinite(kf):  # the scattered taps do not move with the UE
        taps = scattered_taps(s, trial, f, kf, np.zeros((f.size, s.n_tx), complex))
        taps.setflags(write=False)
    for a in (kappa, idr_power):
        a.setflags(write=False)  # shared by the calls that hit the cache
    out = (kappa, idr_power, taps, (float(np.real(los)), float(np.imag(los))))
    _TRIAL = (s, trial, out)
    return out


def _fixed_links(
    s: Scenario, trial: Trial, direction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]]:
    """What of the gains does not move with the UE (docs/model.md §10.4): κ_n, the IDR power
    Σ_k |echo_k,n|² per subcarrier, the scattered downlink Σ_t taps_n,t w_n,t with the beam at
    ``direction``, and the Rician LoS factor as (re, im)."""
    global _LINKS
    last = _LINKS
    if last[0] is s and last[1] is trial and last[2] == direction:
        out: tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]] = last[3]
        return out
    kappa, idr_power, taps, los = _trial_links(s, trial)
    if taps is not None:
        nt = s.n_tx
        w = steering(s, nt, direction, subcarrier_frequencies(s, s.n_carriers)) / np.sqrt(nt)
        scattered = np.ascontiguousarray(np.sum(taps * w, axis=1), dtype=np.complex128)
    else:
        scattered = np.zeros(kappa.size, complex)
    scattered.setflags(write=False)
    out = (kappa, idr_power, scattered, los)
    _LINKS = (s, trial, direction, out)
    return out


# ----------------------------------------------------------------------------------------------
# the measurement: Algorithm 1's (x̂, ŷ, v̂) and its covariance from the FIM at the estimate


def _noise_variance(scenario: Scenario, echo: Echo) -> float:
    """σ² of the echo's samples: its own, or the scenario's for a noise-free echo."""
    return echo.noise_variance if echo.noise_variance > 0 else scenario.sense_noise_variance_w


def _crlb_block(scenario: Scenario, echo: Echo, p: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """The (x, y, v) block of the inverse FIM of §4 at state p and gains h, or None when the
    FIM is singular or not finite there."""
    var = _noise_variance(scenario, echo)
    try:
        fim = _core.crlb(_context(scenario).frame, np.ascontiguousarray(echo.x),
                         np.ascontiguousarray(p, dtype=np.float64),
                         np.ascontiguousarray(h, dtype=complex), float(var)).fim  # fmt: skip
    except (ValueError, ArithmeticError):
        return None
    if not np.all(np.isfinite(fim)):
        return None
    try:
        cov = np.linalg.inv(fim)[:3, :3]
    except np.linalg.LinAlgError:
        return None
    cov = _symmetric(cov)
    if not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh(cov) <= 0):
        return None
    return cov


def _gains_at(scenario: Scenario, echo: Echo, p: np.ndarray) -> tuple[np.ndarray, float]:
    """The least-squares gains ĥ(p) = argmin ‖y − F(p) h‖² of eq. (26) at a state p, and the
    cost ‖y − F(p) ĥ(p)‖² there."""
    f = _core.columns(_context(scenario).frame, np.ascontiguousarray(echo.x),
                      np.ascontiguousarray(p, dtype=np.float64))  # fmt: skip
    y = echo.y.reshape(-1)
    h: np.ndarray = np.linalg.lstsq(f, y, rcond=None)[0]
    r = y - f @ h
    return h, float(np.vdot(r, r).real)


def measurement_covariance(
    scenario: Scenario,
    echo: Echo,
    loc: Location,
    tracker: Tracker | None = None,
    *,
    ambiguity: bool | None = None,
) -> np.ndarray | None:
    """The 3 × 3 covariance of (x̂, ŷ, v̂) as the BS can evaluate it (docs/model.md §10.2).

    The CRLB of §4 at the *estimate* (its state and gains), for the echo's transmit block and
    noise level. With a ``tracker``: when the echo cannot tell the predicted position and speed
    from the fix (the likelihood ratio 2 (cost(predicted) − cost(fix)) / σ² of the echo, with
    the fix's IDR paths and the least-squares gains at each, is below the χ²₃ quantile of the
    tracker's gate), the larger, in the positive semi-definite order, of that CRLB and the CRLB
    at the prediction: at low SNR the FIM at the estimate alone can be far more confident than
    the fix is.

    Parameters
    ----------
    scenario : Scenario
        The scenario; its sensing noise σ² (W per subcarrier) is used when the echo records
        none.
    echo : Echo
        The frame's echo: its transmit block and noise level.
    loc : Location
        The fix of Algorithm 1 on `echo`: its state (position, speed, IDR angles and lengths),
        gains and cost.
    tracker : Tracker or None, optional
        The filter whose prediction and gate the likelihood-ratio test uses; None (the default)
        gives the CRLB at the estimate alone.
    ambiguity : bool or None, optional
        Average the covariance over the alternatives of :func:`alternative_states` that the
        echo cannot reject (a merged building path, a DR ↔ IDR exchange), weighted by their
        likelihood: the second moment about the fix of the mixture of each one's CRLB shifted
        by its offset; None (the default) takes :data:`AMBIGUITY` (True).

    Returns
    -------
    numpy.ndarray or None
        The covariance of (x̂ (m), ŷ (m), v̂ (m/s)), float shape (3, 3), symmetric positive
        definite; None when the FIM at the estimate is singular or not finite (the fix then
        carries no usable information).
    """
    p = np.concatenate([loc.position, [loc.speed], loc.idr_angles, loc.idr_lengths])
    cov = _crlb_block(scenario, echo, p, loc.gains)
    if cov is None:
        return cov
    if AMBIGUITY if ambiguity is None else ambiguity:
        cov = _ambiguity_covariance(scenario, echo, loc, cov)
    if tracker is None:
        return cov
    pp = p.copy()
    pp[:3] = tracker.prior()[0]
    h, cost = _gains_at(scenario, echo, pp)
    if not 2 * (cost - loc.cost) / _noise_variance(scenario, echo) <= _CHI2_3[tracker.gate]:
        return cov  # the echo tells the prediction from the fix: the fix's own CRLB
    alt = _crlb_block(scenario, echo, pp, h)
    if alt is None:
        return cov
    return _psd_max(cov, alt)


def _symmetric(a: np.ndarray) -> np.ndarray:
    """(A + Aᵀ) / 2: the symmetric part, which rounding may have moved off a covariance."""
    out: np.ndarray = 0.5 * (a + a.T)
    return out


def _psd_max(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest update a + V max(Λ, 0) Vᵀ (b − a = V Λ Vᵀ) that is ⪰ a and ⪰ b."""
    w, v = np.linalg.eigh(b - a)
    return _symmetric(a + (v * np.maximum(w, 0.0)) @ v.T)


def alternative_states(scenario: Scenario, loc: Location) -> list[np.ndarray]:
    """Other explanations of a fix's echo that a single frame may not tell apart.

    docs/model.md §10.2. The *split*: the fix's weakest IDR path put next to the DR, the two a quarter beamwidth
    1/(2 N_R) apart in direction cosine about the DR's (the fit can merge a building path that
    coincides with the DR into one strong path, whose FIM is far more confident than the two
    paths' are). The *exchanges*: the UE put on IDR path k, for every path whose round trip is
    within a resolution cell c/(N_c Δf) of the DR's (:func:`exchanged_states`' move for any
    direction: a building next to the UE in range but not in angle).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS, the array frame, N_R, N_c, Δf and c.
    loc : Location
        The fix.

    Returns
    -------
    list of numpy.ndarray
        Full starting states p = (x, y, v, θ_1..θ_K, L_1..L_K), float shape (3 + 2K,), in m,
        m/s, rad and m; empty for K = 0.
    """
    s = scenario
    k_paths = loc.idr_angles.size
    if k_paths == 0:
        return []
    q0 = np.array(s.bs_position_m)
    ex, ey = np.array(s.axis), np.array(s.normal)
    d = float(np.linalg.norm(loc.position - q0))
    out = []
    w = int(np.argmin(np.abs(loc.gains[1:])))
    u = math.cos(loc.aoa)
    du = 0.5 / s.n_rx
    th_ue = math.acos(min(max(u - du / 2, -1.0), 1.0))
    th_k = math.acos(min(max(u + du / 2, -1.0), 1.0))
    q = q0 + d * (math.cos(th_ue) * ex + math.sin(th_ue) * ey)
    angles, lengths = loc.idr_angles.copy(), loc.idr_lengths.copy()
    angles[w], lengths[w] = th_k, 2 * d + 0.1
    out.append(np.concatenate([q, [loc.speed], angles, lengths]))
    cell = s.speed_of_light_mps / (s.n_sense_subcarriers * s.subcarrier_spacing_hz)
    out += [_exchange(s, loc, k) for k in range(k_paths) if loc.idr_lengths[k] - 2 * d < cell]
    return out


def _ambiguity_covariance(scenario: Scenario, echo: Echo, loc: Location, cov: np.ndarray
                          ) -> np.ndarray:  # fmt: skip
    """The fix's covariance averaged over the alternatives of :func:`alternative_states` by
    their likelihood (docs/model.md §10.2): each is fitted from its start; one that converges
    with a likelihood ratio Λ = 2 (cost − cost(fix)) / σ² at most the χ²₃ 0.999 quantile gets
    the weight e^(−Λ/2) against the fix's 1, and the covariance about the fix is the mixture's
    second moment Σ wᵢ (Rᵢ + δᵢ δᵢᵀ) / Σ wᵢ (Rᵢ the alternative's CRLB, δᵢ the difference of
    the two (x, y, v); δ₀ = 0 and R₀ = R for the fix)."""
    starts = alternative_states(scenario, loc)
    if not starts:
        return cov
    fit = _Fitter(scenario, echo)
    var = _noise_variance(scenario, echo)
    z = np.array([*loc.position, loc.speed])
    moments, weights = [cov], [1.0]
    for p0 in starts:
        alt = fit(p0)
        lr = 2 * (alt.cost - loc.cost) / var
        if not alt.converged or not lr <= _CHI2_3[0.999]:
            continue
        pa = np.concatenate([alt.position, [alt.speed], alt.idr_angles, alt.idr_lengths])
        ca = _crlb_block(scenario, echo, pa, alt.gains)
        if ca is None:
            continue
        dz = np.array([*alt.position, alt.speed]) - z
        moments.append(ca + np.outer(dz, dz))
        weights.append(math.exp(-0.5 * lr))
    if len(weights) == 1:
        return cov
    w = np.array(weights) / sum(weights)
    return _symmetric(np.einsum("i,ijk->jk", w, np.array(moments)))


# ----------------------------------------------------------------------------------------------
# the filter


@dataclass
class Update:
    """What one :meth:`Tracker.update` did (docs/model.md §10.2).

    Attributes
    ----------
    accepted : bool
        The fix passed the gate.
    nis : float
        The normalised innovation squared.
    status : str
        "updated", "maneuver" (accepted under the maneuver hypothesis, §10.2), "gated" or
        "no-fix".
    """

    accepted: bool
    nis: float
    status: str


@dataclass
class Tracker:
    """An extended Kalman filter on the UE state (x, y, vₓ, v_y) (docs/model.md §10.2).

    Motion: nearly constant velocity, white acceleration of density ``scenario.accel_psd_m2s3``,
    frame interval ``scenario.frame_interval_s``, and the trajectory's boundary rule (a predicted
    position outside the UE region reflected back in). Measurement: Algorithm 1's (x̂, ŷ, v̂) with
    v̂ the radial speed (the projection of the velocity on the BS–UE line), covariance from the
    FIM at the estimate (:func:`measurement_covariance`). An innovation with NIS above the χ²₃
    quantile ``gate``, under the motion model and under the maneuver hypothesis (a reflection
    at the cell boundary), is rejected (the track coasts on its prediction). The EKF step runs
    in Rust (``irslc._core.ekf_predict``, ``ekf_update``).

    Build it with :meth:`from_location`; then per frame :meth:`predict`, :meth:`prior`,
    :meth:`update`. The tracker is mutable: those methods change its fields in place. Its
    settings (``scenario``, ``gate``, ``q_scale``) are read when it is built.

    Attributes
    ----------
    scenario : Scenario
        The cell (frame interval, motion model, BS position).
    state : (4,) float64, (m, m, m/s, m/s)
        The posterior (or, after :meth:`predict`, predicted) mean (x, y, vₓ, v_y).
    covariance : (4, 4) float64
        Its covariance P, in the units of ``state`` squared.
    gate : {0.99, 0.999, 0.9999}, default 0.999
        χ²₃ probability of the innovation gate.
    q_scale : float, default 1.0
        Factor on the process noise density ``scenario.accel_psd_m2s3`` (:meth:`from_location`
        uses :data:`Q_SCALE`, 1, docs/model.md §10.2).
    nis_scale : float, default 1.0
        Exponential average of NIS / 3 over the accepted fixes (1 for a consistent filter),
        with the weight :data:`NIS_WEIGHT` (0 by default: it stays 1).
    coasting : int, default 0
        Frames since the last accepted fix.
    consider : (2, 2) float64, m², default zeros
        The last accepted fix's bias covariance κ R_pos (:func:`bias_ratio`); with
        :data:`CONSIDER_WEIGHT` w < 1, the exponential average of the accepted fixes' κ R_pos.
    """

    scenario: Scenario
    state: np.ndarray
    covariance: np.ndarray
    gate: float = 0.999
    q_scale: float = 1.0
    nis_scale: float = 1.0
    coasting: int = 0
    consider: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    _outlier_in: tuple[Any, ...] | None = field(default=None, repr=False, compare=False)
    _outlier: tuple[float, np.ndarray, np.ndarray] | None = field(default=None, repr=False,
                                                                  compare=False)  # fmt: skip
    _cache: tuple[Any, ...] = field(default=(), repr=False, compare=False)

    @classmethod
    def from_location(cls, scenario: Scenario, loc: Location, cov: np.ndarray, *,
                      gate: float = 0.999, q_scale: float | None = None) -> Tracker:  # fmt: skip
        """Initialise from a cold fix: the position and radial speed measured.

        The tangential speed is unknown: zero mean, variance v_cap²/3 (a uniform speed up to
        v_cap); the fix's covariance is widened by its bias ratio, ``cov`` (1 + κ)
        (docs/model.md §10.2).

        Parameters
        ----------
        scenario : Scenario
            The cell: Q_BS (the radial direction), the speed cap and the motion model.
        loc : Location
            The fix (its ``position`` and radial ``speed``).
        cov : (3, 3) array_like of float
            Covariance of (x̂, ŷ, v̂) in m², m²/s² (e.g. :func:`measurement_covariance`).
        gate : {0.99, 0.999, 0.9999}, default 0.999
            χ²₃ probability of the innovation gate.
        q_scale : float or None, default None
            Factor on the process noise density ``scenario.accel_psd_m2s3``; None: the
            module's :data:`Q_SCALE`.

        Returns
        -------
        Tracker
            The initialised tracker (``coasting`` 0).

        Raises
        ------
        InvalidInputError
            A ``gate`` not in the table, or ``cov`` not a finite 3 × 3 matrix.
        InvalidTypeError
            ``scenario`` is not a Scenario.
        """
        s = require("scenario", scenario, Scenario, "an irslc.Scenario")
        if gate not in _CHI2_3:
            raise InvalidInputError(f"gate: must be one of {sorted(_CHI2_3)}, got {gate!r}")
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise InvalidInputError(f"cov: expected a finite (3, 3) covariance, got {cov!r}")
        q = np.asarray(loc.position, dtype=float)
        u, t = _unit_vectors(s, q)
        v = loc.speed * u
        big = speed_cap(s) ** 2 / 3 + 1.0
        # (x, y, v_r, v_t) → (x, y, vₓ, v_y)
        a = np.zeros((4, 4))
        a[:2, :2] = np.eye(2)
        a[2:, 2] = u
        a[2:, 3] = t
        c = np.zeros((4, 4))
        c[:3, :3] = cov * (1 + bias_ratio(cov))
        c[3, 3] = big
        p = a @ c @ a.T
        q_f = Q_SCALE if q_scale is None else q_scale
        return cls(s, np.concatenate([q, v]), _symmetric(p), gate, q_f)

    def __post_init__(self) -> None:
        self.state = np.ascontiguousarray(self.state, dtype=np.float64)
        self.covariance = np.ascontiguousarray(self.covariance, dtype=np.float64)
        self._cache = self._settings()

    def _settings(self) -> tuple[float, float, tuple[float, float], Any]:
        """T_f, the filter's acceleration density q_f, the BS position and the update settings
        (``irslc._core.EkfConfig``), fixed when the tracker is built."""
        s = self.scenario
        if self.gate not in _CHI2_3:
            raise InvalidInputError(f"gate: must be one of {sorted(_CHI2_3)}, got {self.gate!r}")
        bs = (float(s.bs_position_m[0]), float(s.bs_position_m[1]))
        man = (s.frame_interval_s, speed_cap(s)) if MANEUVER else None
        cfg = _core.EkfConfig(bs=bs, gate=_CHI2_3[self.gate], gate_inflation=GATE_INFLATION,
                              bias_length=BIAS_LENGTH_M, maneuver=man)  # fmt: skip
        return s.frame_interval_s, self.q_scale * s.accel_psd_m2s3, bs, cfg

    def predict(self) -> None:
        """Advance the state by one frame interval with the trajectory's motion model.

        x ← F x, P ← F P Fᵀ + Q (in Rust); a predicted position outside the UE region is then
        reflected back in by the trajectory's own boundary rule (docs/model.md §10.1), the
        covariance carried through the reflection's Jacobian J: P ← J P Jᵀ (§10.2).
        """
        dt, q, _, _ = self._cache
        self._outlier_in = self._outlier = None
        step = _core.ekf_predict(self.state, self.covariance, dt, q)
        x, p = step.state, step.covariance
        if not _clearly_inside(self.scenario, x):
            x, p = _reflected(self.scenario, x, p)
        self.state, self.covariance = x, p

    def _h(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h(x) = (x, y, v_r) and its Jacobian (3, 4)."""
        q0 = self._cache[2]
        rx, ry = x[0] - q0[0], x[1] - q0[1]
        d = math.hypot(rx, ry)
        ux, uy = rx / d, ry / d
        vr = ux * x[2] + uy * x[3]
        jac = np.array([
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [(x[2] - ux * vr) / d, (x[3] - uy * vr) / d, ux, uy],
        ])  # fmt: skip
        return np.array([x[0], x[1], vr]), jac

    def prior(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the predicted measurement and its covariance: the next frame's prior.

        Returns
        -------
        z : (3,) float64 ndarray
            h(x) = (x, y, v_r) in m, m, m/s, v_r the radial speed.
        cov : (3, 3) float64 ndarray
            H P Hᵀ, its covariance.
        """
        z, hj = self._h(self.state)
        return z, hj @ self.covariance @ hj.T

    @property
    def direction(self) -> float:
        """The predicted UE angle from the array axis (rad): where to steer the sensing beam."""
        return float(aoa_of(self.scenario, self.state[:2]))

    def update(self, z: np.ndarray | None, r: np.ndarray | None) -> Update:
        """Fold in a fix z = (x̂, ŷ, v̂) with covariance r, unless the χ² gate rejects it.

        The EKF step of docs/model.md §10.2 in Rust (``irslc._core.ekf_update``): the fix's
        covariance R (1 + κ), the χ²₃ gate, a second try under the maneuver hypothesis for a
        gated fix, and Joseph's covariance update. A gated fix widens the covariance (so that
        the next consistent fixes pass); no fix, or a singular innovation covariance, only
        counts a coasting frame.

        Parameters
        ----------
        z : (3,) array_like of float, (m, m, m/s), or None
            The fix (x̂, ŷ, v̂), v̂ the radial speed; None when the frame gave no fix.
        r : (3, 3) array_like of float, or None
            Its covariance (e.g. :func:`measurement_covariance`); None when there is none.

        Returns
        -------
        Update
            Whether the fix was accepted, its NIS and the status ("updated", "maneuver",
            "gated", "no-fix").
        """
        if z is None or r is None:
            self.coasting += 1
            return Update(False, math.nan, "no-fix")
        rr = np.ascontiguousarray(r, dtype=np.float64)
        # the prediction, for the outlier hypothesis (the update replaces these arrays rather
        # than writing into them); the hypothesis itself is computed when the planner asks
        prior = (self.state, self.covariance, self.nis_scale, self.consider) \
            if OUTLIER_SHARE > 0 else None  # fmt: skip
        step = _core.ekf_update(self.state, self.covariance,
                                np.ascontiguousarray(z, dtype=np.float64), rr, self._cache[3])  # fmt: skip
        status, nis = step.status, step.nis
        if status == "no-fix":
            self.coasting += 1
            return Update(False, math.nan, status)
        self.covariance = step.covariance
        if status == "gated":
            self.coasting += 1
            return Update(False, nis, status)
        self.state = step.state
        self.coasting = 0
        if prior is not None:
            self._outlier_in, self._outlier = (*prior, z, rr, step.kappa), None
        new = step.kappa * rr[:2, :2]
        w = CONSIDER_WEIGHT
        # the bias covariance: the last fix's (w = 1), or an exponential average over the
        # accepted fixes, started at the first (§10.2)
        self.consider = (
            new if w >= 1.0 or not self.consider.any() else (1 - w) * self.consider + w * new
        )
        # innovation-based consistency: an exponential average of NIS / 3 (its mean for a
        # consistent filter is 1); the posterior the tracker reports is widened by it (§10.2)
        self.nis_scale = (1 - NIS_WEIGHT) * self.nis_scale + NIS_WEIGHT * nis / 3
        return Update(True, nis, status)

    @property
    def outlier(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """The hypothesis that this frame's accepted fix is an outlier (docs/model.md §10.4).

        (w, mean (2,) m, covariance (2, 2) m²) of :func:`outlier_hypothesis` for the prediction
        and the fix of the last :meth:`update`, with the prior ε = :data:`OUTLIER_SHARE`
        σ⁻²/(σ⁻² + σ₀²), σ⁻² the trace of the predicted reported position covariance and σ₀ =
        :data:`OUTLIER_SCALE_M` (ε = :data:`OUTLIER_SHARE` when σ₀ = 0); computed on first
        access. None when the last step was not an accepted update, after :meth:`predict`, or
        with :data:`OUTLIER_SHARE` = 0.
        """
        if self._outlier is None and self._outlier_in is not None:
            x, p, nis_scale, consider, z, rr, kappa = self._outlier_in
            # the trace of the reported covariance the prediction had (position_covariance)
            var = float(np.trace(_reported(p, nis_scale, consider)))
            s0 = OUTLIER_SCALE_M**2
            eps = OUTLIER_SHARE * (var / (var + s0) if s0 > 0 else 1.0)
            self._outlier = outlier_hypothesis(x[:2], p[:2, :2], np.asarray(z, float)[:2],
                                               rr[:2, :2] * (1 + kappa), share=eps)  # fmt: skip
        return self._outlier

    @property
    def position_covariance(self) -> np.ndarray:
        """The reported (2, 2) position covariance (m²) of the posterior.

        The filter's, widened by the recent innovations when they are larger than the filter
        expects (max(1, NIS average / 3), with :data:`NIS_WEIGHT` > 0; off by default), plus
        the last accepted fix's bias covariance κ R (which the filter's averaging over frames
        does not remove; docs/model.md §10.2).
        """
        return _reported(self.covariance, self.nis_scale, self.consider)


def _reported(p: np.ndarray, nis_scale: float, consider: np.ndarray) -> np.ndarray:
    """The reported position covariance of a filter covariance P (4, 4), its NIS average and
    consider term (:attr:`Tracker.position_covariance`, docs/model.md §10.2)."""
    out: np.ndarray = p[:2, :2] * max(1.0, nis_scale) + consider
    return out


def outlier_hypothesis(prior_mean: np.ndarray, prior_cov: np.ndarray, fix: np.ndarray,
                       fix_cov: np.ndarray, share: float | None = None,
                       spread: float | None = None) -> tuple[float, np.ndarray, np.ndarray]:  # fmt: skip
    """The hypothesis that an accepted position fix is an outlier (docs/model.md §10.4).

    Two explanations of the fix z given the predicted position N(x⁻, P⁻): it is right,
    z ~ N(x⁻, P⁻ + R), with prior probability 1 − ε; or it is an outlier, off the truth by an
    N(0, ℓ² I) error beyond its R, z ~ N(x⁻, P⁻ + R + ℓ² I), with probability ε. Their
    posterior probabilities follow from those two densities at z; under the outlier hypothesis
    the position posterior is the prediction updated by z with the noise R + ℓ² I.

    Parameters
    ----------
    prior_mean : numpy.ndarray
        x⁻, the predicted position (m), shape (2,).
    prior_cov : numpy.ndarray
        P⁻, its covariance (m²), shape (2, 2).
    fix : numpy.ndarray
        z, the fix's position (m), shape (2,).
    fix_cov : numpy.ndarray
        R, the covariance the update gave the fix (m²), shape (2, 2).
    share : float or None, optional
        ε in [0, 1); None (the default) takes :data:`OUTLIER_SHARE`.
    spread : float or None, optional
        ℓ (m) > 0; None (the default) takes :data:`OUTLIER_SPREAD_M`.

    Returns
    -------
    tuple
        (w, mean, covariance): the posterior probability of the outlier hypothesis, and the
        position posterior under it (m, float shape (2,); m², float shape (2, 2)).

    Raises
    ------
    irslc.InvalidInputError
        When `share` is not in [0, 1) or `spread` is not finite and > 0.
    """
    eps = OUTLIER_SHARE if share is None else float(share)
    ell = OUTLIER_SPREAD_M if spread is None else float(spread)
    if not 0.0 <= eps < 1.0:
        raise InvalidInputError(f"share: must be in [0, 1), got {share!r}")
    if not (math.isfinite(ell) and ell > 0):
        raise InvalidInputError(f"spread: must be finite and > 0, got {spread!r}")
    nu = np.asarray(fix, float) - np.asarray(prior_mean, float)
    p = np.asarray(prior_cov, float)
    s_c = p + np.asarray(fix_cov, float)
    s_o = s_c + ell**2 * np.eye(2)

    def log_density(s: np.ndarray) -> float:
        return float(-0.5 * nu @ np.linalg.solve(s, nu) - 0.5 * np.linalg.slogdet(s)[1])

    if eps <= 0:
        w = 0.0
    else:
        d = math.log1p(-eps) + log_density(s_c) - math.log(eps) - log_density(s_o)
        w = 1.0 / (1.0 + math.exp(min(d, 700.0)))
    gain = np.linalg.solve(s_o, p).T  # P⁻ (R + ℓ² I + P⁻)⁻¹ (S_o symmetric)
    return w, np.asarray(prior_mean, float) + gain @ nu, _symmetric(p - gain @ p)


def _reflected(s: Scenario, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The prediction (x, P) through the trajectory's boundary rule g (docs/model.md §10.2).

    x ← g(x), P ← J P Jᵀ with J = ∂g/∂x by central differences (g is piecewise smooth: a mirror
    across the boundary crossed, the velocity component normal to it flipped; a step of 1e-7
    of the scale of each coordinate stays on one piece except within that distance of a
    boundary). (x, P) unchanged when g leaves the position where it is.
    """

    def g(v: np.ndarray) -> np.ndarray:
        q, w = _keep_inside(s, v[:2], v[2:])
        return np.concatenate([q, w])

    gx = g(x)
    if np.array_equal(gx, x):
        return x, p
    jac = np.empty((4, 4))
    for j in range(4):
        h = 1e-7 * max(1.0, abs(float(x[j])))
        e = np.zeros(4)
        e[j] = h
        jac[:, j] = (g(x + e) - g(x - e)) / (2 * h)
    return np.ascontiguousarray(gx), np.ascontiguousarray(_symmetric(jac @ p @ jac.T))


def bias_ratio(r: np.ndarray | list[list[float]]) -> float:
    """The ratio κ = σ²/ℓ₀² of a fix's bias variance to its CRLB (docs/model.md §10.2).

    σ² is the fix's per-axis position variance tr(R_pos)/2 and ℓ₀ = :data:`BIAS_LENGTH_M`.
    Second-order bias of a maximum-likelihood fit grows as σ², so κ is negligible at high SNR;
    it is capped at :data:`KAPPA_MAX` (1: beyond σ = ℓ₀ the bias is taken at the noise level).

    Parameters
    ----------
    r : numpy.ndarray or list of list of float
        The fix's measurement covariance R, shape (≥ 2, ≥ 2), its leading (2, 2) block R_pos
        the position covariance (m²), e.g. from :func:`measurement_covariance`.

    Returns
    -------
    float
        κ (dimensionless, ≥ 0 for a covariance).
    """
    kappa = float(r[0][0] + r[1][1]) / 2 / BIAS_LENGTH_M**2
    return min(kappa, KAPPA_MAX) if math.isfinite(kappa) else kappa


def _unit_vectors(s: Scenario, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = q - np.array(s.bs_position_m)
    u = r / np.linalg.norm(r)
    return u, np.array([-u[1], u[0]])


# ----------------------------------------------------------------------------------------------
# warm-started Algorithm 1


def idr_lengths_at(scenario: Scenario, q_old: np.ndarray, angles: np.ndarray,
                   lengths: np.ndarray, q_new: np.ndarray) -> np.ndarray:  # fmt: skip
    """The IDR round-trip lengths with the UE moved, the buildings fixed (docs/model.md §10.3).

    The buildings stay where the old fix puts them: building k lies at r_k along its arrival
    angle θ_k with r_k + ‖Q_UE − Q_k‖ = L_k − d_0, so r_k = (c² − ‖w‖²) / (2 (c − w·e_k)),
    w = Q_UE − Q_BS, c = L_k − d_0. A degenerate geometry keeps L_k + 2 Δd_0.

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS and the array frame (e_x, e_y).
    q_old : numpy.ndarray
        The old fix's UE position (m), shape (2,).
    angles : numpy.ndarray
        The old fix's IDR arrival angles θ_k (rad from e_x), shape (K,).
    lengths : numpy.ndarray
        The old fix's IDR round-trip lengths L_k (m), shape (K,).
    q_new : numpy.ndarray
        The new UE position (m), shape (2,).

    Returns
    -------
    numpy.ndarray
        The IDR round-trip lengths at `q_new` (m), float shape (K,), each at least
        2 ‖q_new − Q_BS‖ + 1 mm (longer than the new DR round trip).
    """
    s = scenario
    q0 = np.array(s.bs_position_m)
    ex, ey = np.array(s.axis), np.array(s.normal)
    w = np.asarray(q_old, float) - q0
    d_old = float(np.linalg.norm(w))
    d_new = float(np.linalg.norm(np.asarray(q_new, float) - q0))
    out = np.asarray(lengths, float) + 2 * (d_new - d_old)
    for k, (th, length) in enumerate(zip(angles, lengths, strict=True)):
        e = np.cos(th) * ex + np.sin(th) * ey
        c = length - d_old
        den = 2 * (c - w @ e)
        if den > 1e-9:
            r = (c * c - w @ w) / den
            if r > 0:
                qk = q0 + r * e
                out[k] = d_new + np.linalg.norm(np.asarray(q_new) - qk) + r
    floored: np.ndarray = np.maximum(out, 2 * d_new + 1e-3)
    return floored


def residual_ok(scenario: Scenario, echo: Echo, cost: float) -> bool:
    """The warm fit's residual test, cost / σ² ≤ n + z √n (docs/model.md §10.3).

    n = N_c M N_R complex samples and z = :data:`RESIDUAL_Z` (for a correct fit cost/σ² is
    Gamma(n − p/2) distributed, p real unknowns).

    Parameters
    ----------
    scenario : Scenario
        Supplies N_c, M and N_R.
    echo : Echo
        The frame's echo: its noise variance σ² (W per subcarrier) and, for a noise-free echo,
        its energy ‖y‖².
    cost : float
        The fit's residual ‖y − F(p̂) ĥ‖², in the units of σ².

    Returns
    -------
    bool
        Whether the fit passes: False for a non-finite cost; for a noise-free echo (σ² ≤ 0)
        the fit must be exact, cost ≤ 10⁻²⁰ ‖y‖².
    """
    n = scenario.n_sense_subcarriers * scenario.n_symbols * scenario.n_rx
    var = echo.noise_variance
    if not math.isfinite(cost):
        return False
    if var <= 0:  # a noise-free echo: the fit must be exact
        return cost <= 1e-20 * float(np.sum(np.abs(echo.y) ** 2))
    return cost / var <= n + RESIDUAL_Z * math.sqrt(n)


@dataclass(frozen=True)
class Fix:
    """One frame's fix (docs/model.md §10.3).

    Attributes
    ----------
    location : Location
        The fix.
    mode : str
        "warm" (the warm-started fit was accepted) or "cold" (the full search).
    seconds : float, s
        The wall time of the fix.
    """

    location: Location
    mode: str
    seconds: float


def near_dr_paths(scenario: Scenario, loc: Location) -> list[int]:
    """The IDR paths close to the DR, where a fit can exchange the two (docs/model.md §10.3).

    Close means a path length within a quarter resolution cell c/(4 N_c Δf) of the DR round
    trip and a direction cosine within the beamwidth 2/N_R (a building next to the UE; the pair
    rule of the full search's polish, docs/model.md §4).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS, c, N_c, Δf and N_R.
    loc : Location
        The fix: its position, AoA and IDR angles and lengths.

    Returns
    -------
    list of int
        The indices k (0-based, into ``loc.idr_angles``) of the close paths, ascending.
    """
    s = scenario
    q0 = _context(s).q0
    d = math.hypot(loc.position[0] - q0[0], loc.position[1] - q0[1])
    cell = 0.25 * s.speed_of_light_mps / (s.n_sense_subcarriers * s.subcarrier_spacing_hz)
    c0, bw = math.cos(loc.aoa), 2.0 / s.n_rx
    return [k for k in range(loc.idr_angles.size)
            if loc.idr_lengths[k] - 2 * d < cell
            and abs(math.cos(loc.idr_angles[k]) - c0) < bw]  # fmt: skip


def exchanged_states(scenario: Scenario, loc: Location) -> list[np.ndarray]:
    """The states with the DR and an IDR path k of :func:`near_dr_paths` exchanged.

    As the full search's exchange moves (docs/model.md §4): the UE put at range L_k/2 on the
    angle θ_k, path k given the old DR angle and a length 0.25 m above the new DR round trip
    (every IDR length at least that).

    Parameters
    ----------
    scenario : Scenario
        Supplies Q_BS, the array frame and the constants of :func:`near_dr_paths`.
    loc : Location
        The fix.

    Returns
    -------
    list of numpy.ndarray
        One full state p = (x, y, v, θ_1..θ_K, L_1..L_K) per path of :func:`near_dr_paths`,
        float shape (3 + 2K,), in m, m/s, rad and m; empty when no path is close.
    """
    return [_exchange(scenario, loc, k) for k in near_dr_paths(scenario, loc)]


def _exchange(scenario: Scenario, loc: Location, k: int) -> np.ndarray:
    """The full state with the DR and IDR path k exchanged (:func:`exchanged_states`)."""
    q0 = np.array(scenario.bs_position_m)
    ex, ey = np.array(scenario.axis), np.array(scenario.normal)
    d = 0.5 * loc.idr_lengths[k]
    th = loc.idr_angles[k]
    q = q0 + d * (np.cos(th) * ex + np.sin(th) * ey)
    angles = loc.idr_angles.copy()
    angles[k] = loc.aoa
    lengths = np.maximum(loc.idr_lengths, 2 * d + 0.25)
    lengths[k] = 2 * d + 0.25
    return np.concatenate([q, [loc.speed], angles, lengths])


class _Context:
    """What the warm path needs of a scenario, computed once per scenario (a frozen object, so
    the last one seen is kept by identity): the core frame, the fit's region and excess-length
    bound, the echo's shapes, Q_BS and e_x."""

    def __init__(self, s: Scenario):
        from irslc.localization import max_excess_length, region

        self.frame = s.frame()
        self.extra = (region(s), max_excess_length(s))
        self.k = s.n_scatterers
        self.y_shape = (s.n_sense_subcarriers, s.n_symbols, s.n_rx)
        self.x_shape = (s.n_sense_subcarriers, s.n_symbols, s.n_tx)
        self.q0 = (float(s.bs_position_m[0]), float(s.bs_position_m[1]))
        self.axis = s.axis


#: (scenario, _Context) of the last scenario seen, replaced as one tuple (so that a thread never
#: reads one scenario's context under another's key)
_LAST: tuple[Any, Any] = (None, None)


def _context(s: Scenario) -> _Context:
    global _LAST
    last = _LAST
    if last[0] is s:
        ctx: _Context = last[1]
        return ctx
    ctx = _Context(s)
    _LAST = (s, ctx)
    return ctx


def _checked(a: Any, shape: tuple[int, ...]) -> bool:
    """Whether ``a`` is already what the core takes: a C-contiguous complex128 array of this
    shape (else the full checks of :func:`irslc.localization.locate` run). Its finiteness is
    the core's to check: ``fit_state`` scans y and x on every call (a pass of N_c M N_R
    elements, cheaper than a NumPy sum from Python) and raises InvalidInputError naming ``y``
    or ``x`` on a NaN or inf element."""
    return (type(a) is np.ndarray and a.dtype == np.complex128 and a.shape == shape
            and a.flags.c_contiguous)  # fmt: skip


class _Fitter:
    """:func:`irslc.localization.fit_state` for several starts on one frame, the echo's type,
    dtype, shape and layout checked once in Python (its finiteness by the core on each call;
    the warm path's fits are cheap enough for the checks to matter)."""

    def __init__(self, scenario: Scenario, echo: Echo):
        from irslc.localization import _frames

        self.s = scenario
        self.ctx = c = _context(scenario)
        if _checked(echo.y, c.y_shape) and _checked(echo.x, c.x_shape):
            self.y, self.x = echo.y, echo.x
        else:
            self.y, self.x = _frames(scenario, echo.y, echo.x, None)
        self.k = c.k

    def __call__(self, p0: np.ndarray, *, max_iter: int = 200, tol: float = 1e-12,
                 mode: str = "cold", exchanges: bool = False) -> Location:  # fmt: skip
        p = np.ascontiguousarray(p0, dtype=np.float64)
        if p.shape != (3 + 2 * self.k,) or not np.isfinite(p).all():
            raise InvalidInputError(f"p0: expected a finite ({3 + 2 * self.k},) state, got {p0!r}")
        c = self.ctx
        fit = _core.fit_state(c.frame, self.y, self.x, p, max_iter, tol, *c.extra, exchanges)
        # the Location of the fit (as localization._location_of_fit, θ̂_0 by eq. 37)
        pos = fit.position
        rx, ry = pos[0] - c.q0[0], pos[1] - c.q0[1]
        cos_a = (rx * c.axis[0] + ry * c.axis[1]) / math.hypot(rx, ry)
        return Location(position=pos, speed=fit.speed, aoa=math.acos(min(max(cos_a, -1.0), 1.0)),
                        gains=fit.gains, idr_angles=fit.idr_angles, idr_lengths=fit.idr_lengths,
                        iterations=fit.iterations, converged=fit.converged, reason=fit.reason,
                        cost=fit.cost, method="proposed", mode=mode)  # fmt: skip


def locate_warm(echo: Echo, scenario: Scenario, p0: np.ndarray, prior: np.ndarray | None = None,
                *, cold_scenario: Scenario | None = None) -> Fix:  # fmt: skip
    """Algorithm 1 from a predicted full state p0 = (x, y, v, θ_1..θ_K, L_1..L_K).

    One fit (:func:`irslc.localization.fit_state`) and its DR ↔ IDR exchanges with the paths
    within a resolution cell of the DR (:func:`exchanged_states`; a building next to the UE
    gives an IDR path nearly equal to the DR, and a fit can settle with the two exchanged), the
    least cost kept; accepted when it converged and passes :func:`residual_ok`, else the full
    search of :func:`irslc.locate` with ``prior`` (docs/model.md §10.3).

    Parameters
    ----------
    echo : Echo
        The frame's echo.
    scenario : Scenario
        The scenario of the warm fit.
    p0 : numpy.ndarray
        The predicted full state, float shape (3 + 2K,): position (m), speed (m/s), IDR angles
        (rad) and IDR round-trip lengths (m).
    prior : numpy.ndarray or None, optional
        The prior of the full search's fallback, as :func:`irslc.locate` takes it; None (the
        default) for none.
    cold_scenario : Scenario or None, optional
        The scenario of the full search's fallback; None (the default) uses `scenario`.

    Returns
    -------
    Fix
        The fix, ``mode`` "warm" or "cold", and its wall time.

    Raises
    ------
    irslc.InvalidInputError
        When `p0` is not a finite (3 + 2K,) state, or `echo` does not fit `scenario`.
    """
    t0 = time.perf_counter()
    # the fit and its exchanges in one call of the core (locate::init::fit_with_exchanges): the
    # exchanges at the full search's settings, the winner refined (docs/model.md §10.3)
    loc = _Fitter(scenario, echo)(p0, mode="warm", exchanges=True)
    if loc.converged and residual_ok(scenario, echo, loc.cost):
        return Fix(loc, "warm", time.perf_counter() - t0)
    loc = locate(cold_scenario or scenario, echo, prior=prior)
    return Fix(loc, "cold", time.perf_counter() - t0)


# ----------------------------------------------------------------------------------------------
# plans that deliver


@dataclass(frozen=True)
class RobustPlan:
    """A plan made on the posterior (docs/model.md §10.4).

    Attributes
    ----------
    allocation : Allocation or None
        Algorithm 4 on the gains at the posterior mean, for targets raised by ``margin``.
    margin : float
        The relative margin on both targets (0 = plan at the mean).
    confidence : float
        The fraction of the posterior samples on which the plan meets both targets.
    energy : float, W
        The plan's total power (inf when nothing is feasible).
    rate, mutual_information : float, bit/s/Hz
        What it delivers on the true gains.
    delivered : bool
        Both targets met on the true gains.
    """

    allocation: Allocation | None
    margin: float
    confidence: float
    energy: float
    rate: float
    mutual_information: float
    delivered: bool


def _delivers(
    alloc: Allocation, sc: np.ndarray, sr: np.ndarray, c_min: float, i_min: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(met, rate, mutual information) of the plan on gains of shape (N,) or (S, N): the sums
    of log2(1 + P_n SINR_n) over the communication and the sensing subcarriers, in Rust
    (``_core.plan_rates``, one logarithm per sum: the planner's inner loop, §10.4)."""
    g = np.ascontiguousarray(alloc.gamma, dtype=bool)
    p = np.ascontiguousarray(alloc.power, dtype=np.float64)
    one = sc.ndim == 1
    rate, mi = _core.plan_rates(g, p, np.ascontiguousarray(np.atleast_2d(sc), dtype=np.float64),
                                np.ascontiguousarray(np.atleast_2d(sr), dtype=np.float64))  # fmt: skip
    met = (rate >= c_min * (1 - 1e-12)) & (mi >= i_min * (1 - 1e-12))
    if one:
        return met[0], rate[0], mi[0]
    return met, rate, mi


def _planned_and_actual(s: Scenario, trial: Trial, mean: np.ndarray) -> tuple[LinkGains, LinkGains]:
    """The gains the BS plans with (UE at ``mean``) and the true ones, beams at ``mean``: those
    of ``link_gains(s, trial_at(s, trial, mean), direction=θ̂)`` and of ``link_gains(s, trial,
    direction=θ̂)``, by :func:`gains_at` at the two positions (one call, whose constants the
    posterior draws of the same frame and beam reuse)."""
    direction = float(aoa_of(s, mean))
    q = np.stack([np.asarray(mean, dtype=float), trial.ue_position])
    sc, sr = gains_at(s, trial, q, direction)
    beta = 10 ** (-path_loss_db(s, np.linalg.norm(q - np.array(s.bs_position_m), axis=1),
                                trial.shadowing_db) / 10)  # fmt: skip
    return (LinkGains(sinr_rad=sr[0], sinr_com=sc[0], direction=direction, beta=float(beta[0])),
            LinkGains(sinr_rad=sr[1], sinr_com=sc[1], direction=direction, beta=float(beta[1])))  # fmt: skip


def _oracle(s: Scenario, trial: Trial) -> Allocation:
    """Algorithm 4 planned at the true position with the beams at the true angle: the
    ``sweep.best`` of ``plan_allocation(s, trial)``, on :func:`gains_at`'s gains at the truth."""
    sc, sr = gains_at(s, trial, trial.ue_position, float(trial.ue_angle))
    return _best_plan(sc[0], sr[0], s.c_min_bits, s.i_min_bits, s.p_max_w)


def plan_robust(
    scenario: Scenario,
    trial: Trial,
    mean: np.ndarray,
    covariance: np.ndarray | None = None,
    *,
    confidence: float | None = 0.95,
    margin: float | None = None,
    n_samples: int = 256,
    rng: RngLike = None,
    outlier: tuple[float, np.ndarray, np.ndarray] | None = None,
    _gains: tuple[LinkGains, LinkGains] | None = None,
) -> RobustPlan:
    """Plan Algorithm 4 so that both targets hold on the true gains with a given probability.

    The probability is ``confidence`` under the posterior N(mean, covariance) of the UE
    position. The beams point at the posterior mean's direction. Algorithm 4 runs on the gains
    at the mean with both targets raised by a margin m; m is the least (bisected to 5 %) for
    which the plan meets both targets on the gains at k of the S = ``n_samples`` posterior
    draws (:func:`gains_at`), k = ⌈(S + 1) confidence⌉, so that the expected coverage is
    ≥ ``confidence`` (S is raised to c / (1 − c) when that is larger, e.g. 999 at 0.999). When
    no feasible plan reaches it, the plan of largest feasible margin is returned (its
    ``confidence`` below the one asked for). With ``margin`` instead, m is fixed (the naive
    baseline) and the confidence is only reported. The true trial is used for the delivery
    check only (docs/model.md §10.4).

    Parameters
    ----------
    scenario : Scenario
        Supplies the targets C_min, I_min (bit/s/Hz) and P_max (W).
    trial : Trial
        The true scene: its gains check the delivery; its scene, with the UE moved, gives the
        planning gains.
    mean : numpy.ndarray
        The posterior mean of the UE position (m), shape (2,).
    covariance : numpy.ndarray or None, optional
        The posterior covariance of the position (m²), finite shape (2, 2); None (the default)
        plans at the mean (m = 0, or `margin`) and reports confidence 1 for a feasible plan.
    confidence : float or None, optional
        The probability asked for, in (0, 1); default 0.95. None plans at m = 0 (or `margin`).
    margin : float or None, optional
        A fixed relative margin m on both targets (0 = plan at the mean); None (the default)
        searches m for `confidence`.
    n_samples : int, optional
        The number S of posterior draws (Student-t of scale `covariance`, :data:`PLAN_DOF`
        degrees of freedom); default 256.
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator, optional
        The draws' randomness (SPEC 7); None (the default) takes fresh OS entropy.
    outlier : tuple or None, optional
        (w, mean, covariance): a second component of the posterior, of probability w in
        [0, 1], mean (2,) m and covariance (2, 2) m², positive definite
        (:attr:`Tracker.outlier`, :func:`outlier_hypothesis`); round(w S) of the S draws are
        taken from it (Gaussian, from the same normals). None (the default): the posterior
        above alone. Ignored when `covariance` is None (no draws).
    _gains : tuple of LinkGains or None, optional
        Private: the (planned, true) gains when the caller already has them; None (the
        default) computes them. Not part of the API.

    Returns
    -------
    RobustPlan
        The plan, its margin and confidence, its total power (W; inf when nothing is feasible)
        and what it delivers on the true gains.

    Raises
    ------
    irslc.InvalidInputError
        When `covariance` is not a finite (2, 2) matrix, `confidence` is not in
        (0, 1 − 10⁻⁶], `outlier` is not a (w, (2,), (2, 2)) triple with w in [0, 1], or `rng`
        is not a valid seed.
    """
    s = scenario
    mean = np.asarray(mean, dtype=float)
    if confidence is not None:
        confidence = check_confidence("confidence", confidence)
    if outlier is not None:
        outlier = _checked_outlier(outlier)
    rng = as_rng(rng)
    direction = float(aoa_of(s, mean))
    base, actual = _gains if _gains is not None else _planned_and_actual(s, trial, mean)
    c_min, i_min = s.c_min_bits, s.i_min_bits
    if covariance is not None:
        cov = np.asarray(covariance, dtype=float)
        if cov.shape != (2, 2) or not np.all(np.isfinite(cov)):
            raise InvalidInputError(f"covariance: expected a finite (2, 2) matrix, got {cov!r}")
        chol = np.linalg.cholesky(0.5 * (cov + cov.T) + 1e-18 * np.eye(2))
        if confidence is not None and margin is None:
            # enough draws for the order statistic to exist below S: (S + 1) c ≤ S (§10.4)
            n_samples = max(n_samples, math.ceil(confidence / (1 - confidence)))
        zn = rng.standard_normal((n_samples, 2))
        z = zn @ chol.T
        if PLAN_DOF is not None:  # a Student-t of scale Σ: a Gaussian of uncertain scale
            z = z / np.sqrt(rng.chisquare(PLAN_DOF, n_samples) / PLAN_DOF)[:, None]
        draws = mean + z
        n_out = 0 if outlier is None else min(round(outlier[0] * n_samples), n_samples)
        if n_out > 0 and outlier is not None:
            # the outlier hypothesis's share of the draws, Gaussian, from the same normals (no
            # more randomness: the stream, and so every later frame's draws, stay as they are)
            ch_o = np.linalg.cholesky(outlier[2])
            start = n_samples - n_out
            draws[start:] = outlier[1] + zn[start:] @ ch_o.T
        sc_sr: tuple[np.ndarray, np.ndarray] | None = gains_at(s, trial, draws, direction)
    else:
        sc_sr = None

    def plan(m: float) -> tuple[Allocation | None, float]:
        best = _best_plan(base.sinr_com, base.sinr_rad, c_min * (1 + m), i_min * (1 + m), s.p_max_w)
        if not best.feasible:
            return None, 0.0
        if sc_sr is None:
            return best, 1.0
        return best, float(np.mean(_delivers(best, *sc_sr, c_min, i_min)[0]))

    if margin is not None or confidence is None or sc_sr is None:
        m = 0.0 if margin is None else margin
        best, conf = plan(m)
    else:
        # the plan must deliver on k of the S draws, k = ⌈(S + 1) confidence⌉: the expected
        # coverage of that order statistic, k / (S + 1), is then ≥ confidence (§10.4)
        n_draws = sc_sr[0].shape[0]
        need = min(math.ceil((n_draws + 1) * confidence), n_draws) / n_draws
        m, (best, conf) = 0.0, plan(0.0)
        if best is not None and conf < need:
            # first guess: the confidence-quantile of the relative deficits of the plan at the
            # mean (rates grow about linearly with the targets); then bracket and bisect to 5 %
            _, rate, mi = _delivers(best, *sc_sr, c_min, i_min)
            with np.errstate(divide="ignore"):
                deficit = np.maximum(c_min / rate, i_min / mi) - 1
            # (the order statistic itself, not an interpolation: a draw whose rate is 0 has an
            # infinite deficit, and inf − inf would give NaN; capped at 100 %, where the
            # bracketing below stops anyway)
            first = float(np.quantile(np.maximum(deficit, 0), need, method="higher"))
            lo, hi = 0.0, min(max(first, 1e-6), 1.0) if not math.isnan(first) else 1.0
            ok = (0.0, best, conf)  # the feasible plan of largest margin tried so far
            best_hi, conf_hi = plan(hi)
            while best_hi is not None and conf_hi < need and hi < 1.0:
                ok = (hi, best_hi, conf_hi)
                lo, hi = hi, 2 * hi
                best_hi, conf_hi = plan(hi)
            if best_hi is None:
                # the targets cannot be raised that far: bisect the feasibility boundary (to
                # 5 %); the plan of largest feasible margin is the most robust there is
                f_lo, f_hi = lo, hi
                for _ in range(20):
                    if f_hi - f_lo <= 0.05 * f_hi:
                        break
                    mid = 0.5 * (f_lo + f_hi)
                    b, c = plan(mid)
                    if b is None:
                        f_hi = mid
                    elif c >= need:
                        hi, best_hi, conf_hi = mid, b, c
                        break
                    else:
                        f_lo, lo, ok = mid, mid, (mid, b, c)
            while best_hi is not None and conf_hi >= need and hi - lo > 0.05 * hi:
                mid = 0.5 * (lo + hi)
                b, c = plan(mid)
                if b is not None and c >= need:
                    hi, best_hi, conf_hi = mid, b, c
                else:
                    lo = mid
            m, best, conf = (hi, best_hi, conf_hi) if best_hi is not None else ok
    if best is None:
        return RobustPlan(None, m, 0.0, math.inf, 0.0, 0.0, False)
    met, rate, mi = _delivers(best, actual.sinr_com, actual.sinr_rad, c_min, i_min)
    return RobustPlan(best, m, conf, float(best.total), float(rate), float(mi), bool(met))


def _checked_outlier(o: Any) -> tuple[float, np.ndarray, np.ndarray]:
    """`outlier` of :func:`plan_robust`, checked: (a real w in [0, 1], a finite (2,) mean, a
    finite positive-definite (2, 2) covariance)."""
    msg = "outlier: expected (w in [0, 1], mean (2,), positive-definite covariance (2, 2)), got"
    if not (isinstance(o, tuple) and len(o) == 3) or isinstance(o[0], bool) \
            or not isinstance(o[0], (int, float, np.integer, np.floating)):  # fmt: skip
        raise InvalidInputError(f"{msg} {o!r}")
    try:
        m, c = np.asarray(o[1], dtype=float), np.asarray(o[2], dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{msg} {o!r}") from None
    w = float(o[0])
    if not (0.0 <= w <= 1.0) or m.shape != (2,) or c.shape != (2, 2) \
            or not (np.all(np.isfinite(m)) and np.all(np.isfinite(c))):  # fmt: skip
        raise InvalidInputError(f"{msg} {o!r}")
    c = _symmetric(c)
    if np.linalg.eigvalsh(c)[0] <= 0:
        raise InvalidInputError(f"{msg} {o!r}")
    return w, m, c


# ----------------------------------------------------------------------------------------------
# the closed loop


@dataclass(frozen=True, eq=False)
class Track:
    """A tracked run: per-frame arrays of shape (F,) for one trajectory, (U, F) for U.

    The closed loop of docs/model.md §10.5; ``...`` below stands for (F,) or (U, F).

    Attributes
    ----------
    position_error : m
        ‖posterior mean − true position‖ after the frame's update.
    fix_error : m
        ‖single-frame fix − true position‖ (Algorithm 1 on that frame alone; NaN without a fix).
    fix_nees : float
        The fix's position NEES against its own covariance (NaN without one).
    nees : float
        Position NEES eᵀ P⁻¹ e of the posterior (χ²₂ for a consistent filter).
    sigma : m
        √tr P_pos, the filter's position σ.
    peb : m
        The frame's PEB (the CRLB at the truth, §4).
    delivered : bool
        Both targets met on the true gains by the frame's plan.
    energy, energy_oracle : W
        The plan's total; Algorithm 4 planned at the true position (inf when infeasible).
    margin : float
        The relative target margin the plan used.
    locate_seconds : s
        Wall time of the frame's locate (warm fit, and the full search if it ran).
    mode : str
        "warm" or "cold" (the full search ran).
    status : str
        "init", "updated", "maneuver", "gated", "switched" (the track replaced by the second
        hypothesis a gated fix started, §10.2), "no-fix", "reinit" (a lost track restarted
        cold).
    estimates, fixes : (..., 2) m
        Posterior means and single-frame fixes.
    covariances : (..., 2, 2) m²
        Posterior position covariances (the 95 % ellipses of the figure).
    truth : (..., 2) m
        True positions.
    confidence : float or None
        The ``confidence`` the loop planned with (None with a fixed margin).
    fixed_margin : float or None
        The fixed ``margin`` the loop planned with (None with a confidence).
    baseline_margins : (M,) float64
        The fixed margins of ``track(..., baselines=...)``, planned on the same posteriors.
    baseline_delivered, baseline_energy : (..., M) bool and float64, W
        Their delivery on the true gains and total power.
    extra_confidences : (C,) float64
        Further confidences of ``track(..., extra_confidences=...)`` planned on the same
        posteriors.
    extra_delivered, extra_energy, extra_margin : (..., C) bool, float64 (W), float64
        Their delivery on the true gains, total power and the margin each plan used.
    """

    position_error: np.ndarray
    fix_error: np.ndarray
    fix_nees: np.ndarray
    nees: np.ndarray
    sigma: np.ndarray
    peb: np.ndarray
    delivered: np.ndarray
    energy: np.ndarray
    energy_oracle: np.ndarray
    margin: np.ndarray
    locate_seconds: np.ndarray
    mode: np.ndarray
    status: np.ndarray
    estimates: np.ndarray
    fixes: np.ndarray
    covariances: np.ndarray
    truth: np.ndarray
    confidence: float | None
    fixed_margin: float | None
    baseline_margins: np.ndarray = field(default_factory=lambda: np.zeros(0))
    baseline_delivered: np.ndarray | None = None
    baseline_energy: np.ndarray | None = None
    extra_confidences: np.ndarray = field(default_factory=lambda: np.zeros(0))
    extra_delivered: np.ndarray | None = None
    extra_energy: np.ndarray | None = None
    extra_margin: np.ndarray | None = None

    @property
    def delivered_fraction(self) -> float:
        """Fraction of frames whose plan met both targets on the true gains."""
        return float(np.mean(self.delivered))

    @property
    def overhead(self) -> np.ndarray:
        """energy / energy_oracle − 1 per frame (NaN where either is infinite)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            o = self.energy / self.energy_oracle - 1
        return np.where(np.isfinite(o), o, np.nan)

    @property
    def cold_fraction(self) -> float:
        """Share of frames that ran the full search."""
        return float(np.mean(self.mode == "cold"))

    def __repr__(self) -> str:
        return (
            f"Track({'×'.join(map(str, self.delivered.shape))} frames, delivered"
            f" {100 * self.delivered_fraction:.1f} %, median overhead"
            f" {100 * np.nanmedian(self.overhead):.2f} %, RMSE"
            f" {np.sqrt(np.mean(self.position_error**2)):.3g} m, cold {100 * self.cold_fraction:.1f} %)"
        )

    def to_frame(self) -> Any:
        """The per-frame arrays as a pandas DataFrame (one row per UE and frame).

        pandas is an optional dependency (``pip install pandas``).

        Returns
        -------
        pandas.DataFrame
            U · F rows, columns ``ue, frame, position_error, fix_error, nees, sigma, peb,
            delivered, energy, energy_oracle, margin, locate_seconds, mode, status`` (units as
            in the Attributes).

        Raises
        ------
        ImportError
            pandas is not installed (the message says how to install it).
        """
        pd = import_pandas("Track.to_frame")
        shape = self.delivered.shape
        ue, frame = (np.zeros(shape[0], int), np.arange(shape[0])) if len(shape) == 1 else (
            np.repeat(np.arange(shape[0]), shape[1]), np.tile(np.arange(shape[1]), shape[0]))  # fmt: skip
        cols = {"ue": ue, "frame": frame}
        for k in ("position_error", "fix_error", "nees", "sigma", "peb", "delivered", "energy",
                  "energy_oracle", "margin", "locate_seconds", "mode", "status"):  # fmt: skip
            cols[k] = getattr(self, k).reshape(-1)
        return pd.DataFrame(cols)


def _checked_trajectories(scenario: Scenario | None, trajectory: Any, arg: str = "trajectory"
                          ) -> list[Trajectory]:  # fmt: skip
    """``trajectory`` (one Trajectory or a list or tuple of them) as a list, checked: of
    ``scenario`` (None: of the first trajectory's), of equal lengths; errors name the argument
    ``arg``."""
    many = not isinstance(trajectory, Trajectory)
    if many and not isinstance(trajectory, list | tuple):
        raise InvalidTypeError(
            f"{arg}: expected an irslc.Trajectory or a list of them, got"
            f" {type(trajectory).__name__}"
        )
    trajs = list(trajectory) if many else [trajectory]
    if not trajs:
        raise InvalidInputError(f"{arg}: expected a Trajectory or a non-empty list of them")
    for i, t in enumerate(trajs):
        name = f"{arg}[{i}]" if many else arg
        require(name, t, Trajectory, "an irslc.Trajectory")
        if scenario is None:
            scenario = t.scenario
        if t.scenario != scenario:
            diff = sorted(k for k, v in scenario.as_dict().items() if t.scenario.as_dict()[k] != v)
            raise InvalidInputError(f"{name}: drawn in another scenario (fields differ: {diff})")
    if len({len(t) for t in trajs}) != 1:
        raise InvalidInputError(f"{arg}: every trajectory must have the same number of frames")
    return trajs


def check_confidence(name: str, value: Any) -> float:
    """Check a planning confidence, a real number in (0, :data:`MAX_CONFIDENCE`].

    The planner draws at least c / (1 − c) posterior samples a frame (docs/model.md §10.4), a
    million at the bound.

    Parameters
    ----------
    name : str
        The argument's name, which the error message starts with.
    value : float
        The confidence c.

    Returns
    -------
    float
        c as a Python float.

    Raises
    ------
    irslc.InvalidInputError
        c is not a real number, not in (0, 1), or above :data:`MAX_CONFIDENCE`.
    """
    c = check_scalar(name, value)
    if not 0.0 < c < 1.0:
        raise InvalidInputError(f"{name}: must be in (0, 1), got {c}")
    if c > MAX_CONFIDENCE:
        raise InvalidInputError(
            f"{name}: must be at most 1 - 1e-6 (the planner draws c / (1 - c) posterior"
            f" samples per frame), got {c!r}"
        )
    return c


def tracker_settings() -> dict[str, Any]:
    """Return the module's settings of the tracker and the planner, by name.

    The upper-case constants of :mod:`irslc.tracking` that are numbers, booleans or None
    (:data:`MAX_CONFIDENCE`, a bound rather than a setting, left out): what a track study
    records in its fingerprint and applies in its chunks (docs/model.md §9, *track studies*).

    Returns
    -------
    dict
        {name: value}, sorted by name.
    """
    return {k: v.item() if isinstance(v, np.generic) else v  # numpy numbers as Python's
            for k, v in sorted(globals().items())
            if k.isupper() and not k.startswith("_") and k != "MAX_CONFIDENCE"
            and (v is None or isinstance(v, (bool, int, float, np.bool_, np.number)))}  # fmt: skip


def unknown_settings(settings: dict[str, Any]) -> list[str]:
    """Return the names in ``settings`` that are not settings of :func:`tracker_settings`.

    Parameters
    ----------
    settings : dict of str to object
        {name: value}.

    Returns
    -------
    list of str
        The unknown names, sorted (empty when all are settings).
    """
    return sorted(set(settings) - set(tracker_settings()))


#: Held while :func:`applied_settings` has changed the module's settings.
_SETTINGS_LOCK = threading.RLock()


@contextlib.contextmanager
def applied_settings(settings: dict[str, Any]) -> Iterator[None]:
    """Run a block with the module's settings of :func:`tracker_settings` set to ``settings``.

    The previous values come back afterwards, also after an exception. The settings are module
    globals, so the block holds a lock: two blocks in threads of one process (a Dask worker
    with several threads) run one after the other instead of seeing each other's settings.

    Parameters
    ----------
    settings : dict of str to object
        {name: value} for some or all of the names of :func:`tracker_settings`.

    Yields
    ------
    None

    Raises
    ------
    irslc.InvalidInputError
        A name that is not one of the settings.
    """
    unknown = unknown_settings(settings)
    if unknown:
        raise InvalidInputError(f"settings: not settings of irslc.tracking: {unknown}")
    with _SETTINGS_LOCK:
        old = tracker_settings()
        here = globals()
        try:
            here.update(settings)
            yield
        finally:
            here.update(old)


def track(
    scenario: Scenario,
    trajectory: Trajectory | list[Trajectory],
    rng: RngLike = None,
    *,
    confidence: float | None = 0.95,
    margin: float | None = None,
    warm: bool = True,
    warm_sigma: float = 1.0,
    max_coast: int = 5,
    gate: float = 0.999,
    switch: bool = True,
    n_samples: int = 128,
    baselines: Sequence[float] = (),
    extra_confidences: Sequence[float] = (),
    progress: bool = False,
    workers: int = 1,
) -> Track:
    """Run the closed loop along one trajectory, or U of them (docs/model.md §10).

    Per frame: predict → steer the sensing beam at the predicted direction → simulate the echo
    on the true scene → locate (a warm fit from the prediction when its position σ is below
    ``warm_sigma`` m, validated by its residual; else the full search with the prediction as a
    prior) → EKF update with the χ² gate → plan Algorithm 4 on the posterior → deliver on the
    true gains. The first frame (and a re-initialisation after ``max_coast`` frames without an
    accepted fix) is acquired cold, with the beam at the scenario's acquisition direction (the
    true angle + ``beam_offset_deg``: the initial-access beam sweep).

    Parameters
    ----------
    scenario : Scenario
        The cell the trajectories were drawn in.
    trajectory : Trajectory or list of Trajectory
        From :func:`irslc.draw_trajectory`; U trajectories of equal length give (U, F) arrays.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the echoes' symbols and noise and the planner's posterior samples (one child
        stream per UE, so the result does not depend on how the UEs are processed).
    confidence : float in (0, 1) or None, default 0.95
        Plan so that both targets hold with this probability under the posterior (§10.4).
    margin : float in [0, 10], optional
        Instead: raise both targets by this fixed fraction (the naive baseline); needs
        ``confidence=None``.
    warm : bool, default True
        Use warm-started fits (False: the full search every frame).
    warm_sigma : float ≥ 0, m, default 1.0
        Largest predicted position σ for a warm fit.
    max_coast : int ≥ 1, default 5
        Frames without an accepted fix before the track is re-initialised cold.
    gate : {0.99, 0.999, 0.9999}, default 0.999
        χ²₃ probability of the innovation gate.
    switch : bool, default True
        Keep a gated fix as a second hypothesis (a tracker started from it), report the equal
        mixture of the two while they disagree, and switch to it when the next fix is gated by
        the track and accepted by it (status "switched"; §10.2). False: a gated fix is dropped
        and the track coasts.
    n_samples : int ≥ 1, default 128
        Posterior samples of the planner.
    baselines : sequence of float in [0, 10], default ()
        Fixed margins also planned on every frame's posterior mean, for comparison (they do not
        change the loop).
    extra_confidences : sequence of float in (0, 1), default ()
        Further confidences planned on the same posteriors, for comparison.
    progress : bool, default False
        A tqdm bar over the UEs.
    workers : int in [1, 1024], default 1
        Processes to run the UEs on (1: this one). The UEs are independent and each has its
        own streams, so the result is bit-identical for any ``workers``.

    Returns
    -------
    Track
        Per-frame errors, NEES, delivery and energy: (F,) arrays for one trajectory, (U, F)
        for U.

    Raises
    ------
    InvalidInputError
        A trajectory drawn in another scenario, an empty list or trajectories of different
        lengths, ``confidence`` outside (0, 1), ``margin`` together with a confidence, a
        ``gate`` not in the table, or any other argument out of range.
    InvalidTypeError
        ``scenario``, ``trajectory``, ``rng`` or another argument of the wrong type.
    """
    s = require("scenario", scenario, Scenario, "an irslc.Scenario")
    trajs = _checked_trajectories(s, trajectory)
    if confidence is not None:
        confidence = check_confidence("confidence", confidence)
    if margin is not None:
        margin = check_scalar("margin", margin, low=0.0, high=10.0)
        if confidence is not None:
            raise InvalidInputError("margin: give confidence=None with a margin (the baseline)")
    warm = check_bool("warm", warm)
    switch = check_bool("switch", switch)
    warm_sigma = check_scalar("warm_sigma", warm_sigma, low=0.0)
    max_coast = check_int("max_coast", max_coast, low=1, high=10**6)
    n_samples = check_int("n_samples", n_samples, low=1, high=10**6)
    if isinstance(gate, bool) or gate not in _CHI2_3:
        raise InvalidInputError(f"gate: must be one of {sorted(_CHI2_3)}, got {gate!r}")
    base_m = np.array(
        [check_scalar(f"baselines[{i}]", b, low=0.0, high=10.0)
         for i, b in enumerate(check_list("baselines", baselines, "margins"))],
        dtype=float,
    )  # fmt: skip
    extra_c = np.array(
        [check_confidence(f"extra_confidences[{i}]", c)
         for i, c in enumerate(check_list("extra_confidences", extra_confidences, "confidences"))],
        dtype=float,
    )  # fmt: skip
    progress = check_bool("progress", progress)
    workers = check_int("workers", workers, low=1, high=1024)
    rng = as_rng(rng)
    # per UE two streams: sensing (symbols, noise) and planning (posterior samples), so that
    # the tracking is the same whatever the planner, and whatever runs the UEs
    streams = [child.spawn(2 + extra_c.size) for child in rng.spawn(len(trajs))]
    cfg = dict(margin=margin, confidence=confidence, warm=warm, warm_sigma=warm_sigma,
               max_coast=max_coast, gate=gate, n_samples=n_samples, base_m=base_m,
               extra_c=extra_c, switch=switch)  # fmt: skip
    jobs = list(zip(trajs, streams, strict=True))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc="track UEs", unit="UE")
    if workers == 1 or len(jobs) == 1:
        per_ue = []
        for t, st in jobs:
            per_ue.append(_track_ue(s, t, st, cfg))
            if bar is not None:
                bar.update()
    else:
        per_ue = _track_parallel(s, jobs, cfg, workers, bar)
    if bar is not None:
        bar.close()
    keys = per_ue[0].keys()
    stacked = {k: np.stack([d[k] for d in per_ue]) for k in keys}
    out = {k: stacked[k] for k in _TRACK_SCALARS}
    delivered, mode, status = stacked["delivered"], stacked["mode"], stacked["status"]
    est, fixes, covs = stacked["estimates"], stacked["fixes"], stacked["covariances"]
    b_del, b_en = stacked["b_del"], stacked["b_en"]
    x_del, x_en, x_m = stacked["x_del"], stacked["x_en"], stacked["x_m"]
    one = isinstance(trajectory, Trajectory)

    def sq(a: Any) -> Any:
        return a[0] if one else a

    return Track(
        **{k: sq(v) for k, v in out.items()}, delivered=sq(delivered), mode=sq(mode),
        status=sq(status), estimates=sq(est), fixes=sq(fixes), covariances=sq(covs),
        truth=sq(np.array([t.positions for t in trajs])), confidence=confidence,
        fixed_margin=margin, baseline_margins=base_m, baseline_delivered=sq(b_del),
        baseline_energy=sq(b_en), extra_confidences=extra_c, extra_delivered=sq(x_del),
        extra_energy=sq(x_en), extra_margin=sq(x_m),
    )  # fmt: skip


_TRACK_SCALARS = ("position_error", "fix_error", "fix_nees", "nees", "sigma", "peb", "energy",
                  "energy_oracle", "margin", "locate_seconds")  # fmt: skip


def _track_parallel(
    s: Scenario, jobs: list[Any], cfg: dict[str, Any], workers: int, bar: Any
) -> list[dict[str, Any]]:
    """The UEs of :func:`track` on a pool of ``workers`` processes (spawned, each with
    ``cores // workers`` rayon threads and the caller's :func:`tracker_settings`, not the
    module's defaults); every UE carries its own streams, so the result is the one of a single
    process, bit for bit."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    threads = max(1, (os.cpu_count() or 1) // workers)
    out: list[dict[str, Any] | None] = [None] * len(jobs)
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)),
                             mp_context=mp.get_context("spawn"), initializer=_worker_init,
                             initargs=(threads, tracker_settings())) as pool:  # fmt: skip
        futures = {pool.submit(_track_ue, s, t, st, cfg): i for i, (t, st) in enumerate(jobs)}
        from concurrent.futures import as_completed

        for fut in as_completed(futures):
            out[futures[fut]] = fut.result()
            if bar is not None:
                bar.update()
    return out  # type: ignore[return-value]


def _worker_init(threads: int, settings: dict[str, Any]) -> None:
    """A worker process of :func:`_track_parallel`: its rayon threads and the caller's settings
    (the process is its own, so they stay for its life)."""
    import os

    os.environ["RAYON_NUM_THREADS"] = str(threads)
    globals().update(settings)


def region_second_moment(scenario: Scenario, point: np.ndarray) -> np.ndarray:
    """E[(q − point)(q − point)ᵀ] (m²) for q uniform over the UE region (docs/model.md §10.5).

    The region is that of :func:`irslc.draw_trajectory`: ranges [d_min, R] from Q_BS, angles
    [max(θ_min, −90°), θ_max] from the array axis. A midpoint rule over 256 × 256 polar cells
    with the area element d dd dθ: the honest spread of a UE about ``point`` when nothing but
    the cell is known (a frame with no track and no usable fix).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    point : (2,) array_like of float, m
        Where the second moment is taken.

    Returns
    -------
    numpy.ndarray
        The (2, 2) second moment, symmetric positive definite, m².

    Raises
    ------
    InvalidInputError
        ``point`` not a finite (2,) array.
    InvalidTypeError
        ``scenario`` not a Scenario, or ``point`` not real numbers.
    """
    s = require("scenario", scenario, Scenario, "an irslc.Scenario")
    pt = finite_array("point", point, np.float64, (2,))
    q0x, q0y, exx, exy, eyx, eyy, d_lo, d_hi, a_lo, a_hi = _region_of(s)
    n = 256
    d = d_lo + (np.arange(n) + 0.5) * (d_hi - d_lo) / n
    a = a_lo + (np.arange(n) + 0.5) * (a_hi - a_lo) / n
    dd, aa = np.meshgrid(d, a, indexing="ij")
    x = q0x + dd * (np.cos(aa) * exx + np.sin(aa) * eyx) - float(pt[0])
    y = q0y + dd * (np.cos(aa) * exy + np.sin(aa) * eyy) - float(pt[1])
    w = dd / dd.sum()
    out = np.array([[np.sum(w * x * x), np.sum(w * x * y)], [np.sum(w * x * y), np.sum(w * y * y)]])
    return out


def _mixture(m1: np.ndarray, p1: np.ndarray, m2: np.ndarray, p2: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Mean and covariance of the equal mixture of N(m1, p1) and N(m2, p2) (docs/model.md
    §10.2): ((m1 + m2) / 2, (p1 + p2) / 2 + d dᵀ / 4 with d = m1 − m2)."""
    d = m1 - m2
    cov = 0.5 * (p1 + p2) + 0.25 * np.outer(d, d)
    return 0.5 * (m1 + m2), _symmetric(cov)


def _track_ue(
    s: Scenario, traj: Trajectory, ue_streams: list[Any], cfg: dict[str, Any]
) -> dict[str, Any]:
    """One UE's closed loop over its frames (docs/model.md §10.5): per-frame arrays."""
    from irslc.bound import crlb

    margin, confidence, warm = cfg["margin"], cfg["confidence"], cfg["warm"]
    warm_sigma, max_coast, gate = cfg["warm_sigma"], cfg["max_coast"], cfg["gate"]
    switch = cfg["switch"]
    n_samples, base_m, extra_c = cfg["n_samples"], cfg["base_m"], cfg["extra_c"]
    r, r_plan, *plan_streams = ue_streams
    vcap = speed_cap(s)
    cold_s = s.replace(speed_min_mps=-vcap, speed_max_mps=vcap)
    n_fr = len(traj)
    out = {k: np.full(n_fr, np.nan) for k in _TRACK_SCALARS}
    delivered = np.zeros(n_fr, bool)
    mode = np.empty(n_fr, object)
    status = np.empty(n_fr, object)
    est = np.full((n_fr, 2), np.nan)
    fixes = np.full((n_fr, 2), np.nan)
    covs = np.full((n_fr, 2, 2), np.nan)
    b_del = np.zeros((n_fr, base_m.size), bool)
    b_en = np.full((n_fr, base_m.size), np.nan)
    x_del = np.zeros((n_fr, extra_c.size), bool)
    x_en = np.full((n_fr, extra_c.size), np.nan)
    x_m = np.full((n_fr, extra_c.size), np.nan)
    tr: Tracker | None = None
    alt: Tracker | None = None  # the second hypothesis after a gated fix (§10.2)
    mixed = False  # whether the posterior reported is the mixture of the two
    confirmed = 0  # accepted fixes since the track started
    last_fix: Location | None = None
    for f in range(n_fr):
        trial = traj.trials[f]
        st = "init" if f == 0 else "reinit"
        lost: Tracker | None = None
        if tr is not None:
            tr.predict()
            if alt is not None:
                alt.predict()
            z_pred, s_pred = tr.prior()
            echo = simulate_echo(s, trial, r, prior_direction=tr.direction)
            lf = last_fix
            sig = math.sqrt(max(np.linalg.eigvalsh(s_pred[:2, :2]).max(), 0.0))
            if warm and lf is not None and sig <= warm_sigma:
                lengths = idr_lengths_at(s, lf.position, lf.idr_angles, lf.idr_lengths,
                                         z_pred[:2])  # fmt: skip
                p0 = np.concatenate([z_pred, lf.idr_angles, lengths])
                fix = locate_warm(echo, s, p0, prior=z_pred, cold_scenario=cold_s)
            else:
                t0 = time.perf_counter()
                loc = locate(cold_s, echo, prior=z_pred)
                fix = Fix(loc, "cold", time.perf_counter() - t0)
            loc = fix.location
            rcov = (measurement_covariance(s, echo, loc, tr if PREDICTION_CRLB else None)
                    if loc.converged else None)  # fmt: skip
            z = np.array([*loc.position, loc.speed]) if rcov is not None else None
            upd = tr.update(z, rcov)
            st = upd.status
            if upd.accepted:
                last_fix, alt = loc, None
                confirmed += 1
            elif st == "gated" and switch:
                # the fix and the track disagree: keep the fix as a second hypothesis, and
                # switch to it when the next fix agrees with it and not with the track (§10.2)
                if alt is not None and alt.update(z, rcov).accepted:
                    tr, alt, last_fix, st = alt, None, loc, "switched"
                    confirmed = 1
                else:
                    alt = Tracker.from_location(s, loc, rcov, gate=gate)  # type: ignore[arg-type]
                    # reported as a mixture only when the track can be the wrong one: not yet
                    # confirmed, or the fix within reach of a maneuver since the last fix
                    sig_fix = math.sqrt(max(np.linalg.eigvalsh(rcov[:2, :2]).max(), 0.0))  # type: ignore[index]
                    reach = 2 * vcap * s.frame_interval_s * tr.coasting + 3 * (sig + sig_fix)
                    mixed = (confirmed < CONFIRM_FIXES
                             or float(np.linalg.norm(loc.position - z_pred[:2])) <= reach)  # fmt: skip
            if tr.coasting >= max_coast:
                # lost: re-initialise on the next frame (what this frame reports: below, §10.5)
                lost, tr, alt = tr, None, None
                last_fix = None
        else:
            echo = simulate_echo(s, trial, r)  # acquisition beam (initial access)
            t0 = time.perf_counter()
            loc = locate(cold_s, echo)
            fix = Fix(loc, "cold", time.perf_counter() - t0)
            rcov = measurement_covariance(s, echo, loc) if loc.converged else None
            if rcov is not None:
                tr = Tracker.from_location(s, loc, rcov, gate=gate)
                last_fix, confirmed = loc, 0
            else:
                st = "no-fix"
        out["locate_seconds"][f] = fix.seconds
        mode[f], status[f] = fix.mode, st
        fixes[f] = loc.position
        dfix = loc.position - trial.ue_position
        out["fix_error"][f] = np.linalg.norm(dfix)
        if rcov is not None:
            out["fix_nees"][f] = float(dfix @ np.linalg.solve(rcov[:2, :2], dfix))
        out["peb"][f] = crlb(s, trial, echo).peb
        hyp: tuple[float, np.ndarray, np.ndarray] | None = None
        if tr is not None and alt is not None and mixed:  # undecided: the equal mixture (§10.2)
            mean, cov = _mixture(tr.state[:2], tr.position_covariance, alt.state[:2],
                                 alt.position_covariance)  # fmt: skip
        elif tr is not None:
            mean, cov = tr.state[:2].copy(), tr.position_covariance.copy()
            hyp = tr.outlier  # set by this frame's accepted fix, if any (§10.4)
        elif lost is not None and rcov is None:  # lost without a usable fix: the prediction
            mean, cov = lost.state[:2].copy(), lost.position_covariance.copy()
        else:  # lost on a gated fix: that fix, which the track could not follow; no track and
            # no usable fix: the search's best point, with the spread the cell allows (§10.5)
            mean = loc.position.copy()
            cov = rcov[:2, :2] if rcov is not None else region_second_moment(s, mean)
        e = mean - trial.ue_position
        est[f], covs[f] = mean, cov
        out["position_error"][f] = np.linalg.norm(e)
        out["nees"][f] = float(e @ np.linalg.solve(cov, e))
        out["sigma"][f] = math.sqrt(np.trace(cov))
        pair = _planned_and_actual(s, trial, mean)
        plan = plan_robust(s, trial, mean, cov, confidence=confidence, margin=margin,
                           n_samples=n_samples, rng=r_plan, outlier=hyp, _gains=pair)  # fmt: skip
        out["energy"][f], out["margin"][f] = plan.energy, plan.margin
        delivered[f] = plan.delivered
        for j, bm in enumerate(base_m):
            bp = plan_robust(s, trial, mean, None, confidence=None, margin=float(bm),
                             _gains=pair)  # fmt: skip
            b_del[f, j], b_en[f, j] = bp.delivered, bp.energy
        for j, xc in enumerate(extra_c):
            # the same posterior draws as the main plan: a stream per (UE, frame, planner)
            xp = plan_robust(s, trial, mean, cov, confidence=float(xc), n_samples=n_samples,
                             rng=plan_streams[j], outlier=hyp, _gains=pair)  # fmt: skip
            x_del[f, j], x_en[f, j], x_m[f, j] = xp.delivered, xp.energy, xp.margin
        oracle = _oracle(s, trial)
        out["energy_oracle"][f] = oracle.total if oracle.feasible else math.inf
    return dict(out, delivered=delivered, mode=mode.astype(str), status=status.astype(str),
                estimates=est, fixes=fixes, covariances=covs, b_del=b_del, b_en=b_en,
                x_del=x_del, x_en=x_en, x_m=x_m)  # fmt: skip
