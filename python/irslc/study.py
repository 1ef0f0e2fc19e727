"""Monte Carlo studies over a parameter grid: resumable, in-process or on Dask (docs/model.md §9).

A study file (TOML) has three tables::

    [study]
    trials = 1000            # Monte Carlo trials per grid point
    seed = 0                 # master seed
    chunk = 100              # trials per task (the unit of work, of resume and of Dask)
    methods = ["proposed", "music"]
    allocate = true          # plan Algorithm 4 at each estimate (energy, feasible, delivered)

    [scenario]               # overrides of Scenario.paper(), or config = "base.toml"
    n_scatterers = 2

    [grid]                   # a Cartesian product over any scalar Scenario fields
    n_tx = [4, 8, 16]
    sensing_power_w = [0.01, 0.1, 1.0]

:meth:`Study.run` writes one Parquet part per finished chunk (atomically) and a manifest, then
``results.parquet`` (one row per grid point, trial and method), ``summary.md``/``summary.json``
and a figure. Running the same study into the same folder again reuses the finished chunks.

``kind = "track"`` makes each trial a moving UE instead (docs/model.md §9, *track studies*):
``frames`` frames of :func:`irslc.draw_trajectory` run through the closed loop of
:func:`irslc.track` at ``confidence`` (or a fixed ``margin``), one row per (grid point, UE,
frame)::

    [study]
    kind = "track"
    trials = 200             # UEs per grid point
    frames = 50              # frames per UE
    chunk = 10               # UEs per task
    confidence = 0.95

    [grid]
    frame_interval_s = [0.005, 0.01, 0.02]
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from irslc._core import InvalidInputError
from irslc._core import __version__ as _version
from irslc.experiments.common import FILE_MODE, write_json
from irslc.scenario import Scenario

METHODS = ("proposed", "music", "esprit")
#: What a trial is: one frame estimated by each method, or one UE tracked over ``frames``.
KINDS = ("frames", "track")
STUDY_KEYS = {"kind": str, "trials": int, "seed": int, "chunk": int, "methods": list,
              "allocate": bool, "frames": int, "confidence": float, "margin": float}  # fmt: skip
#: The keys of each kind beyond kind, trials, seed and chunk.
_KIND_KEYS = {"frames": ("methods", "allocate"), "track": ("frames", "confidence", "margin")}
#: Largest number of frames per UE of a track study.
MAX_TRACK_FRAMES = 100_000
_TABLES = ("study", "scenario", "grid")
#: Largest number of (grid point, trial) frames one study may hold.
MAX_FRAMES = 10**9
#: The only column that differs between two runs of the same study (wall-clock time).
TIMING_COLUMNS = ("seconds",)
_PARTS = "parts"
_MANIFEST = "manifest.json"


class StudyError(InvalidInputError):
    """A bad study file, a folder holding another study, or an unreachable scheduler."""


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during :meth:`Study.run`; the finished chunks are kept on disk."""

    def __init__(self, done: int, total: int, out: Path):
        super().__init__(f"interrupted: {done} of {total} chunks complete in {out}")
        self.done, self.total, self.out = done, total, out


def _scalar_fields() -> dict[str, type]:
    kinds = {}
    for f in dataclasses.fields(Scenario):
        default = f.default
        if isinstance(default, bool | int | float | str) and not isinstance(default, tuple):
            kinds[f.name] = type(default)
    return kinds


def _fail(where: str, what: str) -> StudyError:
    return StudyError(f"{where}: {what}")


def _int(where: str, v: Any, low: int, high: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(where, f"expected an integer, got {v!r}")
    if not low <= v <= high:
        raise _fail(where, f"expected an integer in [{low}, {high}], got {v}")
    return v


def _real(where: str, v: Any, low: float, high: float, *, open_ends: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _fail(where, f"expected a number, got {v!r}")
    ok = low < v < high if open_ends else low <= v <= high
    if not ok:
        ends = f"({low:g}, {high:g})" if open_ends else f"[{low:g}, {high:g}]"
        raise _fail(where, f"expected a number in {ends}, got {v!r}")
    return float(v)


@dataclasses.dataclass(frozen=True)
class Study:
    """A parameter study: ``trials`` frames (or tracked UEs) at every point of ``grid``.

    The Monte Carlo studies of docs/model.md §9; build one with :meth:`from_toml` or
    :meth:`from_dict`, then :meth:`run` it.

    Attributes
    ----------
    base : Scenario
        The scenario every grid point modifies.
    grid : dict[str, tuple]
        Scenario field → the values it takes; the points are their Cartesian product, in
        the order of the file (the last field varies fastest). Empty: one point, the base.
    trials, chunk : int
        Trials per grid point; trials per task.
    seed : int
        Master seed. Trial ``t`` of a point draws from ``SeedSequence(seed, spawn_key=(key,
        t))``, ``key`` a hash of the point's values, so a row depends only on (seed, point,
        trial): not on the chunk size, the order, the workers or the other points.
    methods : tuple[str, ...]
        Estimators run on every frame: "proposed" (Algorithm 1), "music", "esprit" (empty for
        a track study).
    allocate : bool
        Plan Algorithm 4 at each estimate (columns ``energy``, ``feasible``, ``delivered``).
    source : dict
        The study as read (after defaults), recorded in the summary and the manifest.
    kind : "frames" or "track"
        "frames": a trial is one frame, estimated by each method. "track": a trial is one UE
        moving over ``frames`` frames through :func:`irslc.track`'s closed loop.
    frames : int
        Frames per UE of a track study (1 for "frames").
    confidence, margin : float or None
        The track study's planner: the posterior plan at ``confidence``, or the fixed target
        ``margin`` (exactly one is set; both None for "frames").
    """

    base: Scenario
    grid: dict[str, tuple[Any, ...]]
    trials: int
    chunk: int
    seed: int
    methods: tuple[str, ...]
    allocate: bool
    source: dict[str, Any] = dataclasses.field(repr=False)
    kind: str = "frames"
    frames: int = 1
    confidence: float | None = None
    margin: float | None = None

    # ----- reading -----
    @classmethod
    def from_dict(
        cls, data: dict[str, Any], *, where: str = "study", root: Path | None = None
    ) -> Study:
        """Validate a study given as the parsed TOML tables (see the module docstring).

        Parameters
        ----------
        data : dict
            The tables ``study`` (``trials`` required; ``seed``, ``chunk``, ``kind``; for
            ``kind = "frames"`` (the default) ``methods`` and ``allocate``, for ``kind =
            "track"`` ``frames`` (default 50) and ``confidence`` (default 0.95) or ``margin``),
            ``scenario`` (overrides of ``Scenario.paper()``, or ``config`` = a scenario file)
            and ``grid`` (scalar Scenario field → list of values).
        where : str, default "study"
            The name errors start with (the file name for :meth:`from_toml`).
        root : pathlib.Path, optional
            The folder a relative ``scenario.config`` path is read from (default: the working
            directory).

        Returns
        -------
        Study
            The validated study, its defaults filled in.

        Raises
        ------
        StudyError
            An unknown table or key, a key of the other kind, a missing ``trials``, a value of
            the wrong type or out of range, both ``confidence`` and ``margin``, a bad scenario
            or grid value, or more than 10⁹ frames (an ``InvalidInputError``, naming ``where``
            and the key).
        """
        if not isinstance(data, dict):
            raise _fail(where, f"expected tables {list(_TABLES)}, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_TABLES))
        if unknown:
            raise _fail(where, f"unknown table(s) {unknown}; expected {list(_TABLES)}")
        for t in _TABLES:
            if not isinstance(data.get(t, {}), dict):
                raise _fail(f"{where}: [{t}]", "must be a table")
        st = dict(data.get("study", {}))
        unknown = sorted(set(st) - set(STUDY_KEYS))
        if unknown:
            raise _fail(
                f"{where}: [study]", f"unknown key(s) {unknown}; valid: {sorted(STUDY_KEYS)}"
            )
        kind = st.get("kind", "frames")
        if kind not in KINDS:
            raise _fail(f"{where}: study.kind", f"expected one of {list(KINDS)}, got {kind!r}")
        other = next(k for k in KINDS if k != kind)
        for key in _KIND_KEYS[other]:
            if key in st:
                raise _fail(f"{where}: study.{key}",
                            f'only for kind = "{other}" (this study is kind = "{kind}")')  # fmt: skip
        if "trials" not in st:
            raise _fail(f"{where}: [study]", "'trials' is required")
        trials = _int(f"{where}: study.trials", st["trials"], 1, MAX_FRAMES)
        default_chunk = min(trials, 100 if kind == "frames" else 10)
        chunk = _int(f"{where}: study.chunk", st.get("chunk", default_chunk), 1, MAX_FRAMES)
        seed = _int(f"{where}: study.seed", st.get("seed", 0), 0, 2**63 - 1)
        if kind == "track":
            return cls._track(data, st, where, root, trials, chunk, seed)
        methods = st.get("methods", ["proposed"])
        if not isinstance(methods, list) or not methods:
            raise _fail(f"{where}: study.methods", f"expected a non-empty list, got {methods!r}")
        for m in methods:
            if m not in METHODS:
                raise _fail(
                    f"{where}: study.methods", f"unknown method {m!r}; valid: {list(METHODS)}"
                )
        if len(set(methods)) != len(methods):
            raise _fail(f"{where}: study.methods", f"repeated method in {methods}")
        allocate = st.get("allocate", True)
        if not isinstance(allocate, bool):
            raise _fail(f"{where}: study.allocate", f"expected true or false, got {allocate!r}")

        base, grid = _scenario_and_grid(data, where, root, trials)
        source = {
            "study": {"trials": trials, "chunk": chunk, "seed": seed, "methods": list(methods),
                      "allocate": allocate},
            "scenario": base.as_dict() | {"bs_position_m": list(base.bs_position_m)},
            "grid": {k: list(v) for k, v in grid.items()},
        }  # fmt: skip
        return cls(base, grid, trials, chunk, seed, tuple(methods), allocate, source)

    @classmethod
    def _track(cls, data: dict[str, Any], st: dict[str, Any], where: str, root: Path | None,
               trials: int, chunk: int, seed: int) -> Study:  # fmt: skip
        """The rest of :meth:`from_dict` for ``kind = "track"``."""
        frames = _int(f"{where}: study.frames", st.get("frames", 50), 1, MAX_TRACK_FRAMES)
        if "confidence" in st and "margin" in st:
            raise _fail(f"{where}: study.margin",
                        "give either confidence (the posterior plan) or margin (a fixed one)")  # fmt: skip
        from irslc.tracking import check_confidence, tracker_settings

        confidence = margin = None
        if "margin" in st:
            margin = _real(f"{where}: study.margin", st["margin"], 0.0, 10.0, open_ends=False)
        else:
            confidence = _real(f"{where}: study.confidence", st.get("confidence", 0.95), 0.0,
                               1.0, open_ends=True)  # fmt: skip
            try:  # in (0, 1) by now; the planner's bound (it draws c / (1 - c) samples)
                check_confidence(f"{where}: study.confidence", confidence)
            except InvalidInputError as e:
                raise StudyError(str(e)) from None
        base, grid = _scenario_and_grid(data, where, root, trials * frames)
        plan = {"confidence": confidence} if margin is None else {"margin": margin}
        source = {
            "study": {"kind": "track", "trials": trials, "chunk": chunk, "seed": seed,
                      "frames": frames, **plan, "tracker": tracker_settings()},
            "scenario": base.as_dict() | {"bs_position_m": list(base.bs_position_m)},
            "grid": {k: list(v) for k, v in grid.items()},
        }  # fmt: skip
        return cls(base, grid, trials, chunk, seed, (), False, source, kind="track",
                   frames=frames, confidence=confidence, margin=margin)  # fmt: skip

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Study:
        """Read and validate a study file; errors name the file and the key.

        Parameters
        ----------
        path : str or os.PathLike
            The study file (TOML, see the module docstring).

        Returns
        -------
        Study
            The validated study (a relative ``scenario.config`` is read next to the file).

        Raises
        ------
        StudyError
            The file cannot be read or is not valid TOML, or any error of :meth:`from_dict`.
        """
        if not isinstance(path, str | os.PathLike):
            raise StudyError(f"path: expected a file name, got {type(path).__name__}")
        p = Path(path)
        try:
            with open(p, "rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise StudyError(f"{p}: not valid TOML: {e}") from None
        except OSError as e:
            raise StudyError(f"{p}: cannot read: {e.strerror}") from None
        return cls.from_dict(data, where=str(p), root=p.parent)

    # ----- the work -----
    def points(self) -> list[dict[str, Any]]:
        """Return the grid points in order, the last grid field fastest.

        Returns
        -------
        list of dict
            Each point as a dict Scenario field → value (one empty dict without a grid).
        """
        names = list(self.grid)
        return [
            dict(zip(names, vals, strict=True)) for vals in itertools.product(*self.grid.values())
        ]

    def chunks(self) -> list[tuple[int, int, int, int]]:
        """Return every task of the study, grid point by grid point.

        Returns
        -------
        list of tuple of int
            (point index, chunk index, first trial, end trial) of every chunk.
        """
        out = []
        for pi in range(len(self.points())):
            for ci, start in enumerate(range(0, self.trials, self.chunk)):
                out.append((pi, ci, start, min(start + self.chunk, self.trials)))
        return out

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the study as read: a folder holding another study is refused."""
        blob = json.dumps(self.source, sort_keys=True, default=repr).encode()
        return hashlib.sha256(blob).hexdigest()

    def task(self, pi: int, start: int, stop: int) -> dict[str, Any]:
        """Return the picklable description of one chunk (what a Dask worker receives).

        Parameters
        ----------
        pi : int
            Index of the grid point in :meth:`points`.
        start, stop : int
            The trials [start, stop) of the chunk.

        Returns
        -------
        dict
            ``base`` (the scenario as a dict), ``point``, ``seed``, ``start``, ``stop``,
            ``methods``, ``allocate`` (and for a track study ``kind``, ``frames``,
            ``confidence``, ``margin`` and ``tracker``, the settings of
            :func:`irslc.tracking.tracker_settings` it was read with): the argument of
            ``run_chunk``.
        """
        task = {
            "base": self.source["scenario"], "point": self.points()[pi], "seed": self.seed,
            "start": start, "stop": stop, "methods": list(self.methods),
            "allocate": self.allocate,
        }  # fmt: skip
        if self.kind == "track":
            task.update(kind="track", frames=self.frames, confidence=self.confidence,
                        margin=self.margin, tracker=self.source["study"]["tracker"])  # fmt: skip
        return task

    def run(
        self,
        out: str | os.PathLike[str],
        client: Any = None,
        *,
        quiet: bool = False,
        progress: bool | None = None,
        on_chunk: Callable[[int, int], None] | None = None,
        return_frame: bool = True,
    ) -> Any:
        """Run the missing chunks, then write the table, the summary and the figure.

        Parameters
        ----------
        out : str or os.PathLike
            The study folder: ``parts/`` (one Parquet file per chunk), ``manifest.json``,
            ``results.parquet``, ``summary.md``, ``summary.json``, ``study.png``.
        client : dask.distributed.Client, optional
            Run the chunks on this cluster; None runs them in this process.
        quiet : bool, default False
            No progress bar or messages.
        progress : bool, optional
            Force the tqdm bar on or off (default: on when stderr is a terminal and not ``quiet``).
        on_chunk : callable(done, total), optional
            Called after each chunk is written (e.g. to stop a run in a test).
        return_frame : bool, default True
            Load and return the table (False: return None; memory then stays that of one chunk
            and one grid point's summary, whatever the number of trials).

        Returns
        -------
        pandas.DataFrame or None
            The rows of ``results.parquet`` (columns in docs/model.md §9); ``df.attrs`` has
            ``reused`` and ``computed`` (chunk counts) and ``seconds``. None with
            ``return_frame=False``.

        Raises
        ------
        StudyError
            The folder holds another study (another fingerprint), or the scheduler cannot be
            reached.
        StudyInterrupted
            Ctrl-C; the finished chunks are kept on disk (a rerun reuses them).
        """
        return _run(self, Path(out), client, quiet=quiet, progress=progress, on_chunk=on_chunk,
                    return_frame=return_frame)  # fmt: skip


def _scenario_and_grid(
    data: dict[str, Any], where: str, root: Path | None, per_trial_frames: int
) -> tuple[Scenario, dict[str, tuple[Any, ...]]]:
    """The base scenario and the grid of a study's tables; ``per_trial_frames`` counts the
    frames of one grid point (trials, or trials × frames of a track study) for the 10⁹ cap."""
    sc = dict(data.get("scenario", {}))
    config = sc.pop("config", None)
    try:
        if config is not None:
            if not isinstance(config, str):
                raise _fail(f"{where}: scenario.config", f"expected a path, got {config!r}")
            path = Path(config)
            if root is not None and not path.is_absolute():
                path = root / path
            base = Scenario.from_toml(path)
        else:
            base = Scenario.paper()
        base = base.replace(**sc)
    except StudyError:
        raise
    except (InvalidInputError, TypeError, OSError) as e:
        raise _fail(f"{where}: [scenario]", str(e)) from None

    kinds = _scalar_fields()
    grid: dict[str, tuple[Any, ...]] = {}
    for name, values in data.get("grid", {}).items():
        w = f"{where}: grid.{name}"
        if name not in kinds:
            valid = (
                "a Scenario field"
                if name not in {f.name for f in dataclasses.fields(Scenario)}
                else "a scalar Scenario field"
            )
            raise _fail(w, f"not {valid}")
        if not isinstance(values, list):
            raise _fail(w, f"expected a list of values, got {values!r}")
        if not values:
            raise _fail(w, "empty list: a grid axis needs at least one value")
        if len({json.dumps(v) for v in values}) != len(values):
            raise _fail(w, f"repeated value in {values}")
        for v in values:
            try:
                base.replace(**{name: v})
            except (InvalidInputError, TypeError) as e:
                raise _fail(w, str(e)) from None
        grid[name] = tuple(values)
    n_points = math.prod(len(v) for v in grid.values())
    if n_points * per_trial_frames > MAX_FRAMES:
        raise _fail(
            where,
            f"{n_points} grid points × {per_trial_frames} frames per point exceed {MAX_FRAMES}",
        )
    return base, grid


# ----- one chunk: pure, picklable, the same on every executor -----


def _point_key(point: dict[str, Any]) -> tuple[int, ...]:
    """Four 32-bit words of SHA-256 of the point's values (the SeedSequence spawn key)."""
    digest = hashlib.sha256(json.dumps(point, sort_keys=True).encode()).digest()
    return tuple(int.from_bytes(digest[4 * i : 4 * i + 4], "little") for i in range(4))


def trial_rng(seed: int, point: dict[str, Any], trial: int) -> np.random.Generator:
    """The generator of one trial, ``SeedSequence(seed, spawn_key=(*key(point), trial))``.

    Parameters
    ----------
    seed : int
        The study's seed (≥ 0).
    point : dict of str to object
        The grid point, Scenario field names to values; its key is four 32-bit words of the
        SHA-256 of its JSON (sorted keys), so the stream depends on the values, not the grid's
        order.
    trial : int
        The trial index (≥ 0) within the point.

    Returns
    -------
    numpy.random.Generator
        A fresh generator, the same for the same (seed, point, trial) on any process or machine.
    """
    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(*_point_key(point), trial))
    )


def run_chunk(task: dict[str, Any]) -> dict[str, np.ndarray]:
    """Simulate and estimate the trials [start, stop) of one grid point; columns of the rows.

    Each trial draws its scene, its data symbols and its noise from :func:`trial_rng`, so the
    rows do not depend on which chunk, process or machine computes them.

    Parameters
    ----------
    task : dict of str to object
        The chunk, as :meth:`Study.task` makes it (picklable, for a Dask worker): ``base`` (the
        Scenario fields), ``point`` (the fields the grid point overrides), ``seed``, ``start``
        and ``stop`` (the trial range), ``methods`` (the ``locate`` methods to run) and
        ``allocate`` (whether to plan the allocation on each estimate); for a track study also
        ``kind``, ``frames``, ``confidence``, ``margin`` and ``tracker`` (the settings of
        :func:`irslc.tracking.tracker_settings` to run under; absent: the module's own).

    Returns
    -------
    dict of str to numpy.ndarray
        One column per result field (``trial``, ``method``, true and estimated position (m) and
        speed (m/s), ``position_error`` (m), ``speed_error`` (m/s), ``peb`` (m), ``converged``,
        ``energy`` (the total power, W; NaN when not allocated or infeasible), ``feasible``,
        ``delivered`` and ``seconds`` (s per row)), each of length (stop − start) · len(methods),
        the rows in (trial, method) order.
    """
    from irslc.bound import crlb
    from irslc.echo import simulate_echo
    from irslc.localization import locate_batch
    from irslc.planning import plan_allocation
    from irslc.trial import draw_trial

    s = _task_scenario(task)
    if task.get("kind", "frames") == "track":
        return _run_track_chunk(s, task)
    idx = range(task["start"], task["stop"])
    trials, echoes = [], []
    t0 = time.perf_counter()
    for t in idx:
        rng = trial_rng(task["seed"], task["point"], t)
        trial = draw_trial(s, rng)
        trials.append(trial)
        echoes.append(simulate_echo(s, trial, rng))
    peb = np.array([crlb(s, tr, e).peb for tr, e in zip(trials, echoes, strict=True)])
    y = np.stack([e.y for e in echoes])
    x = np.stack([e.x for e in echoes])
    setup = (time.perf_counter() - t0) / len(idx)
    truth = np.array([tr.ue_position for tr in trials])
    speed = np.array([tr.ue_speed for tr in trials])
    cols: dict[str, list[Any]] = {k: [] for k in _COLUMNS}
    for method in task["methods"]:
        t1 = time.perf_counter()
        est = locate_batch(s, (y, x), method=method)
        per = (time.perf_counter() - t1) / len(idx)
        err = np.linalg.norm(est.position - truth, axis=1)
        for i, t in enumerate(idx):
            energy, feasible, delivered = math.nan, False, False
            t2 = time.perf_counter()
            if task["allocate"] and np.all(np.isfinite(est.position[i])):
                try:
                    plan = plan_allocation(s, trials[i], est.position[i])
                except InvalidInputError:  # an estimate at the BS: no direction to plan on
                    plan = None
                if plan is not None and plan.sweep.best.feasible:
                    energy = float(plan.sweep.best.total)
                    feasible, delivered = True, bool(plan.delivered)
            row = {
                "trial": t, "method": method,
                "x_true": truth[i, 0], "y_true": truth[i, 1], "speed_true": speed[i],
                "x_est": est.position[i, 0], "y_est": est.position[i, 1],
                "speed_est": float(est.speed[i]), "position_error": err[i],
                "speed_error": abs(float(est.speed[i]) - speed[i]), "peb": peb[i],
                "converged": bool(est.converged[i]), "energy": energy, "feasible": feasible,
                "delivered": delivered,
                "seconds": setup + per + (time.perf_counter() - t2),
            }  # fmt: skip
            for k, v in row.items():
                cols[k].append(v)
    # rows in (trial, method) order, so the parts concatenate to (point, trial, method) order
    order = np.arange(len(idx) * len(task["methods"])).reshape(len(task["methods"]), -1).T.ravel()
    return {k: np.asarray(v)[order] for k, v in cols.items()}


_COLUMNS = (
    "trial", "method", "x_true", "y_true", "speed_true", "x_est", "y_est", "speed_est",
    "position_error", "speed_error", "peb", "converged", "energy", "feasible", "delivered",
    "seconds",
)  # fmt: skip
#: The columns of a track study, one row per (UE, frame) (docs/model.md §9, *track studies*).
_TRACK_COLUMNS = (
    "trial", "frame", "x_true", "y_true", "x_est", "y_est", "position_error", "fix_error",
    "nees", "sigma", "peb", "delivered", "energy", "energy_oracle", "margin", "mode", "status",
    "seconds",
)  # fmt: skip
_TYPES = {"trial": "int64", "frame": "int64", "method": "string", "mode": "string",
          "status": "string", "converged": "bool", "feasible": "bool", "delivered": "bool"}  # fmt: skip


def _task_scenario(task: dict[str, Any]) -> Scenario:
    base = dict(task["base"])
    base["bs_position_m"] = tuple(base["bs_position_m"])
    return Scenario(**base).replace(**task["point"])


def _run_track_chunk(s: Scenario, task: dict[str, Any]) -> dict[str, np.ndarray]:
    """The UEs [start, stop) of a track study's grid point through :func:`irslc.track`, each
    from its own :func:`trial_rng` (its trajectory, then the loop's streams), so that a UE's
    rows do not depend on the chunk; rows in (UE, frame) order."""
    from irslc.tracking import applied_settings, unknown_settings

    # the settings the study recorded (a Dask worker's module has the defaults, not a setting
    # its client changed), under the module's lock; none recorded: the module's own
    settings = task.get("tracker", {})
    unknown = unknown_settings(settings)
    if unknown:
        raise StudyError(f"study.tracker: settings this irslc does not have: {unknown}")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in _TRACK_COLUMNS}
    with applied_settings(settings):
        for u in range(task["start"], task["stop"]):
            _track_one(s, task, u, parts)
    return {k: np.concatenate(v) for k, v in parts.items()}


def _track_one(s: Scenario, task: dict[str, Any], u: int, parts: dict[str, list[Any]]) -> None:
    """UE u of a track study's chunk, its rows appended to ``parts``."""
    from irslc.tracking import track
    from irslc.trajectory import draw_trajectory

    n_frames = task["frames"]
    rng = trial_rng(task["seed"], task["point"], u)
    traj = draw_trajectory(s, n_frames, rng)
    tk = track(s, traj, rng, confidence=task["confidence"], margin=task["margin"])
    cols = {
        "trial": np.full(n_frames, u, dtype=np.int64), "frame": np.arange(n_frames),
        "x_true": tk.truth[:, 0], "y_true": tk.truth[:, 1],
        "x_est": tk.estimates[:, 0], "y_est": tk.estimates[:, 1],
        "position_error": tk.position_error, "fix_error": tk.fix_error, "nees": tk.nees,
        "sigma": tk.sigma, "peb": tk.peb, "delivered": tk.delivered, "energy": tk.energy,
        "energy_oracle": tk.energy_oracle, "margin": tk.margin, "mode": tk.mode,
        "status": tk.status, "seconds": tk.locate_seconds,
    }  # fmt: skip
    for k, v in cols.items():
        parts[k].append(np.asarray(v))


# ----- the driver -----


def _require_pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - the test extra installs it
        raise ImportError(
            "irslc studies write Parquet with pyarrow: pip install 'irslc[distributed]'"
        ) from None
    return pa, pq


def _table(study: Study, pi: int, cols: dict[str, np.ndarray]) -> Any:
    """The rows of one chunk as an Arrow table: the grid fields first, then the columns."""
    pa, _ = _require_pyarrow()
    n = len(cols["trial"])
    point = study.points()[pi]
    arrays, names = [], []
    kinds = _scalar_fields()
    for name in study.grid:
        kind = kinds[name]
        v = point[name]
        typ = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}[kind]
        arrays.append(pa.array([kind(v)] * n, type=typ))
        names.append(name)
    arrays.append(pa.array(np.full(n, pi, dtype=np.int64)))
    names.append("point")
    types = {"int64": pa.int64(), "string": pa.string(), "bool": pa.bool_()}
    for k in _TRACK_COLUMNS if study.kind == "track" else _COLUMNS:
        typ = types[_TYPES[k]] if k in _TYPES else pa.float64()
        arrays.append(pa.array(cols[k].tolist(), type=typ))
        names.append(k)
    return pa.Table.from_arrays(arrays, names=names)


def _part_name(pi: int, ci: int) -> str:
    return f"p{pi:05d}-c{ci:06d}.parquet"


def _write_part(out: Path, name: str, table: Any) -> None:
    _, pq = _require_pyarrow()
    tmp = out / _PARTS / f".{name}.{os.getpid()}.tmp"
    pq.write_table(table, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.chmod(tmp, FILE_MODE)  # 0644 whatever the umask, as every file of the CLI
    os.replace(tmp, out / _PARTS / name)


def _load_manifest(study: Study, out: Path) -> set[str]:
    """The finished chunks already in ``out``, refusing a folder that holds another study.

    A part is renamed into place only when complete, so every part file of the study's task
    list is a finished chunk (also one written just before a crash, ahead of the manifest)."""
    mpath = out / _MANIFEST
    if not mpath.exists():
        if any((out / _PARTS).glob("*.parquet")):
            raise StudyError(f"{out}: holds parts but no manifest; use a new --out folder")
        return set()
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise StudyError(f"{mpath}: unreadable manifest ({e}); use a new --out") from None
    if manifest.get("fingerprint") != study.fingerprint:
        raise StudyError(
            f"{out}: holds a different study (the study file or the scenario changed); "
            "use a new --out folder, or delete this one to start over"
        )
    names = {_part_name(pi, ci) for pi, ci, _, _ in study.chunks()}
    return {p.name for p in (out / _PARTS).glob("*.parquet")} & names


def _iter_executor(
    study: Study, pending: Any, client: Any
) -> Iterator[tuple[int, int, dict[str, Any]]]:
    """(point, chunk, columns) of every pending chunk as it finishes."""
    if client is None:
        for pi, ci, start, stop in pending:
            yield pi, ci, run_chunk(study.task(pi, start, stop))
        return
    from distributed import as_completed

    running = {}
    for pi, ci, start, stop in pending:
        f = client.submit(run_chunk, study.task(pi, start, stop), pure=False,
                          key=f"irslc-chunk-{study.fingerprint[:12]}-{pi}-{ci}")  # fmt: skip
        running[f.key] = (f, pi, ci)
    try:
        for f in as_completed([f for f, _, _ in running.values()]):
            _, pi, ci = running.pop(f.key)
            cols = f.result()
            f.release()
            yield pi, ci, cols
    finally:
        if running:
            client.cancel([f for f, _, _ in running.values()])


def _run(study: Study, out: Path, client: Any, *, quiet: bool, progress: bool | None,
         on_chunk: Any, return_frame: bool = True) -> Any:  # fmt: skip
    _, pq = _require_pyarrow()
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    (out / _PARTS).mkdir(exist_ok=True)
    done = _load_manifest(study, out)
    tasks = study.chunks()
    pending = [c for c in tasks if _part_name(c[0], c[1]) not in done]
    reused = len(tasks) - len(pending)
    manifest = {"fingerprint": study.fingerprint, "version": _version, "study": study.source,
                "chunks": sorted(done)}  # fmt: skip
    write_json(out / _MANIFEST, manifest)
    if not quiet and reused:
        print(f"irslc study: reusing {reused} of {len(tasks)} finished chunks in {out}")
    bar = None
    if progress if progress is not None else (not quiet and sys.stderr.isatty()):
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), initial=reused, desc="study chunks", unit="chunk")
    finished = set(done)
    try:
        for pi, ci, cols in _iter_executor(study, pending, client):
            name = _part_name(pi, ci)
            _write_part(out, name, _table(study, pi, cols))
            finished.add(name)
            manifest["chunks"] = sorted(finished)
            write_json(out / _MANIFEST, manifest)
            if bar is not None:
                bar.update(1)
            if on_chunk is not None:
                on_chunk(len(finished), len(tasks))
    except KeyboardInterrupt:
        raise StudyInterrupted(len(finished), len(tasks), out) from None
    finally:
        if bar is not None:
            bar.close()

    # results.parquet: the parts in (point, chunk) order, streamed one at a time.
    names = [_part_name(pi, ci) for pi, ci, _, _ in tasks]
    tmp = out / f".results.parquet.{os.getpid()}.tmp"
    writer = None
    try:
        for name in names:
            table = pq.read_table(out / _PARTS / name)
            if writer is None:
                writer = pq.ParquetWriter(tmp, table.schema)
            writer.write_table(table)
    finally:
        if writer is not None:
            writer.close()
    os.chmod(tmp, FILE_MODE)  # 0644 whatever the umask, as the parts and every CLI file
    os.replace(tmp, out / "results.parquet")
    seconds = time.perf_counter() - t0
    summary = _summarise(study, out, reused=reused, computed=len(pending), seconds=seconds)
    _plot(study, out, summary)
    n_rows = pq.ParquetFile(out / "results.parquet").metadata.num_rows
    if not quiet:
        print(f"irslc study: {n_rows} rows ({len(pending)} chunks computed, {reused} reused)"
              f" in {seconds:.1f} s -> {out}/results.parquet")  # fmt: skip
    if not return_frame:
        return None
    import pandas as pd

    df = pd.read_parquet(out / "results.parquet")
    df.attrs.update(reused=reused, computed=len(pending), seconds=seconds)
    return df


def _summarise(study: Study, out: Path, **run: Any) -> dict[str, Any]:
    """Median, p90 and count per grid point and method, read one point at a time."""
    if study.kind == "track":
        return _summarise_track(study, out, **run)
    _, pq = _require_pyarrow()
    cols = ["point", "method", "position_error", "peb", "converged", "energy", "feasible",
            "delivered", "seconds"]  # fmt: skip
    rows = []
    for pi, point in enumerate(study.points()):
        t = pq.read_table(out / "results.parquet", columns=cols, filters=[("point", "==", pi)])
        d = {c: t.column(c).to_numpy(zero_copy_only=False) for c in cols[1:]}
        for m in study.methods:
            sel = d["method"] == m
            err, energy = d["position_error"][sel], d["energy"][sel]
            fin = energy[np.isfinite(energy)]
            rows.append({
                **point, "method": m, "count": int(sel.sum()),
                "converged": float(np.mean(d["converged"][sel])),
                "median_error_m": float(np.median(err)), "p90_error_m": float(np.percentile(err, 90)),
                "median_peb_m": float(np.median(d["peb"][sel])),
                "median_energy_w": float(np.median(fin)) if fin.size else math.nan,
                "feasible": float(np.mean(d["feasible"][sel])),
                "delivered": float(np.mean(d["delivered"][sel])),
                "ms_per_frame": 1e3 * float(np.mean(d["seconds"][sel])),
            })  # fmt: skip
    summary = {"version": _version, "study": study.source, "run": run, "rows": rows}
    write_json(out / "summary.json", summary)
    head = list(study.grid) + ["method", "count", "converged", "median error (m)",
                               "p90 error (m)", "median PEB (m)", "median energy (W)",
                               "feasible", "delivered", "ms/frame"]  # fmt: skip
    lines = [
        f"# irslc study ({_version})", "",
        f"{study.trials} trials per grid point, {len(study.points())} point(s), seed"
        f" {study.seed}; {run['computed']} chunks computed, {run['reused']} reused, "
        f"{run['seconds']:.1f} s.", "",
        "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
    ]  # fmt: skip
    for r in rows:
        vals = [str(r[k]) for k in study.grid] + [
            r["method"], str(r["count"]), f"{100 * r['converged']:.1f} %",
            f"{r['median_error_m']:.3g}", f"{r['p90_error_m']:.3g}", f"{r['median_peb_m']:.3g}",
            f"{r['median_energy_w']:.4g}", f"{100 * r['feasible']:.1f} %",
            f"{100 * r['delivered']:.1f} %", f"{r['ms_per_frame']:.1f}",
        ]  # fmt: skip
        lines.append("| " + " | ".join(vals) + " |")
    from irslc.experiments.common import atomic_write_bytes

    atomic_write_bytes(out / "summary.md", ("\n".join(lines) + "\n").encode())
    return summary


def _track_row(d: dict[str, np.ndarray], frames: int) -> dict[str, Any]:
    """One grid point's figures of a track study (the quantities of ``irslc track``'s summary,
    docs/model.md §10.5): delivery, energy over the oracle, NEES, RMSE, cold share, speed."""
    from irslc.experiments.tracking import nees_interval, nees_ue_interval

    order = np.lexsort((d["frame"], d["trial"]))
    nees = d["nees"][order].reshape(-1, frames)
    feasible = np.isfinite(d["energy_oracle"])
    with np.errstate(invalid="ignore", divide="ignore"):
        over = d["energy"] / d["energy_oracle"] - 1
    over = over[np.isfinite(over)]
    n = int(np.sum(~np.isnan(d["nees"])))
    lo, hi = nees_interval(max(n, 1))
    ue_lo, ue_hi = nees_ue_interval(nees)
    mean = float(np.nanmean(d["nees"])) if n else math.nan
    warm = d["mode"] == "warm"
    return {
        "ues": int(nees.shape[0]), "count": int(d["trial"].size),
        "delivered": float(np.mean(d["delivered"])),
        "delivered_where_oracle_feasible": (
            float(np.mean(d["delivered"][feasible])) if feasible.any() else math.nan
        ),
        "oracle_infeasible": float(np.mean(~feasible)),
        "median_overhead": float(np.median(over)) if over.size else math.nan,
        "p90_overhead": float(np.percentile(over, 90)) if over.size else math.nan,
        "nees_mean": mean, "nees_interval_95": [lo, hi],
        "nees_inside_95": bool(lo <= mean <= hi) if n else None,
        # one UE: no interval (as irslc track's summary)
        "nees_ue_interval_95": [ue_lo, ue_hi] if np.isfinite(ue_lo) else None,
        "rmse_tracked_m": float(np.sqrt(np.mean(d["position_error"] ** 2))),
        "rmse_single_frame_m": float(np.sqrt(np.nanmean(d["fix_error"] ** 2)))
        if np.any(np.isfinite(d["fix_error"])) else math.nan,
        "median_error_tracked_m": float(np.median(d["position_error"])),
        "median_error_single_frame_m": float(np.nanmedian(d["fix_error"]))
        if np.any(np.isfinite(d["fix_error"])) else math.nan,
        "cold_fraction": float(np.mean(~warm)),
        "lost_tracks": int(np.sum(d["status"] == "reinit")),
        "median_locate_ms_warm": float(1e3 * np.median(d["seconds"][warm])) if warm.any()
        else math.nan,
    }  # fmt: skip


def _summarise_track(study: Study, out: Path, **run: Any) -> dict[str, Any]:
    """:func:`_track_row` per grid point, read one point at a time, as JSON and Markdown."""
    _, pq = _require_pyarrow()
    cols = ["trial", "frame", "position_error", "fix_error", "nees", "delivered", "energy",
            "energy_oracle", "mode", "status", "seconds"]  # fmt: skip
    rows = []
    for pi, point in enumerate(study.points()):
        t = pq.read_table(out / "results.parquet", columns=cols, filters=[("point", "==", pi)])
        d = {c: t.column(c).to_numpy(zero_copy_only=False) for c in cols}
        rows.append({**point, **_track_row(d, study.frames)})
    summary = {"version": _version, "study": study.source, "run": run, "rows": rows}
    write_json(out / "summary.json", summary)
    plan = (f"confidence {study.confidence:g}" if study.margin is None
            else f"fixed margin {study.margin:g}")  # fmt: skip
    head = list(study.grid) + ["UEs × frames", "delivered", "delivered (servable)",
                               "energy over oracle: median", "p90", "NEES mean", "χ² 95 %",
                               "RMSE tracked (m)", "RMSE single frame (m)", "cold",
                               "warm locate (ms)"]  # fmt: skip
    lines = [
        f"# irslc track study ({_version})", "",
        f"{study.trials} UEs × {study.frames} frames per grid point, {len(study.points())}"
        f" point(s), seed {study.seed}, planned at {plan}; {run['computed']} chunks computed,"
        f" {run['reused']} reused, {run['seconds']:.1f} s. Servable: the frames where"
        " Algorithm 4 at the true position is feasible.", "",
        "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
    ]  # fmt: skip

    def fmt(v: float, spec: str, scale: float = 1.0, unit: str = "") -> str:
        return f"{scale * v:{spec}}{unit}" if math.isfinite(v) else "—"  # none: no such frame

    for r in rows:
        lo, hi = r["nees_interval_95"]
        vals = [str(r[k]) for k in study.grid] + [
            f"{r['ues']} × {study.frames}", fmt(r["delivered"], ".2f", 100, " %"),
            fmt(r["delivered_where_oracle_feasible"], ".2f", 100, " %"),
            fmt(r["median_overhead"], ".2f", 100, " %"), fmt(r["p90_overhead"], ".2f", 100, " %"),
            fmt(r["nees_mean"], ".3f"), f"[{lo:.3f}, {hi:.3f}]", fmt(r["rmse_tracked_m"], ".3g"),
            fmt(r["rmse_single_frame_m"], ".3g"), fmt(r["cold_fraction"], ".1f", 100, " %"),
            fmt(r["median_locate_ms_warm"], ".2f"),
        ]  # fmt: skip
        lines.append("| " + " | ".join(vals) + " |")
    from irslc.experiments.common import atomic_write_bytes

    atomic_write_bytes(out / "summary.md", ("\n".join(lines) + "\n").encode())
    return summary


def _plot_track(study: Study, out: Path, summary: dict[str, Any]) -> None:
    """RMSE (tracked —, single frame --) and the delivered fraction (all frames —, servable
    --) against the first grid axis, per combination of the other axes; without a grid, the
    error CDFs and the delivered fraction per frame index."""
    from irslc.experiments.common import ecdf, new_figure, save_figure

    fig, ax = new_figure(1, 2, size=(11.0, 4.2))
    a, b = ax[0, 0], ax[0, 1]
    if not study.grid:
        _, pq = _require_pyarrow()
        t = pq.read_table(out / "results.parquet",
                          columns=["frame", "position_error", "fix_error", "delivered"])  # fmt: skip
        d = {c: t.column(c).to_numpy(zero_copy_only=False) for c in t.column_names}
        a.step(*ecdf(d["position_error"]), where="post", label="tracked")
        fix = d["fix_error"][np.isfinite(d["fix_error"])]
        if fix.size:
            a.step(*ecdf(fix), where="post", label="single frame")
        a.set_xscale("log")
        a.set_xlabel("position error (m)")
        a.set_ylabel("CDF")
        per = [np.mean(d["delivered"][d["frame"] == f]) for f in range(study.frames)]
        b.plot(range(study.frames), per, "o-", ms=3)
        b.set_xlabel("frame")
    else:
        first, *rest = list(study.grid)
        xs = list(study.grid[first])
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in xs)
        xv = xs if numeric else list(range(len(xs)))
        for combo in itertools.product(*(study.grid[r] for r in rest)):
            fixed = dict(zip(rest, combo, strict=True))
            sel = [r for r in summary["rows"] if all(r[k] == v for k, v in fixed.items())]
            label = ", ".join(f"{k} = {v}" for k, v in fixed.items()) or None
            (line,) = a.plot(xv, [r["rmse_tracked_m"] for r in sel], "o-", label=label)
            a.plot(xv, [r["rmse_single_frame_m"] for r in sel], "--", color=line.get_color())
            b.plot(xv, [r["delivered"] for r in sel], "o-", color=line.get_color(), label=label)
            b.plot(xv, [r["delivered_where_oracle_feasible"] for r in sel], "--",
                   color=line.get_color())  # fmt: skip
        for x in (a, b):
            if not numeric:
                x.set_xticks(range(len(xs)), [str(v) for v in xs])
            x.set_xlabel(first)
        a.set_yscale("log")
        a.set_ylabel("position RMSE (m): tracked —, single frame --")
        if rest:
            a.legend(fontsize=7)
    b.set_ylabel("delivered: all frames —, servable --" if study.grid else "delivered")
    for x in (a, b):
        x.grid(alpha=0.3, which="both")
    fig.suptitle(f"irslc track study: {study.trials} UEs × {study.frames} frames per point")
    save_figure(fig, out / "study.png")


def _plot(study: Study, out: Path, summary: dict[str, Any]) -> None:
    """The median (solid) and p90 (dashed) error against the first grid axis, per method and
    combination of the other axes; without a grid, the error CDF per method."""
    if study.kind == "track":
        _plot_track(study, out, summary)
        return
    from irslc.experiments.common import ecdf, new_figure, save_figure

    fig, ax = new_figure(1, 1, size=(6.5, 4.2))
    a = ax[0, 0]
    rows = summary["rows"]
    if not study.grid:
        _, pq = _require_pyarrow()
        t = pq.read_table(out / "results.parquet", columns=["method", "position_error"])
        m_col = t.column("method").to_numpy(zero_copy_only=False)
        e_col = t.column("position_error").to_numpy()
        for m in study.methods:
            a.step(*ecdf(e_col[m_col == m]), where="post", label=m)
        a.set_xscale("log")
        a.set_xlabel("position error (m)")
        a.set_ylabel("CDF")
    else:
        first, *rest = list(study.grid)
        xs = list(study.grid[first])
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in xs)
        for m in study.methods:
            for combo in itertools.product(*(study.grid[r] for r in rest)):
                fixed = dict(zip(rest, combo, strict=True))
                sel = [
                    r for r in rows if r["method"] == m and all(r[k] == v for k, v in fixed.items())
                ]
                med = [r["median_error_m"] for r in sel]
                p90 = [r["p90_error_m"] for r in sel]
                xv = xs if numeric else list(range(len(xs)))
                label = m + "".join(f", {k} = {v}" for k, v in fixed.items())
                (line,) = a.plot(xv, med, "o-", label=label)
                a.plot(xv, p90, "--", color=line.get_color(), alpha=0.6)
        if not numeric:
            a.set_xticks(range(len(xs)), [str(v) for v in xs])
        a.set_xlabel(first)
        a.set_ylabel("position error (m): median —, p90 --")
    if study.grid:
        a.set_yscale("log")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=7)
    a.set_title(f"irslc study: {study.trials} trials per point")
    save_figure(fig, out / "study.png")


def connect(scheduler: str | None = None, workers: int | None = None) -> Any:
    """A Dask client, to a scheduler at an address or on a new LocalCluster.

    The LocalCluster has ``workers`` single-threaded processes (the Rust kernels of each use
    ``cores / workers`` threads).

    Parameters
    ----------
    scheduler : str or None, optional
        The address of a running scheduler, e.g. ``tcp://host:8786``; None (the default) starts
        a LocalCluster instead.
    workers : int or None, optional
        The number of worker processes of the LocalCluster, 1..1024; unused with `scheduler`.

    Returns
    -------
    client : distributed.Client
        The client; close it when done.
    cluster : distributed.LocalCluster or None
        The new cluster, None for an address; close it when done.

    Raises
    ------
    StudyError
        When Dask is not installed, `scheduler` is not a non-empty string or cannot be reached,
        or `workers` is not an integer in 1..1024.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise StudyError(
            "--workers/--scheduler need Dask: pip install 'irslc[distributed]'"
        ) from None
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler:
            raise StudyError(
                f"--scheduler: expected an address like tcp://host:8786, got {scheduler!r}"
            )
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError, ValueError) as e:
            raise StudyError(f"--scheduler: cannot reach {scheduler}: {e}") from None
    n = _int("--workers", workers, 1, 1024)
    threads = max(1, (os.cpu_count() or 1) // n)
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
        env={"RAYON_NUM_THREADS": str(threads)},
    )  # fmt: skip
    return Client(cluster), cluster
