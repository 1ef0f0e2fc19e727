"""The Cramér–Rao bound of the location problem (docs/model.md §4)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from irslc import _core
from irslc._util import InvalidInputError, brief_repr, check_list, from_core, require
from irslc.echo import Echo
from irslc.scenario import Scenario
from irslc.trial import Trial


@dataclass(frozen=True, eq=False)
class Bound:
    """The CRLB of one frame, or of T frames (then every field has a leading axis of T).

    Attributes:
        peb: position error bound sqrt(tr[FIM⁻¹]_Q) (m); (T,) for a batch.
        speed: speed bound (m/s); (T,) for a batch.
        aoa: AoA θ_0 bound (rad); (T,) for a batch.
        fim: the Fisher information over η = (p, Re h, Im h); (T, d, d) for a batch.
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


def crlb(scenario: Scenario, trial: Trial | Sequence[Trial], echo: Echo) -> Bound:
    """The deterministic CRLB at the trial's true state for the echo's transmit block.

    FIM = (2/σ²) Re(J_ηᴴ J_η) over all real unknowns η = (Q_UE, v_UE, θ_k, cτ_k, Re h, Im h),
    σ² = σ_R² Δf (the scenario's noise when the echo is noise-free).

    Args:
        scenario: the cell.
        trial: one :class:`Trial`, or a sequence of T trials (then ``echo`` is the batched
            :class:`Echo` of those trials, e.g. from :func:`irslc.simulate_echoes`).
        echo: the frame's echo (its transmit block ``x`` and noise variance).

    Returns:
        :class:`Bound`; for T trials every field has a leading axis of T.
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    require("echo", echo, Echo, "an irslc.Echo")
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
    rows = []
    for i, t in enumerate(trials):
        rows.append(_one(scenario, t, echo.x[i], echo.noise_variance, f"trial[{i}]"))
    d = 3 + 2 * scenario.n_scatterers + 2 * (scenario.n_scatterers + 1)
    return Bound(
        peb=np.array([r.peb for r in rows], dtype=float),
        speed=np.array([r.speed for r in rows], dtype=float),
        aoa=np.array([r.aoa for r in rows], dtype=float),
        fim=np.array([r.fim for r in rows], dtype=float).reshape(len(rows), d, d),
    )
