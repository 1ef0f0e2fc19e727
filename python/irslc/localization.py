"""Location sensing: Algorithm 1 (``"proposed"``) and the MUSIC / TLS-ESPRIT baselines.

All estimators take the same frames (``y`` (N_c, M, N_R), ``x`` (N_c, M, N_T)) and return a
:class:`Location`; the numerics run in Rust, batches in parallel with the GIL released.
"""

from __future__ import annotations

import dataclasses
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
    batch_slices,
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
    """The estimate of one frame (docs/model.md §4).

    Attributes
    ----------
    position : (2,) float64, m
        Q̂_UE in the world frame.
    speed : float, m/s
        v̂_UE, the radial speed.
    aoa : float, rad
        θ̂_0 of eq. (37), from the array axis.
    gains : (K+1,) complex128
        Equivalent channel ĥ of eq. (26), h_k = α_k e^{j2π f_d τ_k}; ĥ_0 is the DR.
    idr_angles : (K,) float64, rad
        θ̂_k of the IDR paths; empty for the baselines' unused paths.
    idr_lengths : (K,) float64, m
        ĉτ_k of the IDR paths (round-trip lengths).
    iterations : int
        Iterations of the fit (0 for the baselines).
    converged : bool
        The honest verdict: the fit converged, a target is detected and its position is
        identifiable (docs/model.md §4, *Honest output*).
    reason : str
        Why it stopped, or which check failed ("no target detected: …", "not identifiable: …").
    cost : float, W (the units of ‖y‖²)
        Final ‖y − F(p̂) ĥ‖² (NaN for the baselines, which minimise no cost).
    method : "proposed" | "music" | "esprit"
        The estimator.
    mode : "cold" | "warm", default "cold"
        ``"cold"``: the full search of docs/model.md §4; ``"warm"``: one fit from
        ``locate(warm_start=...)``, validated by its residual (docs/model.md §10.3).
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
    """Estimates of T frames: the fields of :class:`Location` with a leading trial axis.

    ``len(batch)`` is T and ``batch[i]`` is frame i as a :class:`Location`.

    Attributes
    ----------
    position : (T, 2) float64, m
        Q̂_UE of each frame in the world frame.
    speed : (T,) float64, m/s
        v̂_UE.
    aoa : (T,) float64, rad
        θ̂_0 of eq. (37).
    gains : (T, K+1) complex128
        Equivalent channels ĥ of eq. (26).
    idr_angles : (T, K) float64, rad
        θ̂_k of the IDR paths.
    idr_lengths : (T, K) float64, m
        ĉτ_k of the IDR paths.
    iterations : (T,) int64
        Iterations of each fit (0 for the baselines).
    converged : (T,) bool
        The honest verdict of each frame (see :class:`Location`).
    reason : list of T str
        Why each fit stopped, or which check failed.
    cost : (T,) float64, W
        Final ‖y − F(p̂) ĥ‖² (NaN for the baselines).
    method : "proposed" | "music" | "esprit"
        The estimator.
    """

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
        """One row per frame as a pandas DataFrame.

        pandas is an optional dependency (``pip install pandas``).

        Returns
        -------
        pandas.DataFrame
            T rows, columns ``x, y`` (m), ``speed`` (m/s), ``aoa`` (rad), ``iterations``,
            ``converged``, ``reason``, ``cost``, ``method``.

        Raises
        ------
        ImportError
            pandas is not installed (the message says how to install it).
        """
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
    """The scene's UE region (docs/model.md §2) that Algorithm 1 is confined to (docs/model.md §4).

    Parameters
    ----------
    scenario : Scenario
        Supplies the distance range [d_min, R] (``min_distance_m``, ``cell_radius_m``) and the
        angle sector (``angle_min_deg``, ``angle_max_deg``).

    Returns
    -------
    tuple of float
        (d_min, d_max, angle_min, angle_max): the range [d_min, R] in m and the angle sector in
        rad from e_x, the sector clipped to [1°, 179°] (endfire has no resolution).
    """
    s = scenario
    return (
        s.min_distance_m,
        s.cell_radius_m,
        float(np.radians(max(s.angle_min_deg, 1.0))),
        float(np.radians(min(s.angle_max_deg, 179.0))),
    )


def max_excess_length(scenario: Scenario) -> float:
    """The longest IDR excess path length L_k − 2‖Q_UE − Q_BS‖ admitted (docs/model.md §4 step 2).

    Parameters
    ----------
    scenario : Scenario
        Supplies the cell radius R (``cell_radius_m``).

    Returns
    -------
    float
        2R (buildings in the cell) plus 10 m, in m.
    """
    return 2.0 * scenario.cell_radius_m + 10.0


def init_params(scenario: Scenario) -> _core.InitParams:
    """The automatic initialiser's search region, the scene's UE region (:func:`region`).

    The fit is confined to the same region (docs/model.md §4).

    Parameters
    ----------
    scenario : Scenario
        Supplies the region (:func:`region`), the speed range [v_min, v_max] (m/s) and the
        excess-length cap (:func:`max_excess_length`).

    Returns
    -------
    irslc._core.InitParams
        The compiled core's initialiser parameters: ``d_min``, ``d_max`` (m), ``angle_min``,
        ``angle_max`` (rad), ``v_min``, ``v_max`` (m/s) and ``extra_length`` (m).
    """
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
    """Put the two leading arguments of ``fn`` in the order (scenario, other).

    The order of earlier releases, ``fn(other, scenario, ...)``, is recognised by type, still
    works and warns (deprecated, issue 13 item 5).

    Parameters
    ----------
    fn : str
        The public function's name, used in the warning.
    scenario : Scenario or object
        The first positional argument as passed: a Scenario, or `other` in the old order.
    other : object
        The second positional argument as passed: what ``fn`` acts on, or the Scenario in the
        old order.
    other_name : str
        The name of the `other` argument, used in the warning.

    Returns
    -------
    scenario : Scenario
        The scenario.
    other : object
        What ``fn`` acts on, unchecked.

    Raises
    ------
    irslc.InvalidTypeError
        When neither argument, in either order, is a Scenario.

    Warns
    -----
    DeprecationWarning
        When the arguments came in the old order, ``fn(other, scenario)``.
    """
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


def _concat(parts: list[LocationBatch]) -> LocationBatch:
    """Chunked batch results joined along the frame axis."""
    fields = {}
    for f in dataclasses.fields(LocationBatch):
        vals = [getattr(p, f.name) for p in parts]
        if f.name == "method":
            fields[f.name] = vals[0]
        elif isinstance(vals[0], list):
            fields[f.name] = [r for v in vals for r in v]
        else:
            fields[f.name] = np.concatenate(vals)
    return LocationBatch(**fields)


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
    progress: bool = False,
) -> LocationBatch:
    """Locate the UE in T frames (in parallel, in Rust, with the GIL released).

    Each frame is estimated as by :func:`locate` (docs/model.md §4); Ctrl-C stops the batch
    within one frame's time and raises KeyboardInterrupt (docs/model.md §7).

    Parameters
    ----------
    scenario : Scenario
        The cell (frame configuration, K, search region).
    echoes : Echo or tuple of (ndarray, ndarray)
        A batched :class:`Echo`, or a tuple ``(y, x)`` with y (T, N_c, M, N_R) and
        x (T, N_c, M, N_T) complex (a real-valued array is refused).
    method : "proposed" | "music" | "esprit", default "proposed"
        Algorithm 1, or the Fig. 3 baselines MUSIC and TLS-ESPRIT.
    priors : (T, 3) array_like of float, (m, m, m/s), optional
        Prior (x_UE, y_UE, v_UE) per frame, in front of the array, tried as a first start
        before the automatic initialiser's starts (the least cost wins). The baselines ignore
        priors.
    max_iter : int in [1, 100000], default 200
        N_ite, most damped Gauss–Newton attempts of the final fit.
    tol : float ≥ 0, default 1e-12
        Relative cost change at which a fit stops.
    smoothing : bool, optional
        The baselines' 2-D spatial smoothing (docs/model.md §4, *Baselines*): None (default)
        is automatic — MUSIC smooths only when there is more than one path (K ≥ 1), TLS-ESPRIT
        always; True always; False never (the whole array; at most 2 paths). Only for
        ``"music"`` and ``"esprit"``.
    noise_variance : float ≥ 0, W, optional
        Per-sample noise variance σ² of the detection test (docs/model.md §4, *Honest output*):
        a frame whose fitted model explains no more than the GLRT threshold × σ² is returned
        with ``converged = False`` ("no target detected"). None (default): the Echo's
        ``noise_variance``, or for a tuple (y, x) the scenario's ``sense_noise_variance_w``.
    progress : bool, default False
        A tqdm bar on stderr; the batch then runs in chunks of about 1 % of its frames (the
        same results, bit for bit).

    Returns
    -------
    LocationBatch
        The T estimates, each with its honest ``converged`` and ``reason``.

    Raises
    ------
    InvalidInputError
        An unknown ``method``, a scenario the method cannot handle (N_c or N_R < 2 for the
        baselines, a sector outside [1°, 179°] for Algorithm 1), an unbatched Echo, arrays of
        the wrong shape or not finite, ``priors`` of the wrong shape or behind the array, bad
        ``max_iter``, ``tol``, ``noise_variance`` or ``smoothing``.
    InvalidTypeError
        A wrong type, e.g. real-valued ``y`` or ``x``, or ``echoes`` neither an Echo nor a pair.

    Notes
    -----
    The order of earlier releases, ``locate_batch(echoes, scenario)``, still works with a
    DeprecationWarning.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> echoes = irslc.simulate_echoes(s, irslc.draw_trials(s, 2, 1), 2)
    >>> batch = irslc.locate_batch(s, echoes, method="esprit")
    >>> len(batch), batch.position.shape
    (2, (2, 2))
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
    frame = scenario.frame()
    parts = []
    for sl in batch_slices(t, progress, f"locate ({method})"):
        out = _core.locate_batch(frame, y[sl], x[sl], method, scenario.n_scatterers, init,
                                 None if pr is None else pr[sl], int(max_iter), tol, smooth, var)  # fmt: skip
        # Algorithm 1 fits Q̂; θ̂_0 follows from it by eq. (37)
        aoa = aoa_of(scenario, out.position) if out.aoa is None else out.aoa
        parts.append(from_core(LocationBatch, out, aoa=aoa, method=method))
    return parts[0] if len(parts) == 1 else _concat(parts)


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
    relative cost change is below ``tol``; θ̂_0 by eq. (37). Algorithm 1 is confined to the
    scene's UE region (:func:`region`): it never returns a UE outside the angle sector or the
    annulus [d_min, R]. ``"music"`` and ``"esprit"`` are the closed-form baselines of Fig. 3
    (docs/model.md §4, *Baselines*).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    echo : Echo or (N_c, M, N_R) array_like of complex
        An :class:`Echo`, or the received y (then give ``x``); a real-valued array is refused.
    x : (N_c, M, N_T) array_like of complex, optional
        The transmit vectors, required when ``echo`` is an array.
    method : "proposed" | "music" | "esprit", default "proposed"
        The estimator.
    prior : (3,) array_like of float, (m, m, m/s), optional
        Prior (x_UE, y_UE, v_UE), e.g. from a tracker, tried as a first start; the automatic
        initialiser's starts (coarse angle–range–speed search, then successive IDR extraction)
        are always tried too, and the least cost wins.
    max_iter : int in [1, 100000], default 200
        N_ite, most damped Gauss–Newton attempts of the final fit.
    tol : float ≥ 0, default 1e-12
        Relative cost change at which the fit stops.
    smoothing : bool, optional
        The baselines' spatial smoothing, None (automatic: MUSIC only for K ≥ 1), True or
        False (see :func:`locate_batch`).
    noise_variance : float ≥ 0, W, optional
        σ² of the detection test; None: the Echo's, or the scenario's for an array (see
        :func:`locate_batch`).
    warm_start : (3 + 2K,) array_like of float, optional
        A predicted full state (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K) in m, m/s, rad and m,
        e.g. a tracker's prediction with the last fix's IDR paths (``"proposed"`` only, an
        :class:`Echo` only): one fit from it and its DR ↔ IDR exchanges, accepted when its
        residual passes the noise-level test; otherwise the full search runs with ``prior``
        (default: the warm start's (x, y, v)). ``mode`` says which ran (docs/model.md §10.3).

    Returns
    -------
    Location
        The estimate. A fit that does not converge is returned with ``converged = False`` and
        its ``reason``; so is a frame without a detected target ("no target detected: ...")
        and an estimate whose position is not identifiable ("not identifiable: ...",
        docs/model.md §4, *Honest output*).

    Raises
    ------
    InvalidInputError
        A batched Echo, an array ``echo`` without ``x``, arrays of the wrong shape or not
        finite, a ``prior`` behind the array, ``warm_start`` with another method or without an
        Echo, or any bad argument of :func:`locate_batch`.
    InvalidTypeError
        A wrong type, e.g. real-valued ``y`` or ``x``, or ``echo`` neither an Echo nor an array.

    Notes
    -----
    The order of earlier releases, ``locate(echo, scenario)``, still works with a
    DeprecationWarning.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> trial = irslc.draw_trial(s, 1)
    >>> loc = irslc.locate(s, irslc.simulate_echo(s, trial, 2))
    >>> bool(loc.converged), loc.position.shape
    (True, (2,))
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
    """Run Algorithm 1's fit (steps 1–3, no initialiser) from a full state ``p0``.

    With ``constrained`` (default) the fit is confined like :func:`locate` (the UE region of
    :func:`region`, IDR excess lengths ≤ :func:`max_excess_length`); else only the UE in front
    of the array and every IDR path no shorter than the DR are required (docs/model.md §4).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    echo : Echo
        One (unbatched) frame.
    p0 : (3 + 2K,) array_like of float
        The start p0 = (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K) in m, m/s, rad and m, e.g. the
        true state ``Trial.state_vector()``.
    constrained : bool, default True
        Confine the fit to the UE region (see above).
    max_iter : int in [1, 100000], default 200
        Most damped Gauss–Newton attempts.
    tol : float ≥ 0, default 1e-12
        Relative cost change at which the fit stops.

    Returns
    -------
    Location
        The fitted estimate (``method="proposed"``).

    Raises
    ------
    InvalidInputError
        A batched echo, ``p0`` of the wrong shape or not finite, bad ``max_iter`` or ``tol``.
    InvalidTypeError
        ``scenario``, ``echo`` or ``constrained`` of the wrong type.

    Notes
    -----
    The order of earlier releases, ``fit_state(echo, scenario, p0)``, still works with a
    DeprecationWarning.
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
    """Draw a tracker-like prior (x_UE, y_UE, v_UE) around the trial's truth.

    The truth plus Gaussian errors of std ``sigma_position`` (per axis) and ``sigma_speed``,
    mirrored into the half-plane in front of the array when the draw falls behind it (a ULA
    cannot tell the two apart; docs/model.md §2).

    Parameters
    ----------
    scenario : Scenario
        The cell (its array axis decides the half-plane).
    trial : Trial
        The true scene.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the errors.
    sigma_position : float in [0, 1e6], m, default 1.0
        Std of the position error per axis.
    sigma_speed : float in [0, 1e6], m/s, default 2.0
        Std of the speed error (at most 1e6, so that the draw stays finite).

    Returns
    -------
    (3,) float64 ndarray
        (x_UE, y_UE, v_UE) in m, m, m/s: a ``prior`` for :func:`locate`.

    Raises
    ------
    InvalidInputError
        A σ negative, above 1e6 or not finite, a negative seed.
    InvalidTypeError
        ``scenario``, ``trial``, ``rng`` or a σ of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> irslc.draw_prior(s, irslc.draw_trial(s, 1), 2).shape
    (3,)
    """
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
