"""Type stubs of the compiled core ``irslc._core`` (Rust, pyo3). Private: use the ``irslc`` API.

Every function raises InvalidInputError (a ValueError) whose message starts with the argument at
fault, InvalidTypeError (also a TypeError) for an argument of the wrong type; arrays must be
C-contiguous float64 / complex128 / bool numpy arrays of the stated dimension (no conversion:
e.g. "sinr_com: expected a float64 array, got float32"; the Python facade converts); integers
must be >= 0 and fit 64 bits (docs/model.md §7).
"""

from typing import Any

import numpy as np
from numpy.typing import NDArray

__version__: str
MAX_DRAWS: int
METHODS: tuple[str, ...]  # the estimators of locate_batch

class InvalidInputError(ValueError): ...
class InvalidTypeError(InvalidInputError, TypeError): ...

class Frame:
    def __init__(
        self,
        *,
        carrier_hz: float,
        subcarrier_spacing_hz: float,
        n_sub: int,
        n_sym: int,
        n_tx: int,
        n_rx: int,
        symbol_time_s: float,
        spacing_m: float,
        c: float,
        origin: tuple[float, float] = (0.0, 0.0),
        axis: tuple[float, float] = (1.0, 0.0),
    ) -> None: ...
    @property
    def shape(self) -> tuple[int, int, int, int]: ...

class InitParams:
    def __init__(
        self,
        *,
        d_min: float,
        d_max: float,
        angle_min: float,
        angle_max: float,
        v_min: float,
        v_max: float,
        extra_length: float,
        d_step: float = 0.5,
        angle_step: float = ...,
        n_v: int = 5,
        n_starts: int = 3,
    ) -> None: ...

# --- echo model (rust/python/echo.rs) ---
def columns(
    frame: Frame, x: NDArray[np.complex128], p: NDArray[np.float64]
) -> NDArray[np.complex128]: ...
def columns_and_jacobian(
    frame: Frame, x: NDArray[np.complex128], p: NDArray[np.float64], h: NDArray[np.complex128]
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]: ...
def echo_batch(
    frame: Frame, x: NDArray[np.complex128], p: NDArray[np.float64], h: NDArray[np.complex128]
) -> NDArray[np.complex128]: ...

class _Result:
    """A frozen result object: its attributes carry the field names of the Python dataclass
    named in its docstring (read by ``irslc._util.from_core``)."""

    def __getattr__(self, name: str) -> Any: ...

# --- location (rust/python/locate.rs) ---
class Fit(_Result):
    """The fields of irslc.localization.Location but aoa, method and mode."""

class Estimates(_Result):
    """The fields of irslc.localization.LocationBatch but method; aoa None for "proposed"."""

class Bound(_Result):
    """The fields of irslc.bound.Bound (peb, speed, aoa, fim) of one frame."""

def locate_batch(
    frame: Frame,
    y: NDArray[np.complex128],
    x: NDArray[np.complex128],
    method: str,
    n_paths: int,
    init: InitParams | None = None,
    priors: NDArray[np.float64] | None = None,
    max_iter: int = 200,
    tol: float = 1e-12,
    smoothing: bool | None = None,
    noise_variance: float | None = None,
) -> Estimates: ...
def fit_state(
    frame: Frame,
    y: NDArray[np.complex128],
    x: NDArray[np.complex128],
    p0: NDArray[np.float64],
    max_iter: int = 200,
    tol: float = 1e-12,
    region: tuple[float, float, float, float] | None = None,
    max_excess_length: float | None = None,
    exchanges: bool = False,
) -> Fit: ...
def crlb(
    frame: Frame,
    x: NDArray[np.complex128],
    p: NDArray[np.float64],
    h: NDArray[np.complex128],
    noise_variance: float,
) -> Bound: ...

# --- allocation (rust/python/alloc.rs) ---
class Allocation(_Result):
    """The fields of irslc.allocation.Allocation (and n_com)."""

class Sweep(_Result):
    """The fields of irslc.allocation.Sweep; best is an Allocation."""

class Raca(_Result):
    """The fields of irslc.allocation.Raca; allocation an Allocation or None, sweep a Sweep."""

class DualBound(_Result):
    """The fields of irslc.allocation.DualBound (and evaluations, candidates)."""

class SubsetPower(_Result):
    """One subset's power: power, level, total, achieved, target, feasible, shortfall,
    iterations (rust/alloc/waterfill.rs SubsetPower)."""

class Problem:
    """Problem (41), checked once (docs/model.md §6.1)."""

    def __init__(
        self,
        sinr_com: NDArray[np.float64],
        sinr_rad: NDArray[np.float64],
        c_min: float,
        i_min: float,
        p_max: float,
    ) -> None: ...
    def allocate(
        self,
        power: str,
        *,
        gamma: NDArray[np.bool_] | None = None,
        eta: float | None = None,
        n_com: int | None = None,
        seed: int | None = None,
    ) -> Allocation:
        """Exactly one of gamma, eta and n_com (a random split drawn from seed)."""
    def sweep(self, power: str, etas: NDArray[np.float64] | None = None) -> Sweep: ...
    def raca(
        self,
        name: str,
        etas: NDArray[np.float64] | None = None,
        draws: int = 1000,
        seed: int = 0,
    ) -> Raca: ...
    def dual_bound(self) -> DualBound: ...

def alloc_subset(
    g: NDArray[np.float64], target: float, p_max: float, method: str = "exact"
) -> SubsetPower: ...

# --- the tracker's EKF (rust/python/track.rs) ---
class EkfConfig:
    def __init__(
        self,
        *,
        bs: tuple[float, float],
        gate: float,
        gate_inflation: float,
        bias_length: float,
        maneuver: tuple[float, float] | None = None,
    ) -> None: ...

class EkfStep:
    @property
    def state(self) -> NDArray[np.float64]: ...
    @property
    def covariance(self) -> NDArray[np.float64]: ...
    @property
    def nis(self) -> float: ...
    @property
    def kappa(self) -> float: ...
    @property
    def status(self) -> str: ...

def ekf_predict(
    state: NDArray[np.float64], covariance: NDArray[np.float64], dt: float, q: float
) -> EkfStep: ...
def ekf_update(
    state: NDArray[np.float64],
    covariance: NDArray[np.float64],
    z: NDArray[np.float64],
    r: NDArray[np.float64],
    config: EkfConfig,
) -> EkfStep: ...
def gains_at(
    dcos: NDArray[np.float64],
    range: NDArray[np.float64],
    beta: NDArray[np.float64],
    kappa: NDArray[np.float64],
    idr_power: NDArray[np.float64],
    scattered: NDArray[np.complex128],
    *,
    n_tx: int,
    n_rx: float,
    sense_noise: float,
    los: tuple[float, float],
    com_noise: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def plan_rates(
    gamma: NDArray[np.bool_],
    power: NDArray[np.float64],
    sinr_com: NDArray[np.float64],
    sinr_rad: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
