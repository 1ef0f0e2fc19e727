"""Recipes: picklable descriptions of fuzz arguments, built inside the worker process.

The parent (pytest, hypothesis) only draws recipes; everything that runs package code — drawing
a trial, simulating an echo, building a ``_core.Frame`` — happens in the isolated worker, so a
Rust abort there is a recorded outcome, never a crash of pytest. ``repr`` of a recipe is exact
(floats by ``repr``, arrays with ``floatmode="unique"``), so a reproducer can be pasted back.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def array_repr(a: np.ndarray) -> str:
    """An exact, pasteable repr (values unique-rounded; huge arrays summarised with a hash)."""
    if a.size > 300:
        h = hash(a.tobytes()) & 0xFFFFFFFF
        return (
            f"<array shape={a.shape} dtype={a.dtype} "
            f"min={np.nanmin(a.real) if a.size and a.dtype.kind in 'fc' else '-'} hash={h:08x}>"
        )
    with np.printoptions(floatmode="unique", threshold=400, linewidth=10_000):
        return "np." + repr(a).replace("\n", "")


def value_repr(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return array_repr(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k!r}: {value_repr(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(value_repr(x) for x in v) + "]"
    if isinstance(v, tuple):
        inner = ", ".join(value_repr(x) for x in v)
        return "(" + inner + ("," if len(v) == 1 else "") + ")"
    return repr(v)


class Recipe:
    """Base: ``build(ctx)`` makes the value in the worker; ``repr`` shows the fields that are
    not at their defaults."""

    def __repr__(self):
        import dataclasses

        parts = []
        for i, f in enumerate(dataclasses.fields(self)):
            v = getattr(self, f.name)
            simple = isinstance(v, (bool, int, float, str, type(None)))
            if i and simple and f.default is not dataclasses.MISSING and v == f.default:
                continue
            parts.append(value_repr(v) if i == 0 else f"{f.name}={value_repr(v)}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def build(self, ctx: dict) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError


def build(v: Any, ctx: dict) -> Any:
    """Resolve recipes inside containers (lists stay lists, tuples stay tuples)."""
    if isinstance(v, Recipe):
        return v.build(ctx)
    if isinstance(v, list):
        return [build(x, ctx) for x in v]
    if isinstance(v, tuple):
        return tuple(build(x, ctx) for x in v)
    if isinstance(v, dict):
        return {k: build(x, ctx) for k, x in v.items()}
    return v


@dataclass(frozen=True, repr=False)
class Arr(Recipe):
    """An array with a layout: "C", "F" (Fortran order) or "strided" (a non-contiguous view)."""

    value: np.ndarray
    layout: str = "C"

    def build(self, ctx):
        a = np.array(self.value, copy=True)
        if self.layout == "F":
            return np.asfortranarray(a)
        if self.layout == "strided":
            return np.stack([a, a], axis=-1)[..., 0] if a.ndim else a
        return np.ascontiguousarray(a)

    def __repr__(self):
        return f"Arr({array_repr(self.value)}, {self.layout!r})"


@dataclass(frozen=True, repr=False)
class Scen(Recipe):
    """``irslc.Scenario.paper().replace(**changes)``."""

    changes: dict = field(default_factory=dict)

    def build(self, ctx):
        import irslc

        key = ("scen", repr(self))
        if key not in ctx:
            ctx[key] = irslc.Scenario.paper().replace(**self.changes)
        return ctx[key]

    def __repr__(self):
        return f"Scen({value_repr(self.changes)})"


@dataclass(frozen=True, repr=False)
class TrialR(Recipe):
    """``irslc.draw_trial(scen, seed, distance=, angle=)``."""

    scen: Scen
    seed: int = 0
    distance: float | None = None
    angle: float | None = None

    def build(self, ctx):
        import irslc

        key = ("trial", repr(self))
        if key not in ctx:
            ctx[key] = irslc.draw_trial(
                self.scen.build(ctx), self.seed, distance=self.distance, angle=self.angle
            )
        return ctx[key]


@dataclass(frozen=True, repr=False)
class EchoR(Recipe):
    """``irslc.simulate_echo(scen, trial, seed, noise=)`` (or ``simulate_echoes`` of ``batch``
    trials), then ``kind``: "normal", "zero" (y ≡ 0), "huge" (y · 1e300) or "tiny" (y · 1e-300)."""

    scen: Scen
    trial: TrialR
    seed: int = 0
    noise: bool = True
    kind: str = "normal"
    batch: int | None = None

    def build(self, ctx):
        import dataclasses

        import irslc

        s = self.scen.build(ctx)
        if self.batch is None:
            e = irslc.simulate_echo(s, self.trial.build(ctx), self.seed, noise=self.noise)
        else:
            trials = irslc.draw_trials(s, self.batch, self.trial.seed)
            e = irslc.simulate_echoes(s, trials, self.seed, noise=self.noise)
        if self.kind == "zero":
            e = dataclasses.replace(e, y=np.zeros_like(e.y))
        elif self.kind == "huge":
            e = dataclasses.replace(e, y=e.y * 1e300)
        elif self.kind == "tiny":
            e = dataclasses.replace(e, y=e.y * 1e-300)
        return e


@dataclass(frozen=True, repr=False)
class Attr(Recipe):
    """``getattr(obj, name)`` (then optionally an array layout / dtype conversion)."""

    obj: Any
    name: str
    layout: str = "C"
    dtype: str | None = None

    def build(self, ctx):
        v = getattr(build(self.obj, ctx), self.name)
        if callable(v) and self.name in ("frame", "state_vector"):
            v = v()
        if isinstance(v, np.ndarray):
            if self.dtype is not None:
                v = v.astype(self.dtype)
            v = Arr(v, self.layout).build(ctx)
        return v


@dataclass(frozen=True, repr=False)
class Gains(Recipe):
    """``irslc.link_gains(scen, trial)``."""

    scen: Scen
    trial: TrialR

    def build(self, ctx):
        import irslc

        return irslc.link_gains(self.scen.build(ctx), self.trial.build(ctx))


@dataclass(frozen=True, repr=False)
class EqGains(Recipe):
    """``trial.equivalent_gains(scen)``, optionally stacked ``batch`` times."""

    scen: Scen
    trial: TrialR
    batch: int | None = None

    def build(self, ctx):
        h = self.trial.build(ctx).equivalent_gains(self.scen.build(ctx))
        return h if self.batch is None else np.tile(h, (self.batch, 1))


@dataclass(frozen=True, repr=False)
class StateVec(Recipe):
    """``trial.state_vector()``, optionally stacked ``batch`` times."""

    trial: TrialR
    batch: int | None = None

    def build(self, ctx):
        p = self.trial.build(ctx).state_vector()
        return p if self.batch is None else np.tile(p, (self.batch, 1))


@dataclass(frozen=True, repr=False)
class Prior(Recipe):
    """``irslc.draw_prior(scen, trial, seed)``, optionally stacked ``batch`` times."""

    scen: Scen
    trial: TrialR
    seed: int = 0
    batch: int | None = None

    def build(self, ctx):
        import irslc

        p = irslc.draw_prior(self.scen.build(ctx), self.trial.build(ctx), self.seed)
        return p if self.batch is None else np.tile(p, (self.batch, 1))


@dataclass(frozen=True, repr=False)
class FrameOf(Recipe):
    """``scen.frame()`` (the ``_core.Frame``)."""

    scen: Scen

    def build(self, ctx):
        return self.scen.build(ctx).frame()


@dataclass(frozen=True, repr=False)
class FrameKw(Recipe):
    """``irslc._core.Frame(**kw)``."""

    kw: dict

    def build(self, ctx):
        from irslc import _core

        return _core.Frame(**build(self.kw, ctx))

    def __repr__(self):
        return f"FrameKw({value_repr(self.kw)})"


@dataclass(frozen=True, repr=False)
class InitOf(Recipe):
    """``_core.InitParams`` of ``irslc.localization.init_params(scen)`` with ``overrides``."""

    scen: Scen
    overrides: dict = field(default_factory=dict)

    def build(self, ctx):
        from irslc import _core

        s = self.scen.build(ctx)
        kw = dict(
            d_min=0.5 * s.min_distance_m,
            d_max=1.2 * s.cell_radius_m,
            angle_min=np.radians(max(s.angle_min_deg - 5.0, 1.0)),
            angle_max=np.radians(min(s.angle_max_deg + 5.0, 179.0)),
            v_min=s.speed_min_mps,
            v_max=s.speed_max_mps,
            extra_length=2.0 * s.cell_radius_m + 10.0,
        )
        kw.update(self.overrides)
        return _core.InitParams(**kw)


@dataclass(frozen=True, repr=False)
class Gen(Recipe):
    """``np.random.default_rng(seed)``."""

    seed: int

    def build(self, ctx):
        return np.random.default_rng(self.seed)


@dataclass(frozen=True, repr=False)
class SeedSeq(Recipe):
    """``np.random.SeedSequence(seed)``."""

    seed: int

    def build(self, ctx):
        return np.random.SeedSequence(self.seed)


@dataclass(frozen=True, repr=False)
class Obj(Recipe):
    """A bare ``object()``."""

    def build(self, ctx):
        return object()


@dataclass(frozen=True, repr=False)
class Toml(Recipe):
    """A temporary TOML file with ``text``; builds to its path (str)."""

    text: str

    def build(self, ctx):
        fd, path = tempfile.mkstemp(suffix=".toml", prefix="irslc-fuzz-")
        with os.fdopen(fd, "w", encoding="utf-8", errors="surrogatepass") as fh:
            fh.write(self.text)
        ctx.setdefault("_files", []).append(path)
        return path


@dataclass(frozen=True, repr=False)
class Call:
    """One fuzz call: ``fn`` is a dotted name ("irslc.allocate", "irslc._core.Problem.dual_bound",
    "irslc.Scenario", "irslc.Scenario.replace" with the scenario first, ...)."""

    fn: str
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)

    def __repr__(self):
        parts = [value_repr(a) for a in self.args]
        parts += [f"{k}={value_repr(v)}" for k, v in self.kwargs.items()]
        return f"{self.fn}({', '.join(parts)})"
