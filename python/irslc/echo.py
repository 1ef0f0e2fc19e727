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
    """One sensing frame (or a batch of T frames) of docs/model.md §3.

    ``len(echo)`` is T (1 for a single frame) and ``echo[i]`` is frame i of a batch.

    Attributes
    ----------
    y : (N_c, M, N_R) or (T, N_c, M, N_R) complex128, √W
        Received echo y_{n,m} of eq. (8) with the slow-time Doppler of D1, plus the noise.
    x : (N_c, M, N_T) or (T, N_c, M, N_T) complex128, √W
        Transmit vectors x_{n,m} = √P_sense · w_n · s_{n,m}.
    noise_variance : float, W
        Per-sample noise power σ_R² (the scenario's ``sense_noise_variance_w``); 0 for a
        noise-free echo.
    beam : "steered" | "paper"
        The sensing beam (``paper``: eq. (50)).
    prior_direction : float or (T,) float64, rad
        The direction the steered beam points at, per frame (from the array axis).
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
        """True for a batch of T frames (``y.ndim == 4``), False for one frame."""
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
    """Transmit vectors x_{n,m} = √P_sense · w_n · s_{n,m} of one frame (docs/model.md §3).

    ``steered``: w_n = a_n(direction)/√N_T (the steering vector of eqs. 3–4) with QPSK symbols
    s drawn from ``rng``; ``paper``: the fixed vector of eq. (50), (1/√M) e^{−jπ(t−1)}, with
    s ≡ 1.

    Parameters
    ----------
    scenario : Scenario
        The cell (N_c, M, N_T, P_sense).
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the QPSK symbols (the paper beam draws nothing).
    beam : "steered" | "paper", optional
        Default ``scenario.beam``.
    direction : float, rad, optional
        Where the steered beam points (from the array axis); required for ``"steered"``.

    Returns
    -------
    (N_c, M, N_T) complex128 ndarray, √W
        x_{n,m} per sensing subcarrier n, symbol m and transmit antenna.

    Raises
    ------
    InvalidInputError
        An unknown ``beam``, a non-finite ``direction``, or no ``direction`` for the steered
        beam.
    InvalidTypeError
        ``scenario``, ``rng`` or ``direction`` of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> irslc.transmit_block(s, 0, direction=1.0).shape  # (N_c, M, N_T)
    (10, 10, 8)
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
    """Echoes of many trials at once (docs/model.md §3, eq. (8) with D1).

    The noise-free part F(p) h runs in Rust (parallel, GIL released, interruptible with
    Ctrl-C); the transmit blocks, then the noise CN(0, σ_R²), are drawn from ``rng`` in
    NumPy, trial after trial.

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trials : sequence of T Trial
        The scenes (from :func:`irslc.draw_trials`), each with the scenario's K.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the data symbols and the noise.
    beam : "steered" | "paper", optional
        Default ``scenario.beam``.
    prior_directions : sequence of T float, rad, optional
        Where each frame's steered beam points; default each true UE angle plus
        ``scenario.beam_offset_deg``.
    noise : bool, default True
        False gives the exact noise-free echoes (``noise_variance`` 0).
    progress : bool, default False
        A tqdm bar over the frames (the Rust part then runs in chunks; the same echoes, bit for
        bit, for the same ``rng``).

    Returns
    -------
    Echo
        The batched echo: ``y`` (T, N_c, M, N_R), ``x`` (T, N_c, M, N_T), ``prior_direction``
        (T,).

    Raises
    ------
    InvalidInputError
        A trial with another K than the scenario, ``prior_directions`` of the wrong length or
        not finite, an unknown ``beam``.
    InvalidTypeError
        A single :class:`Trial` (use :func:`simulate_echo`), a non-Trial entry, or a wrong
        ``scenario``, ``rng`` or ``noise`` type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> echo = irslc.simulate_echoes(s, irslc.draw_trials(s, 3, 1), 2)
    >>> len(echo), echo.y.shape
    (3, (3, 10, 10, 8))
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
    parts = [
        _core.echo_batch(frame, x[sl], p[sl], np.ascontiguousarray(h[sl]))
        for sl in batch_slices(len(trials), progress, "echoes")
    ]
    y = parts[0] if len(parts) == 1 else np.concatenate(parts)  # one part: no copy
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
    """The echo of one trial (docs/model.md §3, eq. (8) with the slow-time Doppler of D1).

    y_{n,m} = Σ_k α_k e^{−j2π(f_n − f_d)τ_k} e^{+j2π f_d (m−1) T_sym} b_n(θ_k) a_n^H(φ) x_{n,m}
    + n_{n,m}, with n ~ CN(0, σ_R² I).

    Parameters
    ----------
    scenario : Scenario
        The cell.
    trial : Trial
        The scene (from :func:`irslc.draw_trial`), with the scenario's K.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the data symbols and the noise.
    beam : "steered" | "paper", optional
        Default ``scenario.beam``.
    prior_direction : float, rad, optional
        Where the steered beam points; default the true UE angle plus
        ``scenario.beam_offset_deg`` (a prior a few degrees off, as a tracker would give).
    noise : bool, default True
        False gives the exact noise-free echo F(p) h.

    Returns
    -------
    Echo
        One frame: ``y`` (N_c, M, N_R), ``x`` (N_c, M, N_T), ``noise_variance`` (W).

    Raises
    ------
    InvalidInputError
        A trial with another K than the scenario, a non-finite ``prior_direction``, an unknown
        ``beam``.
    InvalidTypeError
        ``scenario``, ``trial``, ``rng`` or ``noise`` of the wrong type.

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> echo = irslc.simulate_echo(s, irslc.draw_trial(s, 1), 2)
    >>> echo.y.shape, echo.x.shape, echo.noise_variance
    ((10, 10, 8), (10, 10, 8), 1e-14)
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
