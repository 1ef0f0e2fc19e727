"""The planning loop of docs/model.md §6.1: gains at the estimated UE, the allocation planned on
them (Algorithm 4), the QoS actually delivered evaluated on the true gains."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from irslc._util import (
    InvalidInputError,
    as_rng,
    brief_repr,
    finite_array,
    require,
)
from irslc.allocation import Allocation, Sweep, minimize_energy
from irslc.gains import LinkGains, link_gains
from irslc.geometry import aoa_of
from irslc.scenario import Scenario
from irslc.trial import Trial, check_ue_distance


@dataclass(frozen=True, eq=False)
class Plan:
    """A plan of Algorithm 4 and what it delivers on the true gains.

    Attributes
    ----------
    sweep : Sweep
        The η sweep planned on the estimated gains.
    planned : LinkGains
        The gains the BS plans with (UE at the estimate, beams at θ̂_0).
    actual : LinkGains
        The true gains with the beams the BS actually uses (at θ̂_0).
    rate : float, bit/s/Hz
        The communication rate the plan delivers on the true gains.
    mutual_information : float, bit/s/Hz
        The sensing MI it delivers on the true gains.
    delivered : bool
        Both targets met on the true gains.
    margin : float
        The relative target margin planned with (0 unless ``confidence`` is given).
    coverage : float or None
        With ``confidence``: the fraction of the posterior draws on which the plan meets both
        targets (docs/model.md §10.4).
    """

    sweep: Sweep
    planned: LinkGains
    actual: LinkGains
    rate: float
    mutual_information: float
    delivered: bool
    margin: float = 0.0
    coverage: float | None = None

    @property
    def allocation(self) -> Allocation:
        """The planned allocation, ``sweep.best`` (``feasible=False`` when no η is feasible)."""
        return self.sweep.best

    def __repr__(self) -> str:
        return brief_repr(self, "delivered", "rate", "mutual_information",
                          status=self.sweep.status, total=self.sweep.best.total)  # fmt: skip


def trial_at(scenario: Scenario, trial: Trial, position: np.ndarray) -> Trial:
    """Return the trial as the BS believes it: the UE moved to ``position``.

    Its DR delay, angle and gain follow; the buildings, the IDR gains and the downlink taps are
    kept (docs/model.md §6.1).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trial : Trial
        The true scene.
    position : (2,) array_like of float, m
        The believed UE position in the world frame.

    Returns
    -------
    Trial
        A copy of ``trial`` with the UE at ``position``.
    """
    q = np.asarray(position, dtype=float)
    d = float(np.linalg.norm(q - np.array(scenario.bs_position_m)))
    angle = float(aoa_of(scenario, q))
    lengths = trial.path_lengths.copy()
    lengths[0] = 2 * d
    aoas = trial.aoas.copy()
    aoas[0] = angle
    alphas = trial.alphas.copy()
    alphas[0] = alphas[0] / abs(alphas[0]) / lengths[0] ** 2
    return dataclasses.replace(
        trial, ue_position=q, ue_distance=d, ue_angle=angle, path_lengths=lengths,
        delays=lengths / scenario.speed_of_light_mps, aoas=aoas, alphas=alphas,
    )  # fmt: skip


def plan_allocation(
    scenario: Scenario,
    trial: Trial,
    estimate: np.ndarray | None = None,
    rng: np.random.Generator | np.random.SeedSequence | int | None = None,
    *,
    etas: np.ndarray | None = None,
    power: str = "waterfill",
    covariance: np.ndarray | None = None,
    confidence: float | None = None,
) -> Plan:
    """Plan Algorithm 4 at the estimated UE position (default: the truth) and deliver it.

    The gains of docs/model.md §5 are computed with the UE at the estimate and the beams at
    θ̂_0 (eq. 37), Algorithm 4 plans on them, and the plan is evaluated on the true gains with
    the same beams (docs/model.md §6.1).

    Parameters
    ----------
    scenario : Scenario
        The cell (its targets C_min, I_min and cap P_max).
    trial : Trial
        The true scene.
    estimate : (2,) array_like of float, m, optional
        Estimated UE position Q̂_UE, e.g. ``locate(...).position``; its range from the BS in
        [d_min / 10, 10 R], like ``draw_trial(distance=)``. Default the true position.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the posterior draws (with ``confidence``; the last positional
        argument, as in every irslc function that draws).
    etas : (K,) array_like of float ≥ 0, optional
        An η grid for Algorithm 4; None (default) evaluates every distinct η-split, which is
        exact (docs/model.md §6.4).
    power : "waterfill" | "uniform", default "waterfill"
        Algorithm 3's water-filling, or the least equal power per subset.
    covariance : (2, 2) array_like of float, m², optional
        Covariance of the estimate, positive semi-definite, e.g.
        ``Tracker.position_covariance``.
    confidence : float in (0, 1), optional
        Plan on the posterior N(estimate, covariance) so that both targets hold on the true
        gains with this probability (the least target margin whose plan delivers on the
        posterior draws, docs/model.md §10.4); needs ``covariance``.

    Returns
    -------
    Plan
        The sweep, both gains and what the plan delivers on the true gains.

    Raises
    ------
    InvalidInputError
        An ``estimate`` out of range or not finite, a ``covariance`` not 2 × 2 or not positive
        semi-definite, ``confidence`` outside (0, 1), only one of ``confidence`` and
        ``covariance``, or a bad argument of :func:`irslc.minimize_energy`.
    InvalidTypeError
        ``scenario``, ``trial`` or ``rng`` of the wrong type.
    """
    s = require("scenario", scenario, Scenario, "an irslc.Scenario")
    require("trial", trial, Trial, "an irslc.Trial")
    rng = as_rng(rng)
    if estimate is None:
        est = trial.ue_position
    else:
        est = finite_array("estimate", estimate, np.float64, (2,))
        # The believed UE is a UE like a drawn one: same range (its gains stay finite, and
        # at the BS itself it has no direction).
        check_ue_distance(s, "estimate", float(np.linalg.norm(est - np.array(s.bs_position_m))))
    believed = trial_at(s, trial, est)
    direction = believed.ue_angle
    planned = link_gains(s, believed, direction=direction)
    actual = link_gains(s, trial, direction=direction)
    m, coverage = 0.0, None
    if confidence is not None or covariance is not None:
        from irslc.tracking import check_confidence, plan_robust

        if covariance is not None:
            cov = finite_array("covariance", covariance, np.float64, (2, 2))
            if np.any(np.linalg.eigvalsh(0.5 * (cov + cov.T)) < 0):
                raise InvalidInputError(f"covariance: must be positive semi-definite, got {cov!r}")
        if confidence is not None:
            confidence = check_confidence("confidence", confidence)
        if confidence is None or covariance is None:
            missing = "confidence" if confidence is None else "covariance"
            raise InvalidInputError(
                f"{missing}: a plan on the posterior needs both confidence and covariance"
            )
        rp = plan_robust(s, trial, est, cov, confidence=confidence, rng=rng,
                         _gains=(planned, actual))  # fmt: skip
        m, coverage = rp.margin, rp.confidence
    sweep = minimize_energy(
        planned.sinr_com, planned.sinr_rad, etas=etas,
        c_min=s.c_min_bits * (1 + m), i_min=s.i_min_bits * (1 + m), p_max=s.p_max_w, power=power,
    )  # fmt: skip
    best = sweep.best
    if not best.feasible:
        return Plan(sweep, planned, actual, 0.0, 0.0, False, m, coverage)
    g, p = best.gamma, best.power
    rate = float(np.sum(np.log2(1 + p[g] * actual.sinr_com[g])))
    mi = float(np.sum(np.log2(1 + p[~g] * actual.sinr_rad[~g])))
    ok = rate >= s.c_min_bits * (1 - 1e-12) and mi >= s.i_min_bits * (1 - 1e-12)
    return Plan(sweep, planned, actual, rate, mi, bool(ok), m, coverage)
