"""Joint subcarrier and power allocation (paper Section IV, Algorithms 2–4; docs/model.md §6).

Problem (41)::

    min_{γ, P}  Σ_n P_n
    s.t.  C = Σ_n γ_n log2(1 + P_n SINR_com,n)       ≥ C_min
          I = Σ_n (1 − γ_n) log2(1 + P_n SINR_rad,n)  ≥ I_min
          0 ≤ P_n ≤ P_max,  γ_n ∈ {0, 1}

SINRs are per unit transmit power (1/W), powers in W, rates and mutual information in bit/s/Hz
summed over subcarriers. The numerics run in the Rust core (``irslc._core.Problem``) with the
GIL released; this module only converts inputs and copies the core's results, field by field
under the same names, into frozen dataclasses.

Infeasibility is a status, never an exception: an allocation that cannot meet a target is
returned with ``feasible=False``, the failing constraint(s) in ``failed`` and the shortfall in
bits; its powers are the best effort (P_max on every subset subcarrier that can use it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from irslc import _core
from irslc._util import (
    InvalidInputError,
    InvalidTypeError,
    as_rng,
    brief_repr,
    check_choice,
    check_int,
    check_scalar,
    finite_array,
    from_core,
    import_pandas,
)

SUBCARRIER_RULES = ("sinr", "random")
POWER_METHODS = ("waterfill", "uniform")
RACA_NAMES = ("RACA1", "RACA2", "RACA3")


# ---------------------------------------------------------------------------------------------
# Results


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Allocation:
    """One joint allocation (γ, P) and what it delivers.

    Attributes
    ----------
    gamma : (N,) bool
        True = communication subcarrier, False = sensing.
    power : (N,) float64, W
        Power per subcarrier, each in [0, P_max].
    p_com, p_rad, total : float, W
        Σ P over the communication subset, the sensing subset, and both.
    rate : float, bit/s/Hz
        C = Σ γ_n log2(1 + P_n SINR_com,n).
    mutual_information : float, bit/s/Hz
        I = Σ (1 − γ_n) log2(1 + P_n SINR_rad,n).
    feasible : bool
        Both targets met (to a relative 1e-13) with every power in [0, P_max].
    failed : None | "communication" | "sensing" | "both"
        Which constraint cannot be met on this split.
    shortfall_com, shortfall_rad : float, bits
        max(0, target − Σ log2(1 + P_max SINR)) of each subset: 0 when that subset is feasible.
    water_level_com, water_level_rad : float, W
        The water level λ of each subset (P_n = clip(λ − 1/SINR_n, 0, P_max)); for uniform power
        the common power; 0 for a zero target; +inf when the subset is infeasible.
    eta : float or None
        The η of Algorithm 2 that made the split, if any.
    """

    gamma: np.ndarray
    power: np.ndarray
    p_com: float
    p_rad: float
    total: float
    rate: float
    mutual_information: float
    feasible: bool
    failed: str | None
    shortfall_com: float
    shortfall_rad: float
    water_level_com: float
    water_level_rad: float
    eta: float | None = None

    @property
    def shortfall(self) -> dict[str, float]:
        """Shortfall per constraint, bits: ``{"communication": ..., "sensing": ...}``."""
        return {"communication": self.shortfall_com, "sensing": self.shortfall_rad}

    @property
    def n_com(self) -> int:
        """Number of communication subcarriers."""
        return int(np.count_nonzero(self.gamma))

    @property
    def status(self) -> str:
        """``"feasible"`` (both targets met) or ``"infeasible"`` (see ``failed``)."""
        return "feasible" if self.feasible else "infeasible"

    @property
    def message(self) -> str:
        """A one-line account of ``status``."""
        if self.feasible:
            return f"both targets met with {self.total:.4g} W on {self.gamma.size} subcarriers"
        return (
            f"{self.failed} target not met: short by {self.shortfall_com:.4g} bit (communication)"
            f" and {self.shortfall_rad:.4g} bit (sensing)"
        )

    def __repr__(self) -> str:
        return brief_repr(self, "feasible", "total", "rate", "mutual_information", "eta",
                          n_com=self.n_com, n=self.gamma.size, failed=self.failed)  # fmt: skip


@dataclass(frozen=True, eq=False)
class Sweep:
    """The η sweep of Algorithm 4.

    A point is one η of a user's grid, or (the default, exact sweep) one of the at most N + 1
    distinct splits that Algorithm 2 can produce (docs/model.md §6.4), ordered by η.

    Attributes
    ----------
    etas : (K,) float64
        The grid as given; for the exact sweep, a representative η inside each split's interval.
    eta_lo, eta_hi : (K,) float64
        Every η in the closed interval [eta_lo, eta_hi] gives the same split as ``etas`` (eta_hi
        may be +inf).
    n_com, n_rad : (K,) int64
        Subcarriers in each subset at each η.
    p_com, p_rad, total : (K,) float64, W
        Power of each subset and their sum; NaN where that subset (for ``total``: either) is
        infeasible, so an infeasible η never shows a misleadingly low power.
    feasible : (K,) bool
        Both targets met at that η.
    shortfall : (K,) float64, bits
        Sum of both shortfalls at each η (0 where feasible).
    best_index : int or None
        Index of the feasible η of least total power (the first on ties); None if none is.
    best_eta : float or None
        The η of the best point (for the exact sweep, a representative of ``best_eta_interval``).
    best_eta_interval : (float, float) or None
        The closed η interval [lo, hi] that gives the best split: η* is any value in it.
    best : Allocation
        The allocation at ``best_eta``; never None: when no η is feasible, the allocation at the
        η of least ``shortfall`` (the first on ties), with ``feasible=False`` (``status``
        ``"infeasible"``).
    status : "optimal" | "infeasible"
        ``"optimal"``: ``best`` is the feasible point of least total power (over every distinct
        split for the exact sweep, else over the grid); ``"infeasible"``: no η meets both targets.
    message : str
        A one-line account of ``status``.
    """

    etas: np.ndarray
    eta_lo: np.ndarray
    eta_hi: np.ndarray
    n_com: np.ndarray
    n_rad: np.ndarray
    p_com: np.ndarray
    p_rad: np.ndarray
    total: np.ndarray
    feasible: np.ndarray
    shortfall: np.ndarray
    best_index: int | None
    best_eta: float | None
    best_eta_interval: tuple[float, float] | None
    best: Allocation

    @property
    def status(self) -> str:
        """``"optimal"`` if ``best`` is feasible, else ``"infeasible"`` (no η meets both targets)."""
        return "optimal" if self.best.feasible else "infeasible"

    @property
    def message(self) -> str:
        """A one-line account of ``status``: η*'s interval and power, or the least shortfall."""
        if self.best_index is None or self.best_eta_interval is None:
            return (
                f"no η of {self.etas.size} meets both targets; best is the least shortfall,"
                f" {float(np.min(self.shortfall)):.4g} bit at η = {self.best.eta:.4g}"
            )
        lo, hi = self.best_eta_interval
        return (
            f"η* in [{lo:.4g}, {hi:.4g}]: {self.best.total:.4g} W, least of {self.etas.size} points"
        )

    def __repr__(self) -> str:
        return brief_repr(self, "status", "best_eta_interval", "etas", total=self.best.total,
                          feasible=int(np.count_nonzero(self.feasible)))  # fmt: skip

    def to_frame(self) -> Any:
        """One row per η point as a pandas DataFrame.

        pandas is an optional dependency (``pip install pandas``).

        Returns
        -------
        pandas.DataFrame
            K rows, columns ``eta, eta_lo, eta_hi, n_com, n_rad, p_com, p_rad, total, feasible,
            shortfall, best`` (units as in the Attributes; ``best`` is True on the row of
            ``best_index``, on no row when nothing is feasible).

        Raises
        ------
        ImportError
            pandas is not installed (the message says how to install it).
        """
        pd = import_pandas("Sweep.to_frame")
        cols = ("etas", "eta_lo", "eta_hi", "n_com", "n_rad", "p_com", "p_rad", "total",
                "feasible", "shortfall")  # fmt: skip
        frame = pd.DataFrame(
            {"eta" if c == "etas" else c: np.asarray(getattr(self, c)) for c in cols}
        )
        frame["best"] = np.arange(self.etas.size) == (
            -1 if self.best_index is None else self.best_index
        )
        return frame


@dataclass(frozen=True, eq=False)
class Raca:
    """One baseline of the paper's Fig. 7 (docs/model.md §6.6).

    Attributes
    ----------
    name : "RACA1" | "RACA2" | "RACA3"
        Which baseline.
    median_total : float, W
        RACA1: the total at its own best η (NaN if no η is feasible). RACA2/3: the median total
        over all random draws, an infeasible draw counting as +inf (mean of the two middle ones
        for an even count; +inf when at least half the draws fail). Counting the failures keeps
        RACA2 and RACA3 paired on the same draws (docs/model.md §6.6).
    infeasible_share : float in [0, 1]
        RACA2/3: the share of draws that are infeasible; RACA1: 0 or 1.
    totals : (D,) float64, W
        Total power per draw (the best effort for infeasible draws); RACA1: one entry (NaN if
        no η is feasible).
    feasible : (D,) bool
        Whether each draw meets both targets.
    n_com : int
        Communication subcarriers: RACA1 at its best η; RACA2/3 the count of the proposed
        method's best split (every draw keeps it; only which ones differs).
    eta : float or None
        RACA1: its own best η; RACA2/3: the proposed method's best η that fixed ``n_com``.
    allocation : Allocation or None
        RACA1: the allocation at its best η; RACA2/3: the draw at the lower median (None if
        that draw is infeasible).
    sweep : Sweep
        RACA1: its own sweep (uniform power); RACA2/3: the proposed method's sweep.
    """

    name: str
    median_total: float
    infeasible_share: float
    totals: np.ndarray
    feasible: np.ndarray
    n_com: int
    eta: float | None
    allocation: Allocation | None
    sweep: Sweep

    def __repr__(self) -> str:
        return brief_repr(self, "name", "median_total", "infeasible_share", "n_com", "eta",
                          draws=int(self.totals.size))  # fmt: skip


@dataclass(frozen=True, eq=False)
class DualBound:
    """The Lagrange dual bound of problem (41) and the allocation recovered from it.

    Attributes
    ----------
    lower : float, W
        max over (λ_c, λ_r) ≥ 0 of the dual function, rounded down by a floating-point error
        allowance: no allocation meeting both targets uses less total power. +inf when the
        targets cannot be met even with time sharing (the LP relaxation is infeasible, so the
        dual is unbounded above).
    allocation : Allocation
        The best feasible allocation among the splits the dual visited (each subset water-filled
        exactly); if none is feasible, the one with the least shortfall (``feasible=False``).
    upper : float, W
        ``allocation.total`` if feasible, else +inf.
    gap : float, W
        upper − lower.
    lambda_c, lambda_r : float, W/bit
        The multipliers at which ``lower`` was attained.
    status : "optimal" | "infeasible" | "ceiling" | "iteration_limit"
        ``"optimal"``: the maximum was bracketed by the stopping rule of docs/model.md §6.7;
        ``"infeasible"``: the LP relaxation is infeasible, the dual is unbounded (``lower`` =
        +inf); ``"ceiling"``: a multiplier passed 1e300 W/bit with the dual still rising
        (``lower`` is a valid bound, not the maximum); ``"iteration_limit"``: the budget of
        dual-function evaluations ran out first (``lower`` is a valid bound, not the maximum).
    converged : bool
        ``status == "optimal"``.
    message : str
        A one-line account of ``status``.
    """

    lower: float
    allocation: Allocation
    upper: float
    gap: float
    lambda_c: float
    lambda_r: float
    converged: bool
    status: str = "optimal"
    message: str = ""

    def __repr__(self) -> str:
        return brief_repr(self, "status", "lower", "upper", "gap", "lambda_c", "lambda_r",
                          n=int(self.allocation.gamma.size))  # fmt: skip

    @property
    def relative_gap(self) -> float:
        """(upper − lower) / upper; 0 when both are 0."""
        if self.upper == 0.0 and self.lower <= 0.0:
            return 0.0
        return self.gap / self.upper


def _value(v: Any) -> Any:
    """A value of a core result as the dataclasses hold it: arrays read-only, the nested core
    results (``_core.Allocation``, ``_core.Sweep``) as their dataclasses."""
    if isinstance(v, np.ndarray):
        return _frozen(v)
    if isinstance(v, _core.Allocation):
        return from_core(Allocation, v, _value)
    if isinstance(v, _core.Sweep):
        return from_core(Sweep, v, _value)
    return v


# ---------------------------------------------------------------------------------------------
# Input conversion


def _vector(name: str, x: Any) -> np.ndarray:
    """A 1-D real float64 array (complex refused, not cut); its values are the core's to check
    (finite, ≥ 0, with the offending index in the message)."""
    return finite_array(name, x, np.float64, (None,), finite=False)


def _scalar(name: str, x: Any) -> float:
    """A real number (complex refused); its range is the core's to check."""
    return check_scalar(name, x, finite=False)


def _seed(rng: Any) -> int:
    """A 64-bit seed for the core's generator, drawn from the rng argument (SPEC 7)."""
    return int(as_rng(rng).integers(0, 2**64, dtype=np.uint64))


def _problem(
    sinr_com: ArrayLike, sinr_rad: ArrayLike, c_min: Any, i_min: Any, p_max: Any
) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """The arguments of ``_core.Problem``, converted (the core checks their values)."""
    sc, sr = _vector("sinr_com", sinr_com), _vector("sinr_rad", sinr_rad)
    if sr.shape != sc.shape:
        # checked before the core, as the random split's count uses both
        raise InvalidInputError(
            f"sinr_rad: expected shape {sc.shape} like sinr_com, got {sr.shape}"
        )
    return (
        sc,
        sr,
        _scalar("c_min", c_min),
        _scalar("i_min", i_min),
        _scalar("p_max", p_max),
    )


# ---------------------------------------------------------------------------------------------
# Public API


def allocate(
    sinr_com: ArrayLike,
    sinr_rad: ArrayLike,
    rng: np.random.Generator | int | None = None,
    *,
    eta: float | None = None,
    c_min: float,
    i_min: float,
    p_max: float,
    subcarriers: str | np.ndarray = "sinr",
    power: str = "waterfill",
    n_com: int | None = None,
) -> Allocation:
    """Split the subcarriers, then power each subset (Algorithms 2 and 3).

    Split (Algorithm 2, eq. 42): γ_n = 1 iff SINR_com,n ≥ η SINR_rad,n.

    Power (Algorithm 3, eqs. 43–49), per subset S with target R and gains g:
    min Σ_S P_n s.t. Σ_S log2(1 + P_n g_n) ≥ R, 0 ≤ P_n ≤ P_max. KKT with the multiplier
    μ = λ ln 2 of the rate constraint: 1 = μ g_n / (ln 2 (1 + P_n g_n)) on uncapped active
    subcarriers, so P_n = clip(λ − 1/g_n, 0, P_max), the water level λ set so that the
    constraint holds with equality (found exactly by the sorted algorithm). ``power="uniform"``
    instead puts the smallest equal power p ≤ P_max with Σ_S log2(1 + p g_n) ≥ R on every
    subcarrier of S.

    Parameters
    ----------
    sinr_com, sinr_rad : (N,) array_like of float, 1/W
        Communication and sensing SINR per unit transmit power; finite and ≥ 0.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the random split (a seed for the core's generator is drawn from it); checked
        whatever the split rule, used only by ``subcarriers="random"``.
    eta : float ≥ 0, optional
        η of eq. (42). Needed for ``subcarriers="sinr"``, and for ``"random"`` without ``n_com``
        (the random split then keeps the count eq. (42) gives).
    c_min, i_min : float ≥ 0, bit/s/Hz
        Sum-rate and mutual-information targets of problem (41) (a subnormal target counts as
        2.2e-308, docs/model.md §6.3).
    p_max : float > 0, W
        Per-subcarrier power cap.
    subcarriers : "sinr" | "random" | (N,) bool array, default "sinr"
        Algorithm 2, a uniformly random split with ``n_com`` communication subcarriers, or an
        explicit split (True = communication).
    power : "waterfill" | "uniform", default "waterfill"
        Algorithm 3's water-filling, or the least equal power per subset.
    n_com : int in [0, N], optional
        Communication subcarriers of the random split.

    Returns
    -------
    Allocation
        The split, the powers and what they deliver; infeasibility is reported in ``feasible``,
        ``failed`` and the shortfalls, never raised (docs/model.md §6.2).

    Raises
    ------
    InvalidInputError
        A bad value, naming the argument: SINRs not finite or negative, of different shapes, a
        negative target, ``p_max`` ≤ 0, an unknown ``power`` or ``subcarriers``, ``eta``
        missing for ``subcarriers="sinr"`` (or both ``eta`` and ``n_com`` for ``"random"``).
    InvalidTypeError
        A wrong type: e.g. complex SINRs, a ``subcarriers`` array that is not bool, a bad ``rng``.

    Examples
    --------
    >>> import irslc
    >>> g_c, g_r = [100.0, 50.0, 1.0, 0.5], [1.0, 1.0, 1.0, 1.0]
    >>> a = irslc.allocate(g_c, g_r, eta=10.0, c_min=4.0, i_min=1.0, p_max=10.0)
    >>> a.gamma.tolist(), a.feasible
    ([True, True, False, False], True)
    """
    args = _problem(sinr_com, sinr_rad, c_min, i_min, p_max)
    sc, sr = args[0], args[1]
    check_choice("power", power, POWER_METHODS)
    eta_f = None if eta is None else check_scalar("eta", eta, low=0.0)
    gen = as_rng(rng)  # checked whatever the split rule
    if n_com is not None:
        n_com = check_int("n_com", n_com, low=0, high=sc.size)
    if not isinstance(subcarriers, str):
        try:
            gamma = np.asarray(subcarriers)
        except (TypeError, ValueError):  # e.g. a ragged list: refused as not a bool array
            gamma = np.empty(0, dtype=object)
        if gamma.dtype != np.bool_:
            raise InvalidTypeError(
                f"subcarriers: expected 'sinr', 'random' or a bool array (True = communication),"
                f" got {type(subcarriers).__name__} of dtype {gamma.dtype}"
            )
        if gamma.shape != sc.shape:
            raise InvalidInputError(
                f"subcarriers: expected one bool per subcarrier, shape {sc.shape} like sinr_com,"
                f" got shape {gamma.shape}"
            )
        core = _core.Problem(*args).allocate(power, gamma=np.ascontiguousarray(gamma))
        return from_core(Allocation, core, _value)
    check_choice("subcarriers", subcarriers, SUBCARRIER_RULES)
    if subcarriers == "sinr":
        if eta_f is None:
            raise InvalidInputError("eta: required for subcarriers='sinr'")
        return from_core(Allocation, _core.Problem(*args).allocate(power, eta=eta_f), _value)
    if n_com is None:
        if eta_f is None:
            raise InvalidInputError("n_com: give n_com or eta for subcarriers='random'")
        n_com = int(np.count_nonzero(sc >= eta_f * sr)) if np.all(np.isfinite(sc)) else 0
    core = _core.Problem(*args).allocate(power, n_com=n_com, seed=_seed(gen))
    return from_core(Allocation, core, _value)


def minimize_energy(
    sinr_com: ArrayLike,
    sinr_rad: ArrayLike,
    *,
    etas: ArrayLike | None = None,
    c_min: float,
    i_min: float,
    p_max: float,
    power: str = "waterfill",
) -> Sweep:
    """Algorithm 4: sweep η, keep the feasible η of least total power.

    η* = argmin_{η ≥ 0, feasible} Σ_n P_n(η), where P(η) is Algorithm 3 (water-filling, or
    uniform power for ``power="uniform"``) on the split γ_n = [SINR_com,n ≥ η SINR_rad,n] of
    Algorithm 2 (eq. 42). The split changes only at the N thresholds η = SINR_com,n /
    SINR_rad,n, so there are at most N + 1 distinct splits (docs/model.md §6.4); by default
    every one of them is evaluated, which is exact: no η does better. ``etas`` restricts the
    sweep to a grid instead (the paper's Figs. 4–5 curves).

    Parameters
    ----------
    sinr_com, sinr_rad : (N,) array_like of float, 1/W
        SINR per unit transmit power; finite and ≥ 0.
    etas : None or (K,) array_like of float ≥ 0, default None
        None: the exact sweep over every distinct split. Else the η grid (K ≥ 1).
    c_min, i_min : float ≥ 0, bit/s/Hz
        Sum-rate and mutual-information targets of problem (41) (a subnormal target counts as
        2.2e-308, docs/model.md §6.3).
    p_max : float > 0, W
        Per-subcarrier power cap.
    power : "waterfill" | "uniform", default "waterfill"
        Algorithm 3's water-filling, or the least equal power per subset.

    Returns
    -------
    Sweep
        One point per split (or grid η); ``best`` is η*'s allocation, or the least-shortfall one
        with ``status="infeasible"`` when no η is feasible.

    Raises
    ------
    InvalidInputError
        SINRs not finite, negative or of different shapes, a negative target or η,
        ``p_max`` ≤ 0, an empty ``etas`` or an unknown ``power`` (naming the argument).
    InvalidTypeError
        A complex or non-numeric SINR, target or ``etas``.

    Examples
    --------
    >>> import irslc
    >>> g_c, g_r = [100.0, 50.0, 1.0, 0.5], [1.0, 1.0, 1.0, 1.0]
    >>> sw = irslc.minimize_energy(g_c, g_r, c_min=4.0, i_min=1.0, p_max=10.0)
    >>> sw.status, sw.best.n_com
    ('optimal', 2)
    """
    args = _problem(sinr_com, sinr_rad, c_min, i_min, p_max)
    check_choice("power", power, POWER_METHODS)
    e = None if etas is None else _vector("etas", etas)
    return from_core(Sweep, _core.Problem(*args).sweep(power, e), _value)


def _best_plan(
    sinr_com: np.ndarray, sinr_rad: np.ndarray, c_min: float, i_min: float, p_max: float
) -> Allocation:
    """``minimize_energy(...).best`` (water-filling, every split) for callers whose gains are
    already float64 (N,) arrays: the same core sweep, converting only its best allocation
    (the closed loop plans several times per frame, docs/model.md §10.4)."""
    core = _core.Problem(sinr_com, sinr_rad, float(c_min), float(i_min), float(p_max))
    out: Allocation = from_core(Allocation, core.sweep("waterfill", None).best, _value)
    return out


def raca(
    name: str,
    sinr_com: ArrayLike,
    sinr_rad: ArrayLike,
    rng: np.random.Generator | int | None = None,
    *,
    etas: ArrayLike | None = None,
    c_min: float,
    i_min: float,
    p_max: float,
    draws: int = 1000,
) -> Raca:
    """The baselines of the paper's Fig. 7 (docs/model.md §6.6).

    - RACA1: Algorithm 2 subcarriers + uniform power, swept over η keeping its own best η
      (every distinct split by default, like Algorithm 4; ``etas`` for a grid).
    - RACA2: random subcarriers + water-filling (Algorithm 3).
    - RACA3: random subcarriers + uniform power.

    A random split keeps the number of communication subcarriers of the proposed method's best
    split (Algorithm 4 on the same η set; when no η is feasible, that of the η with the least
    total shortfall), is drawn ``draws`` times from a generator seeded by ``rng``, and reports
    the median total over all draws (an infeasible draw counting as +inf) and the share of
    infeasible draws.

    Parameters
    ----------
    name : "RACA1" | "RACA2" | "RACA3"
        Which baseline.
    sinr_com, sinr_rad : (N,) array_like of float, 1/W
        SINR per unit transmit power; finite and ≥ 0.
    rng : None, int, SeedSequence or Generator (SPEC 7), default None
        Source of the random splits (checked for RACA1 too, which draws nothing).
    etas : None or (K,) array_like of float ≥ 0, default None
        None: every distinct split (exact); else the η grid.
    c_min, i_min : float ≥ 0, bit/s/Hz
        Sum-rate and mutual-information targets of problem (41) (a subnormal target counts as
        2.2e-308, docs/model.md §6.3).
    p_max : float > 0, W
        Per-subcarrier power cap.
    draws : int in [1, 10⁷], default 1000
        Random splits for RACA2/3 (ignored by RACA1).

    Returns
    -------
    Raca
        The baseline's median total power, its share of infeasible draws and its sweep.

    Raises
    ------
    InvalidInputError
        An unknown ``name``, ``draws`` out of range, or a bad SINR, target, ``p_max`` or η.
    InvalidTypeError
        A wrong type, e.g. complex SINRs, a float ``draws`` or a bad ``rng``.
    """
    check_choice("name", name, RACA_NAMES)
    args = _problem(sinr_com, sinr_rad, c_min, i_min, p_max)
    e = None if etas is None else _vector("etas", etas)
    draws = check_int("draws", draws, low=1, high=_core.MAX_DRAWS)
    gen = as_rng(rng)  # checked for RACA1 too, which draws nothing
    seed = _seed(gen) if name != "RACA1" else 0
    return from_core(Raca, _core.Problem(*args).raca(name, e, draws, seed), _value)


def dual_bound(
    sinr_com: ArrayLike, sinr_rad: ArrayLike, *, c_min: float, i_min: float, p_max: float
) -> DualBound:
    """The Lagrange dual lower bound of problem (41) and an allocation recovered from it.

    D(λ_c, λ_r) = λ_c C_min + λ_r I_min + Σ_n min(v(λ_c, SINR_com,n), v(λ_r, SINR_rad,n)),
    v(λ, g) = min_{0 ≤ P ≤ P_max} [P − λ log2(1 + P g)], attained at
    P = clip(λ/ln 2 − 1/g, 0, P_max): the dual separates per subcarrier, each picking the option
    with the smaller Lagrangian term. D is concave and, by weak duality, every D(λ_c, λ_r) with
    λ ≥ 0 is a lower bound on the optimum; the bound is max D (nested bisection on supergradient
    signs, the outer one on the Danskin supergradient that time-shares the tied subcarrier;
    stopping rule in docs/model.md §6.7). When the targets cannot be met even with time
    sharing, the dual is unbounded: ``status="infeasible"``, ``converged=False``, ``lower=inf``.
    Subcarriers whose choice is fixed over a bisection bracket are summed in closed form, so a
    bound costs about 10 N term evaluations. The allocation takes the dual's split γ and
    water-fills each subset exactly (trying the splits at nearby multipliers too; above 4096
    subcarriers only the splits at the optimum); it is feasible, hence an upper bound. For many
    subcarriers the gap is small (Yu & Lui, IEEE Trans. Commun. 54(7), 2006).

    Parameters
    ----------
    sinr_com, sinr_rad : (N,) array_like of float, 1/W
        SINR per unit transmit power; finite and ≥ 0.
    c_min, i_min : float ≥ 0, bit/s/Hz
        Sum-rate and mutual-information targets of problem (41) (a subnormal target counts as
        2.2e-308, docs/model.md §6.3).
    p_max : float > 0, W
        Per-subcarrier power cap.

    Returns
    -------
    DualBound
        The lower bound (W), the recovered allocation and the gap; ``status`` says whether the
        maximum was reached (docs/model.md §6.7).

    Raises
    ------
    InvalidInputError
        SINRs not finite, negative or of different shapes, a negative target or ``p_max`` ≤ 0.
    InvalidTypeError
        A complex or non-numeric SINR or target.
    """
    core = _core.Problem(*_problem(sinr_com, sinr_rad, c_min, i_min, p_max)).dual_bound()
    return from_core(DualBound, core, _value)


__all__ = [
    "Allocation",
    "DualBound",
    "Raca",
    "Sweep",
    "allocate",
    "dual_bound",
    "minimize_energy",
    "raca",
]
