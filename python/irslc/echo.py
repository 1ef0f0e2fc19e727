"""The sensing echo (docs/model.md §3, eq. (8) with the slow-time Doppler of D1).

``y = F(p) h + n`` per frame, built by the Rust kernel; the data layout is ``(N_c, M, N_R)``
(subcarrier, OFDM symbol, receive antenna), with a leading trial axis for batches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from irslc import _core
from irslc._util import (
    InvalidInputError,
    InvalidTypeError,
    as_rng,
    batch_slices,
    brief_repr,
    check_bool,
    check_choice,
    check_list,
    check_scalar,
    require,
)
from irslc.geometry import steering, subcarrier_frequencies
from irslc.scenario import BEAMS, Scenario
from irslc.trial import Trial


@dataclass(frozen=True, eq=False)
class Echo:
    """One sensing frame (or a batch of T frames).

    Attributes:
        y: received echo, complex128 (N_c, M, N_R), or (T, N_c, M, N_R).
        x: transmit vectors x_{n,m}, complex128 (N_c, M, N_T), or (T, N_c, M, N_T).
        noise_variance: per-sample noise power σ_R² Δf (W); 0 for a noise-free echo.
        beam: the sensing beam, "steered" or "paper".
        prior_direction: the direction the steered beam points at (rad), per frame.
    """

    y: np.ndarray
    x: np.ndarray
    noise_variance: float
    beam: str
    prior_direction: float | np.ndarray

    def __repr__(self) -> str:
        return brief_repr(self, "y", "x", "noise_variance", "beam")

    @property
    def batched(self) -> bool:
        return self.y.ndim == 4

    def __len__(self) -> int:
        return self.y.shape[0] if self.batched else 1

    def __getitem__(self, i: int) -> Echo:
        if not self.batched:
            raise InvalidTypeError("i: a single-frame Echo cannot be indexed")
        return Echo(
            self.y[i],
            self.x[i],
            self.noise_variance,
            self.beam,
            float(np.asarray(self.prior_direction)[i]),
        )


def transmit_block(
    scenario: Scenario,
    rng: np.random.Generator | int | None = None,
    *,
    beam: str | None = None,
    direction: float | None = None,
) -> np.ndarray:
    """Transmit vectors x_{n,m} = √P_sense · w_n · s_{n,m}, shape (N_c, M, N_T) (docs/model.md §3).

    ``steered``: w_n = a_n(direction)/√N_T with QPSK symbols s drawn from ``rng``;
    ``paper``: the fixed vector of eq. (50), (1/√M) e^{−jπ(t−1)}, with s ≡ 1.
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    beam = scenario.beam if beam is None else check_choice("beam", beam, BEAMS)
    rng = as_rng(rng)
    if direction is not None:
        direction = check_scalar("direction", direction)
    nc, m, nt = scenario.n_sense_subcarriers, scenario.n_symbols, scenario.n_tx
    amp = np.sqrt(scenario.sensing_power_w)
    if beam == "paper":
        w = np.exp(-1j * np.pi * np.arange(nt)) / np.sqrt(m)
        return np.ascontiguousarray(np.broadcast_to(amp * w, (nc, m, nt)), dtype=np.complex128)
    if direction is None:
        raise InvalidInputError("direction: the steered beam needs a direction (rad)")
    w = steering(scenario, nt, direction, subcarrier_frequencies(scenario)) / np.sqrt(nt)
    s = np.exp(1j * (np.pi / 4 + np.pi / 2 * rng.integers(0, 4, size=(nc, m))))
    return np.ascontiguousarray(amp * w[:, None, :] * s[:, :, None])


def _prior(scenario: Scenario, trial: Trial, prior_direction: float | None, name: str) -> float:
    if prior_direction is None:
        default: float = trial.ue_angle + np.radians(scenario.beam_offset_deg)
        return default
    return check_scalar(name, prior_direction)


def simulate_echoes(
    scenario: Scenario,
    trials: Sequence[Trial],
    rng: np.random.Generator | int | None = None,
    *,
    beam: str | None = None,
    prior_directions: Sequence[float] | None = None,
    noise: bool = True,
    progress: bool = False,
) -> Echo:
    """Echoes of many trials at once: the noise-free part runs in Rust (parallel, GIL released).

    Returns a batched :class:`Echo` with ``y`` of shape (T, N_c, M, N_R). ``progress=True``
    shows a tqdm bar over the frames (the Rust part then runs in chunks; the same echoes, bit
    for bit, for the same ``rng``). The other arguments are those of :func:`simulate_echo`,
    one entry per trial.
    """
    require("scenario", scenario, Scenario, "an irslc.Scenario")
    rng = as_rng(rng)
    beam = scenario.beam if beam is None else check_choice("beam", beam, BEAMS)
    noise = check_bool("noise", noise)
    if isinstance(trials, Trial):
        raise InvalidTypeError(
            "trials: expected a sequence of irslc.Trial; for one, use simulate_echo"
        )
    trials = check_list("trials", trials, "irslc.Trial")
    if prior_directions is not None:
        prior_directions = check_list("prior_directions", prior_directions, "angles (rad)")
    if prior_directions is not None and len(prior_directions) != len(trials):
        raise InvalidInputError(
            f"prior_directions: expected {len(trials)} values, got {len(prior_directions)}"
        )
    k = scenario.n_scatterers
    for i, t in enumerate(trials):
        require(f"trials[{i}]", t, Trial, "an irslc.Trial")
        if t.n_scatterers != k:
            raise InvalidInputError(f"trials[{i}]: has K = {t.n_scatterers}, scenario has K = {k}")
    priors = np.array(
        [
            _prior(
                scenario,
                t,
                None if prior_directions is None else prior_directions[i],
                f"prior_directions[{i}]",
            )
            for i, t in enumerate(trials)
        ]
    )
    x = (
        np.stack([transmit_block(scenario, rng, beam=beam, direction=d) for d in priors])
        if trials
        else np.zeros((0, scenario.n_sense_subcarriers, scenario.n_symbols, scenario.n_tx), complex)
    )
    p = np.array([t.state_vector() for t in trials], dtype=np.float64)
    p = p.reshape(len(trials), 3 + 2 * k)
    h = np.array([t.equivalent_gains(scenario) for t in trials], dtype=np.complex128)
    h = h.reshape(len(trials), k + 1)
    frame, x = scenario.frame(), np.ascontiguousarray(x)
    y = np.concatenate([
        _core.echo_batch(frame, x[sl], p[sl], np.ascontiguousarray(h[sl]))
        for sl in batch_slices(len(trials), progress, "echoes")
    ])  # fmt: skip
    var = scenario.sense_noise_variance_w if noise else 0.0
    if noise:
        y = y + np.sqrt(var / 2) * (
            rng.standard_normal(y.shape) + 1j * rng.standard_normal(y.shape)
        )
    return Echo(y=y, x=x, noise_variance=var, beam=beam, prior_direction=priors)


def simulate_echo(
    scenario: Scenario,
    trial: Trial,
    rng: np.random.Generator | int | None = None,
    *,
    beam: str | None = None,
    prior_direction: float | None = None,
    noise: bool = True,
) -> Echo:
    """The echo of one trial: ``y`` (N_c, M, N_R), ``x`` (N_c, M, N_T), noise variance (W).

    Args:
        scenario: the cell.
        trial: the scene (from :func:`irslc.draw_trial`).
        rng: None, a seed, a SeedSequence or a Generator (SPEC 7) for the data symbols and the
            noise.
        beam: "steered" (default: ``scenario.beam``) or "paper".
        prior_direction: where the steered beam points (rad); default: the true UE angle plus
            ``scenario.beam_offset_deg`` (a prior a few degrees off, as a tracker would give).
        noise: False gives the exact noise-free echo F(p) h.
    """
    require("trial", trial, Trial, "an irslc.Trial")
    if prior_direction is not None:
        prior_direction = check_scalar("prior_direction", prior_direction)
    batch = simulate_echoes(
        scenario,
        [trial],
        rng,
        beam=beam,
        prior_directions=None if prior_direction is None else [prior_direction],
        noise=noise,
    )
    return batch[0]
