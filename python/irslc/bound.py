"""The Cramér–Rao bound of the location problem (docs/model.md §4)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from irslc import _core
from irslc._util import (
    InvalidInputError,
    batch_slices,
    brief_repr,
    check_bool,
    check_list,
    from_core,
    require,
)
from irslc.echo import Echo
from irslc.scenario import Scenario
from irslc.trial import Trial


@dataclass(frozen=True, eq=False)
class Bound:
    """The CRLB of one frame, or of T frames (then every field has a leading axis of T).

    The bounds are the square roots of diagonal entries of FIM⁻¹ (docs/model.md §4, *Bound*);
    a singular FIM gives an honest inf.

    Attributes
    ----------
    peb : float or (T,) float64, m
        Position error bound sqrt(tr[FIM⁻¹]_Q) over Q_UE = (x_UE, y_UE).
    speed : float or (T,) float64, m/s
        Bound on the radial speed v_UE.
    aoa : float or (T,) float64, rad
        Bound on the UE's angle of arrival θ_0 = φ.
    fim : (d, d) or (T, d, d) float64
        The Fisher information over the d = 3 + 2K + 2(K + 1) real unknowns
        (x_UE, y_UE, v_UE, θ_1..θ_K, cτ_1..cτ_K, Re h, Im h), in the units of each unknown.
    """

    peb: Any
    speed: Any
    aoa: Any
    fim: np.ndarray

    def __repr__(self) -> str:
        return brief_repr(self, "peb", "speed", "aoa", "fim")


def _one(
    scenario: Scenario, trial: Trial, x: np.ndarray, noise_variance: float, name: str
) -> _core.Bound:
    if trial.n_scatterers != scenario.n_scatterers:
        raise InvalidInputError(
            f"{name}: has K = {trial.n_scatterers}, scenario has K = {scenario.n_scatterers}"
        )
    var = noise_variance if noise_variance > 0 else scenario.sense_noise_variance_w
    return _core.crlb(
        scenario.frame(), np.ascontiguousarray(x), trial.state_vector(),
        trial.equivalent_gains(scenario), float(var),
    )  # fmt: skip


def crlb(
    scenario: Scenario, trial: Trial | Sequence[Trial], echo: Echo, *, progress: bool = False
) -> Bound:
    """The deterministic CRLB at the trial's true state for the echo's transmit block.

    FIM = (2/σ²) Re(J_ηᴴ J_η) over all real unknowns η = (Q_UE, v_UE, θ_k, cτ_k, Re h, Im h),
    with J the analytic Jacobian of the echo model y = F(p) h of docs/model.md §4 (with the
    slow-time Doppler D1 and the parametric IDR paths D2) and σ² the echo's per-sample noise variance σ_R² (the scenario's
    ``sense_noise_variance_w`` when the echo is noise-free).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trial : Trial or sequence of T Trial
        The true scene, or T scenes (then ``echo`` is the batched :class:`Echo` of those trials,
        e.g. from :func:`irslc.simulate_echoes`).
    echo : Echo
        The frame's echo: its transmit block ``x`` (N_c, M, N_T) and noise variance (W), or the
        batched echo of the T trials.
    progress : bool, default False
        A tqdm bar over the T trials (a batch only).

    Returns
    -------
    Bound
        The bounds of the frame; for T trials every field has a leading axis of T.

    Raises
    ------
    InvalidInputError
        A trial with another K than the scenario, a batched echo for one trial (or one frame for
        a list of trials), a length mismatch, or a state, gains or noise variance whose FIM
        overflows (named ``p:``, ``h:``, ``noise_variance:``).
    InvalidTypeError
        ``scenario``, ``trial`` or ``echo`` of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> trial = irslc.draw_trial(s, 1)
    >>> b = irslc.crlb(s, trial, irslc.simulate_echo(s, trial, 2))
    >>> b.fim.shape  # 3 + 2K + 2(K + 1) unknowns, K = 2
    (13, 13)
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    require("echo", echo, Echo, "an irslc.Echo")
    check_bool("progress", progress)
    if isinstance(trial, Trial):
        if echo.batched:
            raise InvalidInputError(
                "echo: a batched Echo for one trial; pass one frame, or a list of trials"
            )
        return from_core(Bound, _one(scenario, trial, echo.x, echo.noise_variance, "trial"))
    trials = check_list("trial", trial, "irslc.Trial")
    for i, t in enumerate(trials):  # the trials first: a bad one is named before the echo
        require(f"trial[{i}]", t, Trial, "an irslc.Trial")
    if not echo.batched:
        raise InvalidInputError(
            "trial: a list of trials for one frame; pass their batched Echo (simulate_echoes)"
        )
    if len(trials) != len(echo):
        raise InvalidInputError(f"trial: {len(trials)} trials for a batch of {len(echo)} echoes")
    rows = [
        _one(scenario, trials[i], echo.x[i], echo.noise_variance, f"trial[{i}]")
        for sl in batch_slices(len(trials), progress, "CRLB", chunk=1)
        for i in range(sl.start, sl.stop)
    ]
    d = 3 + 2 * scenario.n_scatterers + 2 * (scenario.n_scatterers + 1)
    return Bound(
        peb=np.array([r.peb for r in rows], dtype=float),
        speed=np.array([r.speed for r in rows], dtype=float),
        aoa=np.array([r.aoa for r in rows], dtype=float),
        fim=np.array([r.fim for r in rows], dtype=float).reshape(len(rows), d, d),
    )
