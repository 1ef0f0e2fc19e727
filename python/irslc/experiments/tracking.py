"""Fig. 8 — beyond the paper: a moving UE tracked frame after frame, plans that deliver
(docs/model.md §10); ``irslc track`` and the ``fig8`` of ``irslc reproduce``."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from irslc.experiments.common import new_figure, save_figure, write_csv, write_json
from irslc.scenario import Scenario

#: The posterior planner's confidences and the fixed-margin baseline's margins of the figure.
#: 0.6, 0.7, 0.75 and 0.85 (session 16) resolve the low end of the dominance test, where the
#: fixed margins 0.05 % and 0.1 % land between 0.5 and 0.9; they come last so that the others
#: keep their planner streams (tracking.track: one stream per extra confidence, in order).
CONFIDENCES = (0.5, 0.8, 0.9, 0.95, 0.99, 0.999, 0.6, 0.7, 0.75, 0.85)
MARGINS = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02)


def run(s: Scenario, rng: np.random.Generator, ues: int, frames: int, *, quiet: bool = True,
        confidences: Sequence[float] = CONFIDENCES, margins: Sequence[float] = MARGINS,
        workers: int = 1) -> dict[str, Any]:  # fmt: skip
    """Track ``ues`` UEs for ``frames`` frames once per confidence (the tracking is the same
    for each: the planner has its own streams), the fixed margins on the same posteriors."""
    from irslc.tracking import track
    from irslc.trajectory import draw_trajectory

    seeds = rng.integers(0, 2**63, size=2)
    trajs = [draw_trajectory(s, frames, r) for r in np.random.default_rng(seeds[0]).spawn(ues)]
    main = 0.95 if 0.95 in confidences else confidences[0]
    rest = [c for c in confidences if c != main]
    tk = track(s, trajs, int(seeds[1]), confidence=main, baselines=margins,
               extra_confidences=rest, progress=not quiet, workers=workers)  # fmt: skip
    # the yardstick's own spread on the same scenes (§10.2): its own stream, apart from both
    matched = matched_filter_nees(s, trajs, np.random.SeedSequence([int(v) for v in seeds]))
    return {"trajectories": trajs, "track": tk, "main": main, "margins": np.array(margins),
            "matched_nees": matched}  # fmt: skip


#: The standard-normal 97.5 % point: the ends of the two-sided 95 % intervals below.
_Z_975 = 1.959963984540054
#: χ²₂'s 99.9 % point, −2 ln 0.001: a consistent filter's NEES exceeds it on 0.1 % of frames.
_CHI2_2_999 = 13.815510557964274


def _chi2_quantile(k: int, z: float) -> float:
    """Wilson–Hilferty: the χ²_k quantile at the standard-normal quantile z (relative error
    below 1e-3 for k ≥ 10)."""
    a = 2.0 / (9.0 * k)
    return float(k * (1 - a + z * np.sqrt(a)) ** 3)


def nees_interval(n: int, dof: int = 2) -> tuple[float, float]:
    """The two-sided 95 % interval of the mean of n independent χ²_dof values."""
    return (_chi2_quantile(n * dof, -_Z_975) / n, _chi2_quantile(n * dof, _Z_975) / n)


def _t_quantile(nu: int, z: float) -> float:
    """Student's t quantile with ``nu`` degrees of freedom at the standard-normal quantile z
    (closed forms for ν = 1, 2; beyond, Fisher's expansion in 1/ν to the fourth order,
    Abramowitz & Stegun 26.7.5, relative error 1.2e-3 at ν = 3, below 1.1e-4 for ν ≥ 5)."""
    p = 0.5 * (1 + math.erf(z / math.sqrt(2)))
    if nu == 1:
        return math.tan(math.pi * (p - 0.5))
    if nu == 2:
        return (2 * p - 1) / math.sqrt(2 * p * (1 - p))
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160
    return float(z + g1 / nu + g2 / nu**2 + g3 / nu**3 + g4 / nu**4)


def nees_ue_interval(nees: np.ndarray) -> tuple[float, float]:
    """The 95 % interval of the mean NEES with the UEs as the independent samples.

    docs/model.md §10.2: the frames of one track are correlated, so the χ² interval of
    :func:`nees_interval`, which counts every frame as independent, is narrower than the
    statistic's own spread; the UEs are independent. Student's t interval of the mean of the
    per-UE mean NEES: m ± t₀.₉₇₅(U − 1) s / √U (s the per-UE means' sample standard
    deviation). With equal track lengths and no NaN, m is the mean over all frames. A NaN (a
    frame without an estimate) is left out of its UE's mean, and a UE with only NaN out of the
    interval; an infinite NEES stays in, and then both ends are +inf (the mean is infinite,
    and the interval holds no finite value).

    Parameters
    ----------
    nees : (U, F) array_like of float
        Position NEES per UE and frame (dimensionless).

    Returns
    -------
    (float, float)
        The interval's ends; (nan, nan) for fewer than two UEs with a value.
    """
    per_ue = _per_ue_means(np.asarray(nees, dtype=float))
    return _t_interval(per_ue[~np.isnan(per_ue)])


def _t_interval(x: np.ndarray) -> tuple[float, float]:
    """Student's t 95 % interval of the mean of independent samples x: x̄ ± t₀.₉₇₅(n − 1) s/√n;
    (nan, nan) for fewer than two. An infinite sample makes the mean infinite, and the
    interval (x̄, x̄): it holds no finite value (nan with samples of both signs)."""
    n = x.size
    if n < 2:
        return (float("nan"), float("nan"))
    if not np.all(np.isfinite(x)):
        with np.errstate(invalid="ignore"):
            inf = float(np.sum(x))  # +inf, -inf, or nan when both are there
        return (inf, inf)
    half = _t_quantile(n - 1, _Z_975) * float(np.std(x, ddof=1)) / np.sqrt(n)
    m = float(np.mean(x))
    return (m - half, m + half)


def _per_ue_means(a: np.ndarray) -> np.ndarray:
    """Each row's mean over its non-NaN entries (NaN for a row of NaN only)."""
    count = np.sum(~np.isnan(a), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: np.ndarray = np.nansum(a, axis=1) / count
    return np.where(count > 0, out, np.nan)


def nees_difference_interval(nees: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """The 95 % interval of the mean NEES difference between two filters on the same UEs.

    docs/model.md §10.2, *the yardstick's own spread*: the test of the tracker against the
    exactly consistent filter of :func:`matched_filter_nees` on the same scenes. Per UE u, the
    difference d_u of the two filters' mean NEES over that UE's frames (NaN frames left out of
    each filter's mean); the d_u are independent across UEs, and Student's t interval of their
    mean, d̄ ± t₀.₉₇₅(U − 1) s_d / √U, holds 0 when the data cannot tell the two filters' mean
    NEES apart. The reference's per-UE means carry their own noise, so this test is weaker
    than :func:`nees_ue_interval` against the known mean 2, unless the two filters' per-UE
    means are correlated through the scenes. An infinite NEES in one filter makes both ends
    infinite, of its sign (+ for ``nees``, − for ``reference``; nan when both have one).

    Parameters
    ----------
    nees, reference : (U, F) array_like of float
        Position NEES per UE and frame (dimensionless) of the filter under test and of the
        reference, on the same U UEs (the frame counts may differ).

    Returns
    -------
    (float, float)
        The interval's ends; (nan, nan) for fewer than two UEs with a value in both.

    Raises
    ------
    InvalidInputError
        Arrays that are not two-dimensional or have different numbers of UEs.
    """
    from irslc._core import InvalidInputError

    a = np.asarray(nees, dtype=float)
    b = np.asarray(reference, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[0] != b.shape[0]:
        raise InvalidInputError(
            f"nees and reference must be (U, F) arrays of the same U UEs, got shapes"
            f" {a.shape} and {b.shape}"
        )
    ma, mb = _per_ue_means(a), _per_ue_means(b)
    keep = ~np.isnan(ma) & ~np.isnan(mb)
    if np.any(np.isinf(ma[keep]) & np.isinf(mb[keep])):  # ∞ − ∞: no difference to speak of
        return (float("nan"), float("nan"))
    return _t_interval(ma[keep] - mb[keep])


def matched_filter_nees(scenario: Scenario, trajectories: Any, rng: Any = None) -> np.ndarray:
    """Position NEES of an exactly consistent filter on the trajectories' scenes: the spread
    that the consistency test itself has (docs/model.md §10.2, *the yardstick's own spread*).

    A yardstick, not a tracker. Per trajectory, the truth starts from the trajectory's first
    state (x, y, vₓ, v_y) and moves by the nearly-constant-velocity model of §10.1 with the
    scenario's density q and interval T_f, without the speed cap and the boundary reflection,
    so that the motion is linear with Gaussian noise. Frame k measures z = H_k x + n with
    H_k = [I₂ 0; 0 uᵀ] (u the BS–UE unit vector at the truth: z = (x, y, v_r)) and
    n ~ N(0, R_k), R_k the (x, y, v) block of the CRLB (§4) of the trajectory's scene k for an
    echo with the beam steered at this truth: the noise level an efficient estimator would
    deliver (the scene's UE follows the trajectory's own draws, a median 0.4 m from this truth
    after 50 frames). A Kalman filter with that same model folds the z in. It starts from a
    flat position prior and the trajectory model's velocity prior: zero mean, covariance
    E[v²]/2 I, for a speed uniform in [max(0, v_min), v_cap] at a uniform heading. A frame
    whose FIM is singular only predicts (before the first fix: NaN). The filter is then the
    linear minimum-mean-square-error estimator with the right second moments, so every
    frame's NEES has mean 2 exactly (it is not exactly χ²₂: the starting speed is uniform);
    the mean over a run shows how far that statistic spreads when the frames of a track are
    correlated. It runs in NumPy on one core, about 1.2 ms per frame.

    Parameters
    ----------
    scenario : Scenario
        The cell the trajectories were drawn in.
    trajectories : Trajectory or list of Trajectory
        U trajectories of F frames each (:func:`irslc.draw_trajectory`).
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the echoes' symbols, the measurement noise and the truth's acceleration.

    Returns
    -------
    numpy.ndarray
        The position NEES eᵀ P⁻¹ e of each UE and frame (dimensionless), float64 shape (U, F).

    Raises
    ------
    InvalidInputError
        An empty list, trajectories of another scenario or of unequal lengths.
    InvalidTypeError
        ``scenario`` or a trajectory of the wrong type.
    """
    from irslc._util import as_rng, require
    from irslc.bound import crlb
    from irslc.echo import simulate_echo
    from irslc.geometry import aoa_of
    from irslc.tracking import _checked_trajectories
    from irslc.trajectory import speed_cap

    s = require("scenario", scenario, Scenario, "an irslc.Scenario")
    trajs = _checked_trajectories(s, trajectories, "trajectories")
    gen = as_rng(rng)
    dt, q = s.frame_interval_s, s.accel_psd_m2s3
    a = np.eye(4)
    a[0, 2] = a[1, 3] = dt
    q1 = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])  # per axis: (position, speed)
    qm = np.zeros((4, 4))
    qm[np.ix_([0, 2], [0, 2])] = q1
    qm[np.ix_([1, 3], [1, 3])] = q1
    w_chol = np.linalg.cholesky(qm + 1e-300 * np.eye(4)) if q > 0 else np.zeros((4, 4))
    vc, lo = speed_cap(s), max(0.0, s.speed_min_mps)
    ev2 = (vc**2 + vc * lo + lo**2) / 3  # E[speed²] for a speed uniform in [lo, v_cap]
    q0 = np.asarray(s.bs_position_m, dtype=float)
    out = np.full((len(trajs), len(trajs[0])), np.nan)
    for i, traj in enumerate(trajs):
        x = np.concatenate([traj.positions[0], traj.velocities[0]])
        xh: np.ndarray | None = None
        p = np.zeros((4, 4))
        for k, trial in enumerate(traj.trials):
            if k:
                x = a @ x + w_chol @ gen.standard_normal(4)
            echo = simulate_echo(s, trial, gen, prior_direction=float(aoa_of(s, x[:2])))
            fim = crlb(s, trial, echo).fim
            u = (x[:2] - q0) / np.linalg.norm(x[:2] - q0)
            h = np.zeros((3, 4))
            h[0, 0] = h[1, 1] = 1.0
            h[2, 2:] = u
            try:
                r = np.linalg.inv(fim)[:3, :3]
                r = 0.5 * (r + r.T)
                r_chol = np.linalg.cholesky(r)
            except np.linalg.LinAlgError:
                r = None
            if xh is not None:
                xh, p = a @ xh, a @ p @ a.T + qm
            if r is not None and np.all(np.isfinite(r)):
                z = h @ x + r_chol @ gen.standard_normal(3)
                if xh is None:  # flat position prior: the information form
                    info = np.diag([0.0, 0.0, 1 / (ev2 / 2), 1 / (ev2 / 2)])
                    info += h.T @ np.linalg.solve(r, h)
                    p = np.linalg.inv(info)
                    xh = p @ (h.T @ np.linalg.solve(r, z))
                else:
                    gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
                    xh = xh + gain @ (z - h @ xh)
                    ikh = np.eye(4) - gain @ h
                    p = ikh @ p @ ikh.T + gain @ r @ gain.T  # Joseph's form
                p = 0.5 * (p + p.T)
            if xh is not None:
                e = xh[:2] - x[:2]
                out[i, k] = float(e @ np.linalg.solve(p[:2, :2], e))
    return out


def relaxation_infeasible(trajectories: Sequence[Any], frames: np.ndarray) -> int:
    """How many of the marked frames no allocation at all can serve (docs/model.md §10.5).

    On each marked frame (e.g. where Algorithm 4 at the true position is infeasible), the
    gains the oracle plans on (the scene at the true position, the beams at the true
    direction: :func:`irslc.planning.plan_allocation` without an estimate) go to
    :func:`irslc.dual_bound`: ``status == "infeasible"`` means that even the LP relaxation with
    time sharing cannot meet both targets, so no split of the subcarriers and no power
    allocation can. The other marked frames may be served by a split outside Algorithm 4's
    η-splits (the dual's own recovered split sometimes is).

    Parameters
    ----------
    trajectories : list of Trajectory
        U trajectories of F frames each, of one scenario.
    frames : (U, F) bool ndarray
        The frames to test.

    Returns
    -------
    int
        The number of marked frames whose relaxation is infeasible.

    Raises
    ------
    InvalidInputError
        An empty list, trajectories of different scenarios or lengths, ``frames`` not a boolean
        array of shape (U, F).
    InvalidTypeError
        ``trajectories`` not a list or tuple, or a trajectory of the wrong type.
    """
    from irslc._util import InvalidInputError, InvalidTypeError
    from irslc.allocation import dual_bound
    from irslc.gains import link_gains
    from irslc.planning import trial_at
    from irslc.tracking import _checked_trajectories

    if not isinstance(trajectories, list | tuple):
        raise InvalidTypeError(
            f"trajectories: expected a list of Trajectory, got {type(trajectories).__name__}"
        )
    # of one scenario, the first's
    trajs = _checked_trajectories(None, trajectories, "trajectories")
    marked = np.asarray(frames)
    want = (len(trajs), len(trajs[0]))
    if marked.dtype != bool or marked.shape != want:
        raise InvalidInputError(
            f"frames: expected a boolean array of shape {want} (UEs, frames), got"
            f" {marked.dtype} {marked.shape}"
        )
    count = 0
    for u, f in zip(*np.nonzero(marked), strict=True):
        traj = trajs[int(u)]
        s, trial = traj.scenario, traj.trials[int(f)]
        believed = trial_at(s, trial, trial.ue_position)  # as plan_allocation(s, trial)
        g = link_gains(s, believed, direction=believed.ue_angle)
        db = dual_bound(g.sinr_com, g.sinr_rad, c_min=s.c_min_bits, i_min=s.i_min_bits,
                        p_max=s.p_max_w)  # fmt: skip
        count += db.status == "infeasible"
    return count


def _ellipse(ax: Any, mean: np.ndarray, cov: np.ndarray, color: str) -> None:
    vals, vecs = np.linalg.eigh(cov)
    t = np.linspace(0, 2 * np.pi, 60)
    r = np.sqrt(5.991)  # 95 % of a 2-D Gaussian
    pts = mean[:, None] + vecs @ (
        r * np.sqrt(np.maximum(vals, 0))[:, None] * np.array([np.cos(t), np.sin(t)])
    )
    ax.plot(pts[0], pts[1], color=color, lw=0.6, alpha=0.7)


def _overhead(energy: np.ndarray, oracle: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        o = energy / oracle - 1
    return np.where(np.isfinite(o), o, np.nan)


def planners(res: dict[str, Any]) -> dict[str, Any]:
    """{label: (delivered (U, F) bool, overhead (U, F), margin (U, F) or None)} of every planner."""
    tk = res["track"]
    oracle = tk.energy_oracle
    out = {f"posterior {res['main']:g}": (tk.delivered, _overhead(tk.energy, oracle), tk.margin)}
    for j, c in enumerate(tk.extra_confidences):
        out[f"posterior {c:g}"] = (tk.extra_delivered[..., j],
                                   _overhead(tk.extra_energy[..., j], oracle),
                                   tk.extra_margin[..., j])  # fmt: skip
    for j, m in enumerate(tk.baseline_margins):
        out[f"fixed {m:g}"] = (tk.baseline_delivered[..., j],
                               _overhead(tk.baseline_energy[..., j], oracle), None)  # fmt: skip
    return out


def dominance(posterior: dict[str, Any], fixed: dict[str, Any]) -> dict[str, Any]:
    """Does the posterior plan cost less at every delivered fraction the fixed margin reaches?
    The posterior's (delivered, median overhead) points, sorted by delivered, are interpolated
    linearly (a mix of two confidences reaches any fraction between them). A confidence below
    the coverage of the plan at the mean plans at margin 0, so the fixed margin 0 is also the
    posterior plan's low end. A fixed-margin point above the posterior's highest delivered
    fraction is not dominated."""
    pts = [(v["delivered"], v["median_overhead"]) for v in posterior.values()]
    if "0" in fixed:
        pts.append((fixed["0"]["delivered"], fixed["0"]["median_overhead"]))
    pts.sort()
    dl = np.array([p[0] for p in pts])
    ov = np.maximum.accumulate(np.array([p[1] for p in pts]))
    rows = {}
    for k, v in fixed.items():
        d, o = v["delivered"], v["median_overhead"]
        if d > dl[-1]:
            rows[k] = {"posterior_overhead": None, "fixed_overhead": o, "dominated": False}
            continue
        po = float(np.interp(d, dl, ov)) if d >= dl[0] else float(ov[0])
        rows[k] = {"posterior_overhead": po, "fixed_overhead": o, "dominated": bool(po <= o)}
    return {"all": all(r["dominated"] for r in rows.values()), "by_margin": rows}


def summarise(res: dict[str, Any]) -> dict[str, Any]:
    """Delivered fraction and energy overhead per planner, consistency, speed."""
    first = res["track"]
    out: dict[str, Any] = {
        "ues": int(first.delivered.shape[0]),
        "frames": int(first.delivered.shape[1]),
    }
    out["posterior"], out["fixed_margin"] = {}, {}
    for label, (dl, ov, mg) in planners(res).items():
        kind, value = label.split()
        entry = {"delivered": float(np.mean(dl)), "median_overhead": float(np.nanmedian(ov)),
                 "p90_overhead": float(np.nanpercentile(ov, 90))}  # fmt: skip
        if mg is not None:
            entry["median_margin"] = float(np.nanmedian(mg))
        out["posterior" if kind == "posterior" else "fixed_margin"][value] = entry
    out["posterior"] = dict(sorted(out["posterior"].items(), key=lambda kv: float(kv[0])))
    out["dominance"] = dominance(out["posterior"], out["fixed_margin"])
    feasible = np.isfinite(first.energy_oracle)
    out["oracle_infeasible_frames"] = int(np.sum(~feasible))
    if "trajectories" in res:
        out["relaxation_infeasible_frames"] = relaxation_infeasible(res["trajectories"], ~feasible)
    # the frames some plan can serve (Algorithm 4 at the true position is feasible); every
    # planner misses the others, which the delivered fractions above count as misses
    out["delivered_where_oracle_feasible"] = {
        label: float(np.mean(dl[feasible])) if feasible.any() else float("nan")
        for label, (dl, _, _) in planners(res).items()
    }
    nees = first.nees.reshape(-1)
    n = nees.size
    out["nees_mean"] = float(np.mean(nees))
    out["nees_median"] = float(np.median(nees))
    out["nees_samples"] = n
    lo_all, hi_all = nees_interval(n)
    out["nees_interval_95"] = [lo_all, hi_all]
    steps = first.nees.mean(axis=0)  # the across-UE average at each frame (Bar-Shalom's test)
    lo, hi = nees_interval(first.nees.shape[0])
    out["nees_steps_inside_95"] = float(np.mean((steps >= lo) & (steps <= hi)))
    ue_lo, ue_hi = nees_ue_interval(first.nees)
    out["nees_ue_interval_95"] = [ue_lo, ue_hi] if np.isfinite(ue_lo) else None  # 1 UE: none
    out["nees_above_999"] = float(np.mean(nees > _CHI2_2_999))
    if "matched_nees" in res:  # an exactly consistent filter on the same scenes (§10.2)
        mf = np.asarray(res["matched_nees"], dtype=float)
        m_lo, m_hi = nees_ue_interval(mf)
        mf_mean = float(np.nanmean(mf))
        d_lo, d_hi = nees_difference_interval(first.nees, mf)
        out["nees_matched_filter"] = {
            "mean": mf_mean,
            "inside_interval_95": bool(lo_all <= mf_mean <= hi_all),
            "ue_interval_95": [m_lo, m_hi] if np.isfinite(m_lo) else None,
            # the tracker's mean NEES minus the matched filter's, paired by UE (§10.2)
            "difference_interval_95": [d_lo, d_hi] if np.isfinite(d_lo) else None,
        }
    out["rmse_tracked_m"] = float(np.sqrt(np.mean(first.position_error**2)))
    out["rmse_single_frame_m"] = float(np.sqrt(np.nanmean(first.fix_error**2)))
    out["median_error_tracked_m"] = float(np.median(first.position_error))
    out["median_error_single_frame_m"] = float(np.nanmedian(first.fix_error))
    out["cold_fraction"] = first.cold_fraction
    warm = first.mode == "warm"
    out["median_locate_ms_warm"] = (
        float(1e3 * np.median(first.locate_seconds[warm])) if warm.any() else None
    )
    out["median_locate_ms_cold"] = float(1e3 * np.median(first.locate_seconds[~warm]))
    out["status_counts"] = {
        k: int(v) for k, v in zip(*np.unique(first.status, return_counts=True), strict=True)
    }
    return out


def figure(res: dict[str, Any], out: Path, fmt: str, *, name: str = "fig8") -> dict[str, Any]:
    """The four panels, the CSV and the summary."""
    tk = first = res["track"]
    summary = summarise(res)
    plans = planners(res)
    fig, ax = new_figure(2, 2, size=(11, 8.2))
    # (a) one trajectory
    a = ax[0, 0]
    u = 0
    a.plot(*tk.truth[u].T, "k-", lw=1.2, label="true trajectory")
    a.plot(*tk.fixes[u].T, ".", ms=3, color="tab:gray", alpha=0.6, label="single-frame fixes")
    a.plot(*tk.estimates[u].T, "-", color="tab:blue", lw=1, label="tracked (EKF)")
    step = max(1, tk.truth.shape[1] // 10)
    for f in range(0, tk.truth.shape[1], step):
        _ellipse(a, tk.estimates[u, f], tk.covariances[u, f], "tab:blue")
    lo = np.nanmin(np.r_[tk.truth[u], tk.estimates[u]], axis=0)
    hi = np.nanmax(np.r_[tk.truth[u], tk.estimates[u]], axis=0)
    mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 + 0.3, 0.5)
    a.set_xlim(mid[0] - half, mid[0] + half)
    a.set_ylim(mid[1] - half, mid[1] + half)
    a.set_aspect("equal")
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    a.set_title("(a) one UE: estimates and 95 % ellipses")
    a.legend(fontsize=7)
    # (b) error over time
    b = ax[0, 1]
    frames = np.arange(tk.truth.shape[1])
    b.semilogy(
        frames, np.median(first.position_error, axis=0), label="tracked error (median over UEs)"
    )
    b.semilogy(frames, np.nanmedian(first.fix_error, axis=0), label="single-frame error (median)")
    b.semilogy(frames, np.median(first.sigma, axis=0), "--", label=r"filter $\sigma$ (median)")
    b.semilogy(frames, np.median(first.peb, axis=0), ":", color="k", label="per-frame PEB (median)")
    b.set_xlabel("frame")
    b.set_ylabel("position error (m)")
    b.set_title("(b) position error over time")
    b.legend(fontsize=7)
    b.grid(alpha=0.3, which="both")
    # (c) delivered over time
    c = ax[1, 0]
    for label, (dl, _, _) in plans.items():
        if label in ("posterior 0.95", "posterior 0.99", "fixed 0", "fixed 0.002"):
            c.plot(frames, np.mean(dl, axis=0), "-" if label.startswith("post") else "--",
                   label=label.replace("posterior", "posterior plan, confidence").replace(
                       "fixed", "fixed margin"))  # fmt: skip
    c.set_ylim(0, 1.05)
    c.set_xlabel("frame")
    c.set_ylabel("delivered fraction of UEs")
    c.set_title("(c) both targets met on the true gains")
    c.legend(fontsize=7)
    c.grid(alpha=0.3)
    # (d) delivered against the energy over the oracle
    d = ax[1, 1]
    pts = summary["posterior"]
    d.plot([100 * pts[k]["median_overhead"] for k in pts], [100 * pts[k]["delivered"] for k in pts],
           "o-", label="posterior plan (confidence 0.5 … 0.999)")  # fmt: skip
    fm = summary["fixed_margin"]
    d.plot([100 * fm[k]["median_overhead"] for k in fm], [100 * fm[k]["delivered"] for k in fm],
           "s--", label="fixed margin (0 … 2 %)")  # fmt: skip
    d.set_xscale("symlog", linthresh=0.1)
    d.set_xlabel("median energy over the oracle (%)")
    d.set_ylabel("delivered (%)")
    d.set_title("(d) delivery against energy over the oracle")
    d.legend(fontsize=7)
    d.grid(alpha=0.3, which="both")
    fig.suptitle(f"Fig. 8 — beyond the paper: {summary['ues']} moving UEs × {summary['frames']}"
                 " frames, tracked and served")  # fmt: skip
    fig.tight_layout()
    save_figure(fig, out / f"{name}.{fmt}")
    rows = []
    for label, (dl, ov, mg) in plans.items():
        for ui in range(first.delivered.shape[0]):
            for f in frames:
                rows.append((label, ui, int(f), first.position_error[ui, f], first.fix_error[ui, f],
                             first.nees[ui, f], first.sigma[ui, f], first.peb[ui, f],
                             int(dl[ui, f]), ov[ui, f], first.energy_oracle[ui, f],
                             float("nan") if mg is None else mg[ui, f], first.mode[ui, f],
                             first.status[ui, f]))  # fmt: skip
    write_csv(out / f"{name}.csv",
              ["planner", "ue", "frame", "position_error_m", "fix_error_m", "nees", "sigma_m",
               "peb_m", "delivered", "energy_over_oracle", "energy_oracle_w", "margin", "mode",
               "status"],
              rows)  # fmt: skip
    return summary


def _matched_text(mf: dict[str, Any] | None, ues: int, frames: int) -> str:
    """The summary's sentence on the matched filter (docs/model.md §10.2), or nothing."""
    if mf is None:
        return ""
    where = "inside" if mf["inside_interval_95"] else "outside"
    ue = mf["ue_interval_95"]
    ue_text = "" if ue is None else f", per-UE interval [{ue[0]:.2f}, {ue[1]:.2f}]"
    text = (
        f" An exactly consistent filter on the same scenes (docs/model.md §10.2) scores"
        f" {mf['mean']:.2f}{ue_text}: {where} the χ² interval above."
    )
    diff = mf.get("difference_interval_95")
    if diff is not None:
        tell = "cannot" if diff[0] <= 0 <= diff[1] else "can"
        text += (
            f" The tracker's mean minus that filter's, paired by UE, has the 95 % interval"
            f" [{diff[0]:.2f}, {diff[1]:.2f}]: this run {tell} tell the two apart."
        )
    if (ues, frames) == (50, 50):  # the size the measurement below was made at
        text += (
            " Over 160 runs of 50 UEs × 50 frames such a filter's mean fell inside that interval"
            " on 46 % of them, and its per-UE interval held 2 on 92 %."
        )
    return text


def write_summary(summary: dict[str, Any], out: Path) -> None:
    from irslc.experiments.common import atomic_write_bytes

    write_json(out / "track_summary.json", summary)
    n_all = summary["ues"] * summary["frames"]
    n_bad = summary["oracle_infeasible_frames"]
    servable = summary["delivered_where_oracle_feasible"]
    lo, hi = summary["nees_interval_95"]
    ue = summary["nees_ue_interval_95"]
    ue_text = ("" if ue is None else f"; with the {summary['ues']} UEs as the independent samples"
               f" (a track's frames are correlated) the mean's own 95 % interval is"
               f" [{ue[0]:.2f}, {ue[1]:.2f}]")  # fmt: skip
    lines = [f"# irslc track — {summary['ues']} UEs × {summary['frames']} frames", "",
             "| planner | delivered | delivered where a plan can serve |"
             " median energy over the oracle |", "|---|---|---|---|"]  # fmt: skip
    for k, v in summary["posterior"].items():
        lines.append(f"| posterior, confidence {k} | {100 * v['delivered']:.1f} % |"
                     f" {100 * servable[f'posterior {k}']:.2f} % |"
                     f" {100 * v['median_overhead']:.2f} % |")  # fmt: skip
    for k, v in summary["fixed_margin"].items():
        lines.append(f"| fixed margin {100 * float(k):g} % | {100 * v['delivered']:.1f} % |"
                     f" {100 * servable[f'fixed {k}']:.2f} % |"
                     f" {100 * v['median_overhead']:.2f} % |")  # fmt: skip
    n_none = summary.get("relaxation_infeasible_frames")
    none_text = ("" if n_none is None else f"; on {n_none} of them no allocation at all meets"
                 " both targets (even with time sharing: `dual_bound` is infeasible)")  # fmt: skip
    lines += ["", f"No Algorithm 4 plan can serve {n_bad} of the {n_all} frames"
              f" ({100 * n_bad / n_all:.2f} %: Algorithm 4 at the true position is infeasible)"
              f"{none_text}; the delivered column counts them as misses.",
              "", f"Position NEES mean {summary['nees_mean']:.2f} (χ²₂: 2) over"
              f" {summary['nees_samples']} frames: the 95 % interval of a mean of that many"
              f" independent χ²₂ values is [{lo:.3f}, {hi:.3f}]{ue_text};"
              f" {100 * summary['nees_above_999']:.2f} % of the frames lie above χ²₂'s 99.9 %"
              " point (0.1 % for a consistent filter)."
              + _matched_text(summary.get("nees_matched_filter"), summary["ues"], summary["frames"]),
              "", f"RMSE tracked {summary['rmse_tracked_m']:.3f} m,"
              f" single-frame {summary['rmse_single_frame_m']:.3f} m; median error tracked"
              f" {summary['median_error_tracked_m']:.3f} m, single-frame"
              f" {summary['median_error_single_frame_m']:.3f} m; cold searches"
              f" {100 * summary['cold_fraction']:.1f} % of frames.", ""]  # fmt: skip
    atomic_write_bytes(out / "track_summary.md", "\n".join(lines).encode())
