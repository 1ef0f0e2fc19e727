"""The one set of input checkers of the Python layer: the rng argument (SPEC 7), argument types,
scalars, integers and arrays. Every check raises :class:`InvalidInputError` (a ``ValueError``)
naming the argument; a wrong type raises :class:`InvalidTypeError`, which is both an
``InvalidInputError`` and a ``TypeError``."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

# InvalidTypeError(InvalidInputError, TypeError): an argument of the wrong type; defined in the
# core so that ``irslc._core``'s argument errors raise the same class
from irslc._core import InvalidInputError, InvalidTypeError


def require(name: str, value: Any, cls: type | tuple[type, ...], expected: str) -> Any:
    """``value`` if it is an instance of ``cls``, else InvalidTypeError naming ``name``."""
    if not isinstance(value, cls):
        raise InvalidTypeError(f"{name}: expected {expected}, got {type(value).__name__}")
    return value


def as_rng(rng: Any = None, name: str = "rng") -> np.random.Generator:
    """A NumPy Generator per SPEC 7: None (fresh OS entropy), an integer seed ≥ 0, a
    ``SeedSequence`` or a ``Generator`` (used as is). No global state."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, np.random.SeedSequence):
        return np.random.default_rng(rng)
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool):
        if int(rng) < 0:
            raise InvalidInputError(f"{name}: a seed must be >= 0, got {int(rng)}")
        return np.random.default_rng(int(rng))
    raise InvalidTypeError(
        f"{name}: expected None, an integer seed, a numpy SeedSequence or Generator,"
        f" got {type(rng).__name__}"
    )


def finite_array(name: str, a, dtype, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """``a`` as a C-contiguous array of ``dtype``; InvalidInputError naming ``name`` if it is
    complex where a real dtype is asked for, not finite, or (when given) not of ``shape``
    (None = any length on that axis)."""
    if np.iscomplexobj(a) and not np.issubdtype(np.dtype(dtype), np.complexfloating):
        raise InvalidInputError(f"{name}: expected real values, got a complex array")
    try:
        arr = np.ascontiguousarray(a, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name}: cannot be read as {np.dtype(dtype).name}: {e}") from None
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise InvalidInputError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name}: contains NaN or inf")
    return arr


def check_scalar(
    name: str,
    value,
    *,
    low: float | None = None,
    strict: bool = False,
    high: float | None = None,
) -> float:
    """A finite real float, optionally bounded (``low`` strict or not, ``high`` inclusive);
    InvalidInputError naming ``name`` otherwise (a complex number is refused, not cut)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(f"{name}: expected a real number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise InvalidInputError(f"{name}: {value!r} does not fit a float") from None
    if not np.isfinite(v):
        raise InvalidInputError(f"{name}: must be finite, got {v}")
    if low is not None and (v <= low if strict else v < low):
        raise InvalidInputError(f"{name}: must be {'>' if strict else '>='} {low}, got {v}")
    if high is not None and v > high:
        raise InvalidInputError(f"{name}: must be <= {high}, got {v}")
    return v


def check_int(name: str, value, *, low: int = 0, high: int = 2**63 - 1) -> int:
    """An integer in [low, high] (bool refused); InvalidInputError naming ``name`` otherwise,
    also for integers too large for the core."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidInputError(f"{name}: expected an integer, got {value!r}")
    v = int(value)
    if not low <= v <= high:
        raise InvalidInputError(f"{name}: must be in [{low}, {high}], got {v}")
    return v
