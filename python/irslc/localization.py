"""Location sensing: Algorithm 1 (``"proposed"``) and the MUSIC / TLS-ESPRIT baselines.

All estimators take the same frames (``y`` (N_c, M, N_R), ``x`` (N_c, M, N_T)) and return a
:class:`Location`; the numerics run in Rust, batches in parallel with the GIL released.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from irslc import _core
from irslc._util import (
    InvalidInputError,
    InvalidTypeError,
    _is_complex,
    as_rng,
    brief_repr,
    check_bool,
    check_choice,
    check_int,
    check_scalar,
    finite_array,
    from_core,
    import_pandas,
    require,
)
from irslc.echo import Echo
from irslc.geometry import aoa_of, array_depth
from irslc.scenario import Scenario

METHODS: tuple[str, ...] = _core.METHODS  # the one registry: rust/locate/batch.rs `Method`


@dataclass(frozen=True, eq=False)
class Location:
    """The estimate of one frame.

    Attributes:
        position: (2,) Q̂_UE in the world frame (m).
        speed: v̂_UE (m/s).
        aoa: θ̂_0 of eq. (37) (rad from the array axis).
        gains: (K+1,) equivalent channel ĥ (complex).
        idr_angles: (K,) θ̂_k of the IDR paths (rad); empty for the baselines' unused paths.
        idr_lengths: (K,) ĉτ_k of the IDR paths (m).
        iterations: iterations of the fit (0 for the baselines).
        converged: whether the fit met a convergence criterion.
        reason: why it stopped.
        cost: final ‖y − F(p̂) ĥ‖².
        method: the estimator.
        mode: "cold" (the full search of docs/model.md §4) or "warm" (one fit from
            ``locate(warm_start=...)``, validated by its residual, docs/model.md §10.3).
    """

    position: np.ndarray
    speed: float
    aoa: float
    gains: np.ndarray
    idr_angles: np.ndarray
    idr_lengths: np.ndarray
    iterations: int
    converged: bool
    reason: str
    cost: float
    method: str
    mode: str = "cold"

    def __repr__(self) -> str:
        return brief_repr(self, "method", "converged", "speed", "aoa", "iterations", "reason",
                          position=tuple(float(v) for v in self.position))  # fmt: skip


@dataclass(frozen=True, eq=False)
class LocationBatch:
    """Estimates of T frames; arrays with a leading trial axis (see :class:`Location`)."""

    position: np.ndarray
    speed: np.ndarray
    aoa: np.ndarray
    gains: np.ndarray
    idr_angles: np.ndarray
    idr_lengths: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    reason: list[str]
    cost: np.ndarray
    method: str

    def __len__(self) -> int:
        return int(self.position.shape[0])

    def __repr__(self) -> str:
        return brief_repr(
            self, "method", "position", converged=int(np.count_nonzero(self.converged))
        )

    def to_frame(self) -> Any:
        """One row per frame as a pandas DataFrame (pandas is an optional dependency):
        ``x, y, speed, aoa, iterations, converged, reason, cost, method``."""
        pd = import_pandas("LocationBatch.to_frame")
        return pd.DataFrame({
            "x": self.position[:, 0], "y": self.position[:, 1], "speed": self.speed,
            "aoa": self.aoa, "iterations": self.iterations, "converged": self.converged,
            "reason": list(self.reason), "cost": self.cost, "method": self.method,
        })  # fmt: skip

    def __getitem__(self, i: int) -> Location:
        return Location(
            self.position[i], float(self.speed[i]), float(self.aoa[i]), self.gains[i],
            self.idr_angles[i], self.idr_lengths[i], int(self.iterations[i]),
            bool(self.converged[i]), self.reason[i], float(self.cost[i]), self.method,
        )  # fmt: skip


def region(scenario: Scenario) -> tuple[float, float, float, float]:
    """The scene's UE region (docs/model.md §2) that Algorithm 1 is confined to (docs/model.md §4):
    (d_min, d_max, angle_min, angle_max) = the ranges [d_min, R] and the angle sector, in m and
    rad (the sector clipped to [1°, 179°]: endfire has no resolution)."""
    s = scenario
    return (
        s.min_distance_m,
        s.cell_radius_m,
        float(np.radians(max(s.angle_min_deg, 1.0))),
        float(np.radians(min(s.angle_max_deg, 179.0))),
    )


def max_excess_length(scenario: Scenario) -> float:
    """Longest IDR excess path length L_k − 2‖Q_UE − Q_BS‖ admitted: 2R (buildings in the cell)
    plus 10 m (docs/model.md §4 step 2)."""
    return 2.0 * scenario.cell_radius_m + 10.0


def init_params(scenario: Scenario) -> _core.InitParams:
    """The automatic initialiser's search region, the scene's UE region (:func:`region`); the
    fit is confined to the same region (docs/model.md §4)."""
    s = scenario
    d_min, d_max, a_min, a_max = region(s)
    return _core.InitParams(
        d_min=d_min,
        d_max=d_max,
        angle_min=a_min,
        angle_max=a_max,
        v_min=s.speed_min_mps,
        v_max=s.speed_max_mps,
        extra_length=max_excess_length(s),
    )


def scenario_first(fn: str, scenario: Any, other: Any, other_name: str) -> tuple[Scenario, Any]:
    """(scenario, other) for ``fn(scenario, other, ...)``; the order of earlier releases,
    ``fn(other, scenario, ...)``, is recognised by type, still works and warns (deprecated,
    issue 13 item 5)."""
    if not isinstance(scenario, Scenario) and isinstance(other, Scenario):
        warnings.warn(
            f"{fn}({other_name}, scenario) is deprecated: pass the scenario first,"
            f" {fn}(scenario, {other_name})",
            DeprecationWarning,
            stacklevel=3,
        )
        scenario, other = other, scenario
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    return scenario, other


def _complex(name: str, a: Any) -> None:
    """A received echo or transmit block is complex baseband: refuse a real-valued one, which
    would be an amplitude or a mistaken ``.real`` (issue 13 item 5)."""
    if a is not None and not isinstance(a, str) and not _is_complex(a):
        try:
            real = np.asarray(a).dtype.kind in "biuf"
        except (TypeError, ValueError):
            return  # not an array at all: the conversion names it
        if real:
            raise InvalidTypeError(
                f"{name}: expected complex values (complex baseband samples), got a real"
                f" {np.asarray(a).dtype.name} array"
            )


def _frames(scenario: Scenario, y: Any, x: Any, lead: int | None) -> tuple[np.ndarray, np.ndarray]:
    s = scenario
    _complex("y", y)
    _complex("x", x)
    pre = () if lead is None else (lead,)
    y = finite_array("y", y, np.complex128, pre + (s.n_sense_subcarriers, s.n_symbols, s.n_rx))
    x = finite_array("x", x, np.complex128, pre + (s.n_sense_subcarriers, s.n_symbols, s.n_tx))
    return y, x


def _check_prior(scenario: Scenario, prior: Any, name: str = "prior") -> np.ndarray:
    pr = finite_array(name, prior, np.float64)
    if pr.shape[-1:] != (3,):
        raise InvalidInputError(
            f"{name}: expected (x_UE, y_UE, v_UE) with last axis 3, got shape {pr.shape}"
        )
    if np.any(array_depth(scenario, pr[..., :2]) <= 0):
        raise InvalidInputError(
            f"{name}: the prior position must lie in front of the array (half-plane (Q − Q_BS)·e_y > 0)"
        )
    return pr.reshape(-1, 3)


def _method(method: str) -> str:
    return check_choice("method", method, METHODS)


def _smoothing(smoothing: Any, method: str, n_paths: int) -> bool | None:
    if smoothing is None:
        return None
    check_bool("smoothing", smoothing)
    if method == "proposed":
        raise InvalidInputError(
            "smoothing: applies to method='music' or 'esprit' only (Algorithm 1 fits the paths)"
        )
    if not smoothing and n_paths > 2:
        raise InvalidInputError(
            f"smoothing: False (the whole array, forward–backward averaged) separates at most 2"
            f" coherent paths; the scenario has K + 1 = {n_paths}"
        )
    return bool(smoothing)


def locate_batch(
    scenario: Scenario,
    echoes: Echo | tuple[np.ndarray, np.ndarray],
    *,
    method: str = "proposed",
    priors: np.ndarray | None = None,
    max_iter: int = 200,
    tol: float = 1e-12,
    smoothing: bool | None = None,
    noise_variance: float | None = None,
) -> LocationBatch:
    """Locate the UE in T frames (in parallel, in Rust).

    Args:
        scenario: the cell (frame configuration, K, search region).
        echoes: a batched :class:`Echo`, or a tuple ``(y, x)`` with y (T, N_c, M, N_R) and
            x (T, N_c, M, N_T) complex (a real-valued array is refused).
        method: "proposed" (Algorithm 1), "music" or "esprit" (the Fig. 3 baselines).
        priors: (T, 3) prior (x_UE, y_UE, v_UE) per frame (m, m, m/s), tried as a first start
            before the automatic initialiser's starts (the least cost wins), or None. The
            baselines ignore priors.
        max_iter: N_ite, most damped Gauss–Newton attempts of the final fit.
        tol: relative cost change at which a fit stops.
        smoothing: the baselines' 2-D spatial smoothing (docs/model.md §4, Baselines): None
            (default) is automatic — MUSIC smooths only when there is more than one path
            (K ≥ 1), TLS-ESPRIT always; True always; False never (the whole array; at most 2
            paths). Only for "music" and "esprit".
        noise_variance: per-sample noise variance σ² (W) of the detection test
            (docs/model.md §4, *Honest output*): a frame whose fitted model explains no more
            than the GLRT threshold × σ² is returned with ``converged = False`` ("no target
            detected"). None (default): the Echo's ``noise_variance``, or for a tuple (y, x)
            the scenario's ``sense_noise_variance_w``.

    The order of earlier releases, ``locate_batch(echoes, scenario)``, still works with a
    DeprecationWarning.
    """
    scenario, echoes = scenario_first("locate_batch", scenario, echoes, "echoes")
    _method(method)
    for field in ("n_sense_subcarriers", "n_rx") if method != "proposed" else ():
        if getattr(scenario, field) < 2:
            raise InvalidInputError(
                f"method: {method!r} needs Scenario.{field} >= 2 (its sub-arrays), got"
                f" {getattr(scenario, field)}"
            )
    if method == "proposed" and not (
        scenario.angle_max_deg > 1.0 and scenario.angle_min_deg < 179.0
    ):
        raise InvalidInputError(
            f"scenario: Algorithm 1 searches the sector clipped to [1°, 179°] (see region());"
            f" Scenario.angle_min_deg .. angle_max_deg = {scenario.angle_min_deg} .."
            f" {scenario.angle_max_deg} lies outside it"
        )
    smooth = _smoothing(smoothing, method, scenario.n_scatterers + 1)
    if isinstance(echoes, Echo):
        if not echoes.batched:
            raise InvalidInputError("echoes: one unbatched Echo; use locate, or simulate_echoes")
        y, x = echoes.y, echoes.x
        var = echoes.noise_variance if noise_variance is None else noise_variance
    else:
        var = scenario.sense_noise_variance_w if noise_variance is None else noise_variance
        try:
            y, x = echoes
        except (TypeError, ValueError):
            raise InvalidTypeError(
                f"echoes: expected a batched irslc.Echo or a tuple (y, x),"
                f" got {type(echoes).__name__}"
            ) from None
    _complex("y", y)
    y = finite_array("y", y, np.complex128, finite=False)  # the shape and values: _frames
    t = y.shape[0] if y.ndim == 4 else -1
    if t < 0:
        raise InvalidInputError(f"y: expected shape (T, N_c, M, N_R), got {y.shape}")
    y, x = _frames(scenario, y, x, t)
    max_iter = check_int("max_iter", max_iter, low=1)
    tol = check_scalar("tol", tol, low=0.0)
    var = check_scalar("noise_variance", var, low=0.0)
    pr = None if priors is None else _check_prior(scenario, priors, "priors")
    if pr is not None and pr.shape[0] != t:
        raise InvalidInputError(f"priors: expected {t} rows, got {pr.shape[0]}")
    init = init_params(scenario) if method == "proposed" else None
    out = _core.locate_batch(scenario.frame(), y, x, method, scenario.n_scatterers, init, pr,
                             int(max_iter), tol, smooth, var)  # fmt: skip
    # Algorithm 1 fits Q̂; θ̂_0 follows from it by eq. (37)
    aoa = aoa_of(scenario, out.position) if out.aoa is None else out.aoa
    return from_core(LocationBatch, out, aoa=aoa, method=method)


def locate(
    scenario: Scenario,
    echo: Echo | np.ndarray,
    *,
    x: np.ndarray | None = None,
    method: str = "proposed",
    prior: np.ndarray | None = None,
    max_iter: int = 200,
    tol: float = 1e-12,
    smoothing: bool | None = None,
    noise_variance: float | None = None,
    warm_start: np.ndarray | None = None,
) -> Location:
    """Locate the UE from one sensing frame.

    Algorithm 1 (``"proposed"``, docs/model.md §4 with D2): alternate ĥ = (FᴴF)⁻¹Fᴴy (eq. 26) and a
    damped Gauss–Newton step on p = (Q_UE, v_UE, θ_1..θ_K, cτ_1..cτ_K) (eqs. 28–36) until the
    relative cost change is below ``tol``; θ̂_0 by eq. (37).

    Args:
        scenario: the cell.
        echo: an :class:`Echo`, or the received y (N_c, M, N_R) complex (then give ``x``); a
            real-valued array is refused.
        x: the transmit vectors (N_c, M, N_T) when ``echo`` is an array.
        method: "proposed", "music" or "esprit".
        prior: (3,) prior (x_UE, y_UE, v_UE) (m, m, m/s), e.g. from a tracker, tried as a first
            start; the automatic initialiser's starts (coarse angle–range–speed search, then
            successive IDR extraction) are always tried too, and the least cost wins.
        max_iter: N_ite. tol: stopping tolerance.
        smoothing: the baselines' spatial smoothing, None (automatic: MUSIC only for K ≥ 1),
            True or False (see :func:`locate_batch`).
        noise_variance: σ² of the detection test; None: the Echo's, or the scenario's for an
            array (see :func:`locate_batch`).
        warm_start: (3 + 2K,) a predicted full state (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K),
            e.g. a tracker's prediction with the last fix's IDR paths ("proposed" only, an
            :class:`Echo` only): one fit from it and its DR ↔ IDR exchanges, accepted when its
            residual passes the noise-level test; otherwise the full search runs with
            ``prior`` (default: the warm start's (x, y, v)). ``mode`` says which ran
            (docs/model.md §10.3).

    Algorithm 1 is confined to the scene's UE region (:func:`region`): it never returns a UE
    outside the angle sector or the annulus [d_min, R].

    A fit that does not converge is returned with ``converged = False`` and its ``reason``;
    so is a frame without a detected target ("no target detected: ...") and an estimate whose
    position is not identifiable ("not identifiable: ...", docs/model.md §4, *Honest output*).

    The order of earlier releases, ``locate(echo, scenario)``, still works with a
    DeprecationWarning.
    """
    scenario, echo = scenario_first("locate", scenario, echo, "echo")
    if isinstance(echo, Echo):
        if echo.batched:
            raise InvalidInputError("echo: a batched Echo; use locate_batch")
        y, xx = echo.y, echo.x
        if noise_variance is None:
            noise_variance = echo.noise_variance
    else:
        if not isinstance(echo, np.ndarray | list | tuple):
            raise InvalidTypeError(
                f"echo: expected an irslc.Echo or the received y array, got {type(echo).__name__}"
            )
        if x is None:
            raise InvalidInputError("x: the transmit vectors are needed when echo is an array")
        y, xx = echo, x
    if warm_start is not None:
        return _locate_warm_start(echo, scenario, warm_start, prior, method)
    y, xx = _frames(scenario, y, xx, None)
    priors = None if prior is None else _check_prior(scenario, prior)
    batch = locate_batch(scenario, (y[None], xx[None]), method=method, priors=priors,
                         max_iter=max_iter, tol=tol, smoothing=smoothing,
                         noise_variance=noise_variance)  # fmt: skip
    return batch[0]


def _locate_warm_start(
    echo: Echo | np.ndarray,
    scenario: Scenario,
    warm_start: np.ndarray,
    prior: np.ndarray | None,
    method: str,
) -> Location:
    from irslc.tracking import locate_warm

    if method != "proposed":
        raise InvalidInputError(f"warm_start: only with method='proposed', got {method!r}")
    if not isinstance(echo, Echo):
        raise InvalidInputError("warm_start: needs an irslc.Echo (its noise level tests the fit)")
    k = scenario.n_scatterers
    p0 = finite_array("warm_start", warm_start, np.float64, (3 + 2 * k,))
    pr = p0[:3] if prior is None else _check_prior(scenario, prior)
    return locate_warm(echo, scenario, p0, prior=pr).location


def fit_state(
    scenario: Scenario,
    echo: Echo,
    p0: np.ndarray,
    *,
    constrained: bool = True,
    max_iter: int = 200,
    tol: float = 1e-12,
) -> Location:
    """Algorithm 1's fit (steps 1–3, no initialiser) from a full state
    p0 = (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K), e.g. the true state ``Trial.state_vector()``.

    With ``constrained`` (default) the fit is confined like :func:`locate` (the UE region of
    :func:`region`, IDR excess lengths ≤ :func:`max_excess_length`); else only the UE in front
    of the array and every IDR path no shorter than the DR are required. The order of earlier
    releases, ``fit_state(echo, scenario, p0)``, still works with a DeprecationWarning.
    """
    s, echo = scenario_first("fit_state", scenario, echo, "echo")
    require("echo", echo, Echo, "one (unbatched) irslc.Echo")
    if echo.batched:
        raise InvalidInputError("echo: expected one (unbatched) Echo, got a batch")
    y, x = _frames(s, echo.y, echo.x, None)
    k = s.n_scatterers
    p = finite_array("p0", p0, np.float64, (3 + 2 * k,))
    constrained = check_bool("constrained", constrained)
    max_iter = check_int("max_iter", max_iter, low=1)
    tol = check_scalar("tol", tol, low=0.0)
    extra = (region(s), max_excess_length(s)) if constrained else (None, None)
    return _location_of_fit(s, _core.fit_state(s.frame(), y, x, p, int(max_iter), tol, *extra))


def _location_of_fit(scenario: Scenario, fit: _core.Fit) -> Location:
    """The :class:`Location` of one Gauss–Newton fit of the core (θ̂_0 by eq. 37)."""
    aoa = float(aoa_of(scenario, fit.position))
    return from_core(Location, fit, aoa=aoa, method="proposed")


def draw_prior(
    scenario: Scenario,
    trial: Any,
    rng: np.random.Generator | int | None = None,
    *,
    sigma_position: float = 1.0,
    sigma_speed: float = 2.0,
) -> np.ndarray:
    """A tracker-like prior (x_UE, y_UE, v_UE): the truth plus Gaussian errors of std
    ``sigma_position`` (m, per axis) and ``sigma_speed`` (m/s), mirrored into the half-plane in
    front of the array when the draw falls behind it (a ULA cannot tell the two apart). Each σ
    is at most 1e6, so that the draw stays finite."""
    from irslc.trial import Trial

    require("scenario", scenario, Scenario, "an irslc.Scenario")
    require("trial", trial, Trial, "an irslc.Trial")
    rng = as_rng(rng)
    # at most 1e6 m and 1e6 m/s: far beyond any tracker, and the draw stays finite
    sp = check_scalar("sigma_position", sigma_position, low=0.0, high=1e6)
    sv = check_scalar("sigma_speed", sigma_speed, low=0.0, high=1e6)
    q = trial.ue_position + sp * rng.standard_normal(2)
    ey = np.array(scenario.normal)
    depth = array_depth(scenario, q)
    if depth <= 0:
        q = q - 2 * depth * ey + 1e-9 * ey
    return np.array([q[0], q[1], trial.ue_speed + sv * rng.standard_normal()])
