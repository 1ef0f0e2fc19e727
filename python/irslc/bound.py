"""The Cramér–Rao bound of the location problem (docs/model.md §4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from irslc import _core
from irslc._util import InvalidInputError, require
from irslc.echo import Echo
from irslc.scenario import Scenario
from irslc.trial import Trial


@dataclass(frozen=True, eq=False)
class Bound:
    """Attributes:
    peb: position error bound sqrt(tr[FIM⁻¹]_Q) (m).
    speed: speed bound (m/s).
    aoa: AoA θ_0 bound (rad).
    fim: the Fisher information over η = (p, Re h, Im h).
    """

    peb: float
    speed: float
    aoa: float
    fim: np.ndarray


def crlb(scenario: Scenario, trial: Trial, echo: Echo) -> Bound:
    """The deterministic CRLB at the trial's true state for the echo's transmit block.

    FIM = (2/σ²) Re(J_ηᴴ J_η) over all real unknowns η = (Q_UE, v_UE, θ_k, cτ_k, Re h, Im h),
    σ² = σ_R² Δf (the scenario's noise when the echo is noise-free).
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    require("trial", trial, Trial, "an irslc.Trial")
    require("echo", echo, Echo, "an irslc.Echo")
    if echo.batched:
        raise InvalidInputError("echo: a batched Echo; pass one frame")
    var = echo.noise_variance if echo.noise_variance > 0 else scenario.sense_noise_variance_w
    if trial.n_scatterers != scenario.n_scatterers:
        raise InvalidInputError(
            f"trial: has K = {trial.n_scatterers}, scenario has K = {scenario.n_scatterers}"
        )
    peb, speed, aoa, fim = _core.crlb(
        scenario.frame(), np.ascontiguousarray(echo.x), trial.state_vector(),
        trial.equivalent_gains(scenario), float(var),
    )  # fmt: skip
    return Bound(peb=peb, speed=speed, aoa=aoa, fim=fim)
