"""Small shared helpers: the rng argument, array checks."""

from __future__ import annotations

import numbers

import numpy as np


def as_rng(rng: np.random.Generator | int, name: str = "rng") -> np.random.Generator:
    """A NumPy Generator from a Generator or an integer seed (no global state)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise ValueError(f"{name}: expected a numpy.random.Generator or an integer seed, got {rng!r}")


def finite_array(name: str, a, dtype, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """``a`` as a C-contiguous array of ``dtype``; ValueError naming ``name`` if it is not finite
    or (when given) not of ``shape`` (None = any length on that axis)."""
    try:
        arr = np.ascontiguousarray(a, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: cannot be read as {np.dtype(dtype).name}: {e}") from None
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or inf")
    return arr


def check_scalar(name: str, value, *, low: float | None = None, strict: bool = False) -> float:
    """A finite float, optionally bounded below; ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")
    if low is not None and (v <= low if strict else v < low):
        raise ValueError(f"{name}: must be {'>' if strict else '>='} {low}, got {v}")
    return v
