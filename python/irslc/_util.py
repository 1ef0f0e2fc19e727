"""The one set of input checkers of the Python layer (issue 11 item 5): the rng argument
(SPEC 7), argument types, scalars, integers, choices, paths and arrays. Every check raises
:class:`InvalidInputError` (a ``ValueError``) whose message starts with the argument's name and
says what was expected; a wrong type raises :class:`InvalidTypeError`, which is both an
``InvalidInputError`` and a ``TypeError`` (issue 10 item 4)."""

from __future__ import annotations

import dataclasses
import importlib
import numbers
import os
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

# InvalidTypeError(InvalidInputError, TypeError): an argument of the wrong type; defined in the
# core so that ``irslc._core``'s argument errors raise the same class
from irslc._core import InvalidInputError as InvalidInputError
from irslc._core import InvalidTypeError as InvalidTypeError

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

_D = TypeVar("_D", bound="DataclassInstance")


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
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool | np.bool_):
        if int(rng) < 0:
            raise InvalidInputError(f"{name}: a seed must be >= 0, got {int(rng)}")
        return np.random.default_rng(int(rng))
    raise InvalidTypeError(
        f"{name}: expected None, an integer seed >= 0, a numpy SeedSequence or Generator,"
        f" got {type(rng).__name__}"
    )


def _is_complex(a: Any) -> bool:
    """Whether ``a`` is complex (a complex scalar, or array-like that NumPy reads as complex);
    False for input NumPy cannot read (the conversion then reports it)."""
    if isinstance(a, complex | np.complexfloating):
        return True
    try:
        return bool(np.iscomplexobj(a))
    except (TypeError, ValueError):  # e.g. a ragged list
        return False


def finite_array(
    name: str,
    a: Any,
    dtype: Any,
    shape: tuple[int | None, ...] | None = None,
    *,
    finite: bool = True,
) -> np.ndarray:
    """``a`` as a C-contiguous array of ``dtype``; InvalidInputError naming ``name`` if it is
    complex where a real dtype is asked for (never cut to its real part), cannot be read as
    ``dtype`` (InvalidTypeError), is not of ``shape`` (when given; None = any length on that
    axis), or holds NaN / inf (unless ``finite=False``: the Rust core then checks the values
    with its own messages)."""
    if a is None:
        raise InvalidTypeError(f"{name}: expected an array of {np.dtype(dtype).name}, got None")
    if _is_complex(a) and not np.issubdtype(np.dtype(dtype), np.complexfloating):
        raise InvalidTypeError(
            f"{name}: expected real values, got complex input (pass .real or abs() explicitly)"
        )
    try:
        arr = np.asarray(a, dtype=dtype)  # a scalar stays 0-d (ascontiguousarray makes it 1-d)
        if not arr.flags.c_contiguous:
            arr = np.ascontiguousarray(arr)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidTypeError(
            f"{name}: expected an array of {np.dtype(dtype).name}, got {type(a).__name__}"
            f" that cannot be read as one ({e})"
        ) from None
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape)
            want += ",)" if len(shape) == 1 else ")"
            raise InvalidInputError(
                f"{name}: expected a {len(shape)}-D array of shape {want}, got shape {arr.shape}"
            )
    if finite and not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name}: contains NaN or inf")
    return arr


def _scalar_of(value: Any) -> Any:
    """A 0-d NumPy array as its scalar (NumPy reductions return them); anything else as is."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value[()]
    return value


def check_scalar(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    strict: bool = False,
    high: float | None = None,
    finite: bool = True,
) -> float:
    """A real float, finite unless ``finite=False`` (the Rust core then checks the value with
    its own message), optionally bounded (``low`` strict or not, ``high`` inclusive).
    InvalidTypeError naming ``name`` for a non-number, a bool or a complex number (refused, not
    cut); InvalidInputError for a value out of range or an integer too large for a float."""
    value = _scalar_of(value)
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(
            f"{name}: expected a real number, got {type(value).__name__} {value!r}"
        )
    try:
        v = float(value)
    except OverflowError:
        raise InvalidInputError(f"{name}: {value!r} does not fit a float") from None
    if finite and not np.isfinite(v):
        raise InvalidInputError(f"{name}: must be finite, got {v}")
    if low is not None and (v <= low if strict else v < low):
        raise InvalidInputError(f"{name}: must be {'>' if strict else '>='} {low}, got {v}")
    if high is not None and v > high:
        raise InvalidInputError(f"{name}: must be <= {high}, got {v}")
    return v


def check_int(name: str, value: Any, *, low: int = 0, high: int = 2**63 - 1) -> int:
    """An integer in [low, high]; InvalidTypeError naming ``name`` for a non-integer (a bool or
    a float included), InvalidInputError out of range, also for integers too large for the
    core (the default ``high`` is the largest 64-bit signed integer)."""
    value = _scalar_of(value)
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise InvalidTypeError(f"{name}: expected an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if not low <= v <= high:
        raise InvalidInputError(f"{name}: must be an integer in [{low}, {high}], got {v}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """True or False (a NumPy bool too); InvalidTypeError naming ``name`` otherwise."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidTypeError(f"{name}: expected True or False, got {type(value).__name__}")
    return bool(value)


def check_choice(name: str, value: Any, valid: Sequence[str]) -> str:
    """One of the strings ``valid``; InvalidTypeError for a non-string, InvalidInputError for
    an unknown string, both naming ``name`` and listing the valid values."""
    listed = ", ".join(map(repr, valid))
    if not isinstance(value, str):
        raise InvalidTypeError(f"{name}: expected one of {listed}, got {type(value).__name__}")
    if value not in valid:
        raise InvalidInputError(f"{name}: unknown value {value!r}; valid: {listed}")
    return value


def check_path(name: str, value: Any) -> str:
    """A file system path: a non-empty ``str`` or ``os.PathLike`` of str (an int would be read
    as a file descriptor, bytes are refused). Returns it as ``str``."""
    if not isinstance(value, str | os.PathLike):
        raise InvalidTypeError(
            f"{name}: expected a path (str or os.PathLike), got {type(value).__name__}"
        )
    p = os.fspath(value)
    if not isinstance(p, str):
        raise InvalidTypeError(f"{name}: expected a str path, got {type(p).__name__}")
    if not p:
        raise InvalidInputError(f"{name}: the path is empty")
    return p


def check_list(name: str, value: Any, what: str) -> list[Any]:
    """A finite sequence of items (not a string) as a list; InvalidTypeError naming ``name``
    otherwise. ``what`` says what the items are, for the message."""
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__iter__"):
        raise InvalidTypeError(f"{name}: expected a sequence of {what}, got {type(value).__name__}")
    try:
        return list(value)
    except TypeError as e:
        raise InvalidTypeError(f"{name}: expected a sequence of {what}: {e}") from None


# ---------------------------------------------------------------------------------------------
# Result objects: short reprs and tables (issue 13 item 4)

#: A result's repr stays below this many characters.
REPR_LIMIT = 300


def _brief(v: Any) -> str:
    """One value as a few characters: an array by its shape and dtype, a float to 4 digits."""
    if isinstance(v, np.ndarray):
        return f"<{v.dtype.name} ({', '.join(map(str, v.shape))}{',' if v.ndim == 1 else ''})>"
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}"
    if isinstance(v, str):
        return repr(v if len(v) <= 40 else v[:37] + "...")
    if isinstance(v, tuple):
        return "(" + ", ".join(_brief(x) for x in v) + ")"
    if isinstance(v, list):
        return f"<list of {len(v)}>"
    if v is None or isinstance(v, int | np.integer):
        return repr(v)
    return f"<{type(v).__name__}>"


def brief_repr(obj: Any, *fields: str, **values: Any) -> str:
    """``Name(field=value, ...)`` with each value in brief (arrays as their shape), below
    :data:`REPR_LIMIT` characters; ``values`` are extra computed entries."""
    items = [(f, getattr(obj, f)) for f in fields] + list(values.items())
    s = f"{type(obj).__name__}({', '.join(f'{k}={_brief(v)}' for k, v in items)})"
    return s if len(s) < REPR_LIMIT else s[: REPR_LIMIT - 5] + "...)"


def import_pandas(what: str) -> Any:
    """The pandas module, or ImportError saying that ``what`` needs it and how to install it
    (pandas is an optional dependency)."""
    try:
        pandas = importlib.import_module("pandas")
    except ImportError:
        raise ImportError(
            f"{what} needs pandas, an optional dependency: pip install pandas"
            " (or pip install 'irslc[distributed]')"
        ) from None
    return pandas


def batch_slices(n: int, progress: Any, desc: str, *, chunk: int = 0) -> Iterator[slice]:
    """The slices over a batch of ``n`` frames that a batch call runs one after another.

    ``progress`` False (the default of every batch call): one slice, the whole batch (no
    overhead). True: chunks of ``chunk`` frames (default: about 1 % of the batch, at least 8, so
    that rayon still has work for every core), with a tqdm bar on stderr advanced after each.
    Every frame is computed independently, so the results do not depend on the chunking
    (tested bit for bit).
    """
    if not check_bool("progress", progress) or n == 0:
        yield slice(0, n)
        return
    from tqdm.auto import tqdm

    step = chunk if chunk > 0 else max(8, -(-n // 100))
    with tqdm(total=n, desc=desc, unit="frame") as bar:
        for start in range(0, n, step):
            stop = min(start + step, n)
            yield slice(start, stop)
            bar.update(stop - start)


def from_core(cls: type[_D], obj: Any, convert: Any = None, **given: Any) -> _D:
    """The dataclass ``cls`` from a result object of ``irslc._core``, whose attributes carry the
    dataclass's field names (docs/model.md §7): each field is read by its name, ``given`` fields
    are taken as they are, and a field with a default that the core does not report keeps it.
    ``convert`` (optional) maps each value read."""
    values = dict(given)
    for f in dataclasses.fields(cls):
        if f.name in given:
            continue
        if f.default is not dataclasses.MISSING and not hasattr(obj, f.name):
            continue
        v = getattr(obj, f.name)
        values[f.name] = v if convert is None else convert(v)
    return cls(**values)
