"""Shared plumbing of the experiments: atomic files, CSV tables, progress bars, figure style."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from matplotlib.figure import Figure

T = TypeVar("T")

#: The mode of every file the CLI writes, whatever the umask (a temporary file is created 0600).
FILE_MODE = 0o644
#: The sets that :func:`recording_writes` is filling (innermost last).
_RECORDERS: list[set[Path]] = []


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename: an interrupted run
    leaves either the old file or the complete new one, never a partial file. The file gets
    mode ``FILE_MODE`` (0644)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    for written in _RECORDERS:
        written.add(path.resolve())


@contextlib.contextmanager
def recording_writes() -> Iterator[set[Path]]:
    """Collect the (resolved) paths that :func:`atomic_write_bytes` writes inside the block."""
    written: set[Path] = set()
    _RECORDERS.append(written)
    try:
        yield written
    finally:
        _RECORDERS.remove(written)


def own_outputs(out: Path, patterns: Sequence[str]) -> list[Path]:
    """The files directly in ``out`` whose names match one of the glob ``patterns`` (a
    command's own output names, so that ``--clean`` never touches other files), sorted."""
    found = {p.resolve() for pat in patterns for p in Path(out).glob(pat) if p.is_file()}
    return sorted(found)


def remove_outputs(out: Path, patterns: Sequence[str]) -> list[Path]:
    """``--clean``: delete the files of :func:`own_outputs`; returns them."""
    files = own_outputs(out, patterns)
    for f in files:
        f.unlink()
    return files


def show_progress(quiet: bool, progress: bool | None) -> bool:
    """Whether to draw tqdm bars: ``progress`` if given, else when not ``quiet`` and stderr is
    a terminal (so that the bars' carriage returns stay out of piped logs)."""
    if progress is not None:
        return progress
    return not quiet and sys.stderr.isatty()


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """A CSV table (floats with full precision, so the same seed gives identical files)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([repr(float(v)) if isinstance(v, float | np.floating) else v for v in r])
    atomic_write_bytes(path, buf.getvalue().encode())


def jsonable(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, ±inf) as None, in dicts, lists and tuples: JSON
    has no such numbers, and strict parsers refuse Python's NaN and Infinity tokens."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as strict JSON (non-finite floats as null, :func:`jsonable`), atomically."""
    text = json.dumps(jsonable(obj), indent=2, sort_keys=True, allow_nan=False)
    atomic_write_bytes(path, (text + "\n").encode())


def save_figure(fig: Figure, path: Path) -> None:
    """Save a matplotlib figure atomically in the format given by the suffix."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip("."), dpi=110, bbox_inches="tight",
                metadata={"Software": "irslc"} if path.suffix == ".png" else None)  # fmt: skip
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def progress(
    iterable: Iterable[T], *, total: int | None = None, desc: str, quiet: bool
) -> Iterable[T]:
    """A tqdm progress bar on stderr (silent with ``quiet``)."""
    from tqdm.auto import tqdm

    bar: Iterable[T] = tqdm(iterable, total=total, desc=desc, disable=quiet, leave=False, unit="it")
    return bar


def chunks(n: int, size: int) -> list[range]:
    """``range(n)`` cut into consecutive ranges of at most ``size`` items.

    Examples
    --------
    >>> chunks(5, 2)
    [range(0, 2), range(2, 4), range(4, 5)]
    """
    return [range(i, min(i + size, n)) for i in range(0, n, size)]


def new_figure(
    nrows: int = 1, ncols: int = 1, *, size: tuple[float, float] = (6.4, 4.2)
) -> tuple[Figure, Any]:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
    return fig, ax


def ecdf(values: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The empirical CDF of ``values``: the sorted values and the fraction of values at or below
    each (for ``step(..., where="post")``).

    Examples
    --------
    >>> x, p = ecdf([3.0, 1.0, 2.0, 2.0])
    >>> x.tolist(), p.tolist()
    ([1.0, 2.0, 2.0, 3.0], [0.25, 0.5, 0.75, 1.0])
    """
    v = np.sort(np.asarray(values, dtype=float))
    return v, np.arange(1, v.size + 1) / v.size
