"""Hypothesis strategies: one per public function of ``irslc`` and per ``irslc._core`` function.

Each strategy draws a :class:`fuzz_recipes.Call`. About half the calls are valid but extreme
(scenarios at the edges of ``Scenario.limits()``, subnormal / huge gains, zero-length arrays,
float32 / int / Fortran-order / non-contiguous arrays where any real array is accepted); the
rest replace one argument by a bad value (None, str, lists, NaN, inf, 1e308, 5e-324, 10**30,
2**63, complex, object arrays, wrong shapes, wrong layouts). Sizes that *claim* to be huge are
scalar arguments only: no array built here holds more than a few thousand elements.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from fuzz_recipes import (
    Arr,
    Attr,
    Call,
    EchoR,
    EqGains,
    FrameKw,
    FrameOf,
    Gains,
    Gen,
    InitOf,
    Obj,
    Prior,
    Scen,
    SeedSeq,
    StateVec,
    Toml,
    TrialR,
)
from hypothesis import strategies as st

import irslc

SCENARIO_FIELDS = {f.name: f for f in dataclasses.fields(irslc.Scenario)}
LIMITS = irslc.Scenario.limits()
DEFAULT = irslc.Scenario.paper()

# ---------------------------------------------------------------------------------------------
# Bad values

BAD_FLOATS = [
    math.nan,
    math.inf,
    -math.inf,
    -1.0,
    0.0,
    -0.0,
    5e-324,
    2.2250738585072014e-308,
    1e-310,
    1e308,
    1.7976931348623157e308,
    -1e308,
]
BAD_INTS = [-1, 0, 2**31, 2**32 + 1, 2**63 - 1, 2**63, 2**64, 10**30, -(2**63)]
BAD_TYPES = [None, "1", "", [1.0], [], (1.0, 2.0), 1j, 1.0 + 0.5j, True, Obj(), {"a": 1}]


@functools.cache
def bad_scalar() -> st.SearchStrategy:
    return st.sampled_from(BAD_FLOATS + BAD_INTS + BAD_TYPES + [1.5, np.float32(1.5)])


def _float_variants(a: np.ndarray) -> list:
    """The same values in other dtypes and layouts (all acceptable to the public API)."""
    return [
        Arr(a.astype(np.float32)),
        Arr(a.astype(np.int64)) if np.all(np.isfinite(a)) and np.all(np.abs(a) < 2**62) else Arr(a),
        Arr(a, "strided"),
        Arr(a, "F"),
        a.tolist(),
    ]


def bad_array(a: np.ndarray) -> st.SearchStrategy:
    """A bad version of a real array ``a`` (wrong dtype / shape / values / layout / type)."""
    base = np.asarray(a, dtype=np.float64)
    opts = [
        None,
        "array",
        3.0,
        Arr(base.astype(np.complex128) + 1j),
        Arr(base.astype(object)),
        Arr(np.zeros((0,) + base.shape[1:])),
        Arr(base.reshape(base.shape + (1,))),
        Arr(base.ravel()[:-1] if base.size else np.ones(2)),
        [[1.0, 2.0], [3.0]],
        Arr(base.astype(np.float32)),
        Arr(base, "F"),
        Arr(base, "strided"),
    ]
    if base.size:
        for v in (math.nan, math.inf, -1.0, 5e-324, 1e308):
            b = base.copy()
            b.flat[0] = v
            opts.append(Arr(b))
    return st.sampled_from(opts)


def mutate(kw: dict, pools: dict) -> st.SearchStrategy:
    """Replace one argument of ``kw`` by a value of its bad pool."""

    @st.composite
    def _m(draw):
        keys = [k for k in kw if k in pools]
        if not keys:
            return kw
        k = draw(st.sampled_from(sorted(keys)))
        out = dict(kw)
        out[k] = draw(pools[k])
        return out

    return _m()


# ---------------------------------------------------------------------------------------------
# Scenarios


@functools.cache
def _extreme_float(name: str) -> st.SearchStrategy:
    lo, hi = LIMITS[name]
    rule = SCENARIO_FIELDS[name].metadata["check"]
    d = getattr(DEFAULT, name)
    vals = [d]
    if lo is not None:
        vals.append(float(lo))
    elif rule == "pos":
        vals.append(1e-3)
    elif rule == "nonneg":
        vals.append(0.0)
    if hi is not None:
        vals.append(float(hi))
    opts = [st.sampled_from(vals)]
    if lo is not None and hi is not None and lo > 0:
        opts.append(
            st.floats(math.log10(lo), math.log10(hi))
            .map(lambda e: float(10**e))
            .filter(lambda v: lo <= v <= hi)
        )
    return st.one_of(*opts)


FLOAT_FIELDS = [
    n
    for n, f in SCENARIO_FIELDS.items()
    if f.metadata["check"] in ("pos", "nonneg", "finite") and n not in ("bs_axis_deg",)
]


_SMALL = st.sampled_from([1, 2, 3, 5, 8, 16])
_SMALL_HEAVY = st.sampled_from([1, 2, 3, 4, 8])
_K = st.sampled_from([0, 1, 2, 4, 8, 32])
_K_HEAVY = st.sampled_from([0, 1, 2, 3])
_N_CARRIERS = st.sampled_from([16, 128, 1024, 8192])
_TAPS = st.sampled_from([0, 1, 64])
_FIELD_LISTS = [st.lists(st.sampled_from(FLOAT_FIELDS), max_size=k, unique=True) for k in range(5)]
_AXES = st.sampled_from([-3600.0, -90.0, 37.5, 180.0, 3600.0])
_POSITIONS = st.sampled_from([(1e7, -1e7), (-3.5, 2.0), (0.0, 1e6)])
_ANGLE_PAIRS = st.lists(st.floats(1e-6, 180 - 1e-6), min_size=2, max_size=2)
_OFFSETS = st.sampled_from([-89.999, 0.0, 45.0, 89.999])
_INTS = [st.integers(0, k) for k in range(6)]
_BOOL = st.booleans()


@st.composite
def scenario_changes(draw, heavy: bool = False) -> dict:
    """Changes to the paper scenario, extreme but valid (checked by constructing it)."""
    ch: dict = {}
    small = _SMALL_HEAVY if heavy else _SMALL
    for name in ("n_sense_subcarriers", "n_symbols", "n_tx", "n_rx"):
        if draw(_BOOL):
            ch[name] = draw(small)
    if draw(_BOOL):
        ch["n_scatterers"] = draw(_K_HEAVY if heavy else _K)
    if not heavy and draw(_INTS[3]) == 0:
        ch["n_carriers"] = draw(_N_CARRIERS)
    if draw(_INTS[3]) == 0:
        ch["n_downlink_taps"] = draw(_TAPS)
    n_float = draw(_INTS[4])
    for name in draw(_FIELD_LISTS[n_float]):
        ch[name] = draw(_extreme_float(name))
    if draw(_INTS[4]) == 0:
        ch["bs_axis_deg"] = draw(_AXES)
    if draw(_INTS[4]) == 0:
        ch["bs_position_m"] = draw(_POSITIONS)
    if draw(_INTS[4]) == 0:
        a, b = sorted(draw(_ANGLE_PAIRS))
        if a < b:
            ch["angle_min_deg"], ch["angle_max_deg"] = a, b
    if draw(_INTS[5]) == 0:
        ch["beam"] = "paper"
    if draw(_INTS[5]) == 0:
        ch["beam_offset_deg"] = draw(_OFFSETS)
    # the relations the scenario checks, made to hold
    n_c = ch.get("n_carriers", DEFAULT.n_carriers)
    if ch.get("n_sense_subcarriers", DEFAULT.n_sense_subcarriers) > n_c:
        ch["n_sense_subcarriers"] = n_c
    r = ch.get("cell_radius_m", DEFAULT.cell_radius_m)
    if heavy and r > 200:
        ch["cell_radius_m"] = r = 200.0  # the initialiser's search grid grows with R²
    if ch.get("min_distance_m", DEFAULT.min_distance_m) >= r:
        ch["min_distance_m"] = r / 2
    lo, hi = (
        ch.get("speed_min_mps", DEFAULT.speed_min_mps),
        ch.get("speed_max_mps", DEFAULT.speed_max_mps),
    )
    if lo > hi:
        ch["speed_min_mps"], ch["speed_max_mps"] = hi, lo
    if ch.get("eta_min", DEFAULT.eta_min) >= ch.get("eta_max", DEFAULT.eta_max):
        ch.pop("eta_min", None)
        ch.pop("eta_max", None)
    taps = ch.get("n_downlink_taps", DEFAULT.n_downlink_taps)
    if taps * n_c * max(ch.get("n_tx", 8), ch.get("n_rx", 8)) > 2**21:
        ch["n_downlink_taps"] = 1
    if ch.get("n_eta", DEFAULT.n_eta) > 10_000:
        ch["n_eta"] = 10_000
    try:
        irslc.Scenario.paper().replace(**ch)
    except irslc.InvalidInputError:
        return {}
    return ch


@functools.cache
def scen(heavy: bool = False) -> st.SearchStrategy:
    return scenario_changes(heavy).map(Scen)


@st.composite
def world(draw, heavy: bool = False, batch: int | None = None):
    """(Scen, TrialR, EchoR) of one valid, possibly extreme, scene."""
    s = draw(scen(heavy))
    t = TrialR(s, draw(st.integers(0, 2**32)))
    kind = draw(st.sampled_from(["normal"] * 6 + ["zero", "huge", "tiny"]))
    e = EchoR(s, t, draw(st.integers(0, 1000)), draw(st.booleans()), kind, batch)
    return s, t, e


@functools.cache
def seeds() -> st.SearchStrategy:
    return st.one_of(
        st.none(),
        st.integers(0, 2**64),
        st.integers(0, 100).map(Gen),
        st.integers(0, 100).map(SeedSeq),
    )


@functools.cache
def bad_rng() -> st.SearchStrategy:
    return st.sampled_from([-1, 1.5, "seed", Obj(), 2**200, [1, 2], math.nan, np.float64(2.0)])


@functools.cache
def small_floats() -> st.SearchStrategy:
    return st.floats(-1e3, 1e3, allow_nan=False)


# ---------------------------------------------------------------------------------------------
# Public API: scenario


@st.composite
def scenario_value(draw, name: str):
    f = SCENARIO_FIELDS[name]
    if draw(st.booleans()):
        d = draw(scenario_changes())
        if name in d:
            return d[name]
    rule = f.metadata["check"]
    if rule.startswith("int"):
        return draw(st.sampled_from([0, 1, -1, 2**31, 10**30, 1.0, True, "8", None, 4096, 65537]))
    if rule == "vec2":
        return draw(st.sampled_from([(0.0, 0.0), (1.0,), (math.nan, 0), "ab", None, (1e8, 0)]))
    if rule == "beam":
        return draw(st.sampled_from(["steered", "paper", "Paper", "", None, 1]))
    return draw(bad_scalar())


@st.composite
def call_scenario(draw) -> Call:
    names = draw(st.lists(st.sampled_from(sorted(SCENARIO_FIELDS)), max_size=4, unique=True))
    kw = {n: draw(scenario_value(n)) for n in names}
    if draw(st.integers(0, 9)) == 0:
        kw["no_such_field"] = 1.0
    return Call("irslc.Scenario", (), kw)


@st.composite
def call_replace(draw) -> Call:
    base = draw(scen())
    c = draw(call_scenario())
    return Call("irslc.Scenario.replace", (base,), c.kwargs)


def _toml_scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_scalar(x) for x in v) + "]"
    return '"?"'


@st.composite
def call_from_toml(draw) -> Call:
    kind = draw(st.integers(0, 9))
    if kind == 0:
        path = draw(st.sampled_from(["/nonexistent/irslc.toml", "", "/", None, 3, b"x.toml"]))
        return Call("irslc.Scenario.from_toml", (path,))
    c = draw(call_scenario())
    lines = [f"{k} = {_toml_scalar(v)}" for k, v in c.kwargs.items() if not isinstance(v, Obj)]
    extra = draw(
        st.sampled_from(
            [
                "",
                "n_rx = = 3",
                "[table]\nx = 1",
                "n_tx = 99999999999999999999",
                "\x00",
                "n_tx = 1e3",
            ]
        )
    )
    return Call("irslc.Scenario.from_toml", (Toml("\n".join(lines + [extra]) + "\n"),))


# ---------------------------------------------------------------------------------------------
# Public API: scenes, echoes, gains


def _call(fn: str, pos: list[str], kw: dict) -> Call:
    return Call(
        fn, tuple(kw[p] for p in pos if p in kw), {k: v for k, v in kw.items() if k not in pos}
    )


def _maybe_bad(draw, kw: dict, pools: dict) -> dict:
    if draw(st.integers(0, 9)) < 5:
        return kw
    return draw(mutate(kw, pools))


SCEN_BAD = st.sampled_from([None, "paper", Obj(), {"n_tx": 1}, 3])


@st.composite
def call_draw_trial(draw) -> Call:
    s = draw(scen())
    kw = {"scenario": s, "rng": draw(seeds())}
    if draw(st.booleans()):
        kw["distance"] = draw(st.sampled_from([1e-300, 5e-324, 1.0, 10.0, 500.0, 100000.0]))
    if draw(st.booleans()):
        kw["angle"] = draw(st.sampled_from([1e-300, 1e-9, 0.3, math.pi / 2, math.pi - 1e-12]))
    pools = {
        "scenario": SCEN_BAD,
        "rng": bad_rng(),
        "distance": bad_scalar(),
        "angle": bad_scalar(),
    }
    return _call("irslc.draw_trial", ["scenario", "rng"], _maybe_bad(draw, kw, pools))


@st.composite
def call_draw_trials(draw) -> Call:
    s = draw(scen())
    kw = {"scenario": s, "n": draw(st.sampled_from([0, 1, 3])), "rng": draw(seeds())}
    pools = {
        "scenario": SCEN_BAD,
        "n": st.sampled_from(BAD_INTS + BAD_TYPES + [1.0]),
        "rng": bad_rng(),
    }
    return _call("irslc.draw_trials", ["scenario", "n", "rng"], _maybe_bad(draw, kw, pools))


TRIAL_BAD = st.sampled_from([None, "trial", Obj(), 0, [1.0, 2.0]])


@st.composite
def call_simulate_echo(draw) -> Call:
    s, t, _ = draw(world())
    kw = {"scenario": s, "trial": t, "rng": draw(seeds()), "noise": draw(st.booleans())}
    if draw(st.booleans()):
        kw["beam"] = draw(st.sampled_from(["steered", "paper"]))
    if draw(st.booleans()):
        kw["prior_direction"] = draw(st.sampled_from([0.0, 1e-300, 1.0, math.pi, 1e300, -1e6]))
    pools = {
        "scenario": SCEN_BAD,
        "trial": TRIAL_BAD,
        "rng": bad_rng(),
        "beam": st.sampled_from(["Steered", "", None, 1, "paper "]),
        "prior_direction": bad_scalar(),
        "noise": st.sampled_from([None, "yes", 2, math.nan]),
    }
    return _call("irslc.simulate_echo", ["scenario", "trial", "rng"], _maybe_bad(draw, kw, pools))


@st.composite
def call_simulate_echoes(draw) -> Call:
    s, t, _ = draw(world())
    n = draw(st.integers(0, 3))
    trials = [TrialR(s, t.seed + i) for i in range(n)]
    kw = {"scenario": s, "trials": trials, "rng": draw(seeds()), "noise": draw(st.booleans())}
    if draw(st.booleans()):
        kw["prior_directions"] = [draw(st.sampled_from([0.1, 1.0, 3.0])) for _ in range(n)]
    pools = {
        "scenario": SCEN_BAD,
        "trials": st.sampled_from([None, [None], "abc", [TrialR(Scen({"n_scatterers": 3}))], 5]),
        "rng": bad_rng(),
        "prior_directions": st.sampled_from([[math.nan] * n, [1.0] * (n + 1), "x", [None] * n]),
        "beam": st.sampled_from(["x", None, 0]),
    }
    return _call(
        "irslc.simulate_echoes", ["scenario", "trials", "rng"], _maybe_bad(draw, kw, pools)
    )


@st.composite
def call_transmit_block(draw) -> Call:
    s = draw(scen())
    kw = {"scenario": s, "rng": draw(seeds())}
    beam = draw(st.sampled_from([None, "steered", "paper"]))
    if beam is not None:
        kw["beam"] = beam
    kw["direction"] = draw(st.sampled_from([None, 0.0, 0.5, math.pi, 1e300, -1e-300]))
    pools = {
        "scenario": SCEN_BAD,
        "rng": bad_rng(),
        "beam": st.sampled_from(["x", 1, None]),
        "direction": bad_scalar(),
    }
    return _call("irslc.transmit_block", ["scenario", "rng"], _maybe_bad(draw, kw, pools))


@st.composite
def call_link_gains(draw) -> Call:
    s, t, _ = draw(world())
    kw = {"scenario": s, "trial": t}
    if draw(st.booleans()):
        kw["direction"] = draw(st.sampled_from([0.0, 1e-300, 1.0, math.pi, 1e300, -7.0]))
    pools = {"scenario": SCEN_BAD, "trial": TRIAL_BAD, "direction": bad_scalar()}
    return _call("irslc.link_gains", ["scenario", "trial"], _maybe_bad(draw, kw, pools))


# ---------------------------------------------------------------------------------------------
# Public API: location


def _frame_array(draw, e: EchoR, name: str):
    layout = draw(st.sampled_from(["C"] * 4 + ["F", "strided"]))
    dtype = draw(st.sampled_from([None] * 4 + ["complex64"]))
    return Attr(e, name, layout, dtype)


FRAME_BAD = st.sampled_from(
    [None, "y", 1.0, Arr(np.zeros((2, 2))), Arr(np.zeros((0, 10, 10, 8), complex)),
     Arr(np.full((10, 10, 8), np.nan + 0j)), [[1.0]], Arr(np.zeros((10, 10, 8), object))]
)  # fmt: skip
METHOD_BAD = st.sampled_from(["MUSIC", "", None, 1, "proposed "])
ITER_BAD = st.sampled_from([0, -1, 10**30, 2**63, 2**64, 1.5, None, "200", True, math.nan])


@st.composite
def call_locate(draw) -> Call:
    s, t, e = draw(world(heavy=True))
    method = draw(st.sampled_from(["proposed", "proposed", "music", "esprit"]))
    kw: dict = {"scenario": s, "method": method}
    if draw(st.integers(0, 3)) == 0:
        kw["echo"] = _frame_array(draw, e, "y")
        kw["x"] = _frame_array(draw, e, "x")
    else:
        kw["echo"] = e
    if draw(st.booleans()):
        kw["prior"] = Prior(s, t, draw(st.integers(0, 100)))
    if draw(st.integers(0, 3)) == 0:
        kw["max_iter"] = draw(st.sampled_from([1, 2, 10**6]))
    if draw(st.integers(0, 3)) == 0:
        kw["tol"] = draw(st.sampled_from([0.0, 5e-324, 1.0, 1e300]))
    pools = {
        "echo": st.sampled_from([None, "echo", 1.0, Obj(), EchoR(s, t, 0, True, "normal", 2)]),
        "scenario": SCEN_BAD,
        "method": METHOD_BAD,
        "prior": st.sampled_from(
            [
                None,
                Arr(np.array([0.0, -10.0, 1.0])),
                Arr(np.array([math.nan, 1.0, 0.0])),
                Arr(np.array([1.0, 2.0])),
                [1.0, 10.0, 1e308],
                "p",
                Arr(np.array([1e308, 1e308, 0.0])),
            ]
        ),  # fmt: skip
        "max_iter": ITER_BAD,
        "tol": bad_scalar(),
        "x": FRAME_BAD,
    }
    kw = _maybe_bad(draw, kw, pools)
    return _call("irslc.locate", ["scenario", "echo"], kw)


@st.composite
def call_locate_batch(draw) -> Call:
    n = draw(st.sampled_from([0, 1, 2, 3]))
    s, t, e = draw(world(heavy=True, batch=n))
    method = draw(st.sampled_from(["proposed", "proposed", "music", "esprit"]))
    kw: dict = {"scenario": s, "method": method}
    kw["echoes"] = e if draw(st.booleans()) else (Attr(e, "y", "F"), Attr(e, "x", "strided"))
    if n and draw(st.booleans()):
        kw["priors"] = Prior(s, t, draw(st.integers(0, 100)), batch=n)
    pools = {
        "echoes": st.sampled_from([None, (1, 2, 3), "e", (None, None), Obj()]),
        "scenario": SCEN_BAD,
        "method": METHOD_BAD,
        "priors": st.sampled_from([Arr(np.zeros((n + 1, 3))), Arr(np.ones((n, 2))), "x", 1.0]),
        "max_iter": ITER_BAD,
        "tol": bad_scalar(),
    }
    kw = _maybe_bad(draw, kw, pools)
    return _call("irslc.locate_batch", ["scenario", "echoes"], kw)


@st.composite
def call_draw_prior(draw) -> Call:
    s, t, _ = draw(world())
    kw = {"scenario": s, "trial": t, "rng": draw(seeds().filter(lambda r: r is not None))}
    if draw(st.booleans()):
        kw["sigma_position"] = draw(st.sampled_from([0.0, 1e-300, 1.0, 1e300]))
    if draw(st.booleans()):
        kw["sigma_speed"] = draw(st.sampled_from([0.0, 1e300, 2.0]))
    pools = {
        "scenario": SCEN_BAD,
        "trial": TRIAL_BAD,
        "rng": bad_rng(),
        "sigma_position": bad_scalar(),
        "sigma_speed": bad_scalar(),
    }
    return _call("irslc.draw_prior", ["scenario", "trial", "rng"], _maybe_bad(draw, kw, pools))


@st.composite
def call_crlb(draw) -> Call:
    s, t, e = draw(world(heavy=True))
    kw = {"scenario": s, "trial": t, "echo": e}
    pools = {
        "scenario": SCEN_BAD,
        "trial": st.sampled_from([None, TrialR(Scen({"n_scatterers": 5}))]),
        "echo": st.sampled_from([None, EchoR(s, t, 0, True, "normal", 2), "echo"]),
    }
    return _call("irslc.crlb", ["scenario", "trial", "echo"], _maybe_bad(draw, kw, pools))


# ---------------------------------------------------------------------------------------------
# Public API: allocation

EDGE_GAINS = [0.0, 5e-324, 1e-310, 2.2250738585072014e-308, 1e-300, 1e-30, 1e-12, 1.0, 1e12,
              1e30, 1e300, 1e307, 1.7976931348623157e308]  # fmt: skip


@functools.cache
def gain_values() -> st.SearchStrategy:
    return st.one_of(
        st.floats(-3, 12).map(lambda e: float(10**e)),
        st.floats(-3, 12).map(lambda e: float(10**e)),
        st.sampled_from(EDGE_GAINS),
        st.floats(0, 1e308, allow_subnormal=True),
    )


@st.composite
def gain_pair(draw, allow_link: bool = True):
    """Two equal-length SINR arrays (synthetic or from ``link_gains``), as recipes/arrays."""
    if allow_link and draw(st.integers(0, 4)) == 0:
        s, t, _ = draw(world())
        g = Gains(s, t)
        return Attr(g, "sinr_com"), Attr(g, "sinr_rad"), s
    n = draw(st.sampled_from([0, 1, 2, 3, 4, 7, 16, 64, 128]))
    if n <= 4:
        sc = np.array([draw(gain_values()) for _ in range(n)], dtype=np.float64)
        sr = np.array([draw(gain_values()) for _ in range(n)], dtype=np.float64)
    else:  # long arrays from a drawn seed and edge-value share: cheap to generate
        rng = np.random.default_rng(draw(st.integers(0, 2**32)))
        share = draw(st.sampled_from([0.0, 0.05, 0.3, 1.0]))
        sc, sr = (10.0 ** rng.uniform(-3, 12, n) for _ in range(2))
        for a in (sc, sr):
            edge = rng.random(n) < share
            a[edge] = rng.choice(EDGE_GAINS, size=int(edge.sum()))
    layout = draw(st.sampled_from(["C"] * 6 + ["F", "strided", "f32", "list"]))
    if layout in ("F", "strided"):
        return Arr(sc, layout), Arr(sr, layout), None
    if layout == "f32" and np.all(sc < 3e38) and np.all(sr < 3e38):
        return Arr(sc.astype(np.float32)), Arr(sr.astype(np.float32)), None
    if layout == "list":
        return sc.tolist(), sr.tolist(), None
    return sc, sr, None


@functools.cache
def targets() -> st.SearchStrategy:
    return st.one_of(
        st.sampled_from([0.0, 1e-12, 1.0, 10.0, 200.0, 550.0, 1e4, 1e9, 1e300]),
        st.floats(0, 2000),
    )


@functools.cache
def p_maxes() -> st.SearchStrategy:
    return st.one_of(st.sampled_from([1e-30, 1e-3, 1.0, 50.0, 1e9, 1e300]), st.floats(1e-3, 1e3))


@st.composite
def problem(draw) -> dict:
    sc, sr, s = draw(gain_pair())
    if s is not None and draw(st.booleans()):
        c, i, p = 200.0, 550.0, 50.0
    else:
        c, i, p = draw(targets()), draw(targets()), draw(p_maxes())
    return {"sinr_com": sc, "sinr_rad": sr, "c_min": c, "i_min": i, "p_max": p}


def problem_pools(kw: dict) -> dict:
    a = kw["sinr_com"]
    a = np.asarray(a, dtype=float) if isinstance(a, (np.ndarray, list)) else np.ones(3)
    return {
        "sinr_com": bad_array(a),
        "sinr_rad": bad_array(a),
        "c_min": bad_scalar(),
        "i_min": bad_scalar(),
        "p_max": bad_scalar(),
    }


POWER_BAD = st.sampled_from(["Waterfill", "", None, 3, "waterfill_bisection"])


def _n_of(x) -> int:
    if isinstance(x, np.ndarray):
        return x.shape[0]
    if isinstance(x, list):
        return len(x)
    if isinstance(x, Arr):
        return x.value.shape[0]
    return -1


@st.composite
def call_allocate(draw) -> Call:
    kw = draw(problem())
    kw["power"] = draw(st.sampled_from(["waterfill", "uniform"]))
    rule = draw(st.sampled_from(["sinr", "sinr", "random", "mask"]))
    eta = draw(st.sampled_from([0.0, 5e-324, 1e-3, 1.0, 1e3, 1e300, math.inf]))
    if rule == "sinr":
        kw["eta"] = eta
    elif rule == "random":
        kw["subcarriers"] = "random"
        kw["rng"] = draw(seeds())
        if draw(st.booleans()):
            kw["n_com"] = draw(st.integers(0, 4))
        else:
            kw["eta"] = eta
    else:
        n = _n_of(kw["sinr_com"])
        if n < 0:
            kw["eta"] = 1.0
        else:
            kw["subcarriers"] = np.array([draw(st.booleans()) for _ in range(n)], dtype=bool)
    pools = problem_pools(kw) | {
        "eta": bad_scalar(),
        "power": POWER_BAD,
        "subcarriers": st.sampled_from(["eta", None, Arr(np.ones(3)), Arr(np.ones(200, bool)), 1]),
        "rng": bad_rng(),
        "n_com": st.sampled_from([-1, 10**30, 2**64, 1.5, True, None, 1000]),
    }
    return _call("irslc.allocate", ["sinr_com", "sinr_rad"], _maybe_bad(draw, kw, pools))


@functools.cache
def etas_strategy() -> st.SearchStrategy:
    return st.one_of(
        st.none(),
        st.none(),
        st.sampled_from(
            [np.array([1.0]), np.geomspace(1e-3, 1e7, 50), np.array([0.0, 5e-324, 1e308]),
             np.array([1e300, 1.0, 1e-300])]
        ),
    )  # fmt: skip


ETAS_BAD = st.sampled_from(
    [Arr(np.array([])), Arr(np.array([math.nan])), Arr(np.array([-1.0])), Arr(np.array([math.inf])),
     "etas", Arr(np.ones((2, 2))), [1.0, None]]
)  # fmt: skip


@st.composite
def call_minimize_energy(draw) -> Call:
    kw = draw(problem())
    kw["etas"] = draw(etas_strategy())
    kw["power"] = draw(st.sampled_from(["waterfill", "uniform"]))
    pools = problem_pools(kw) | {"etas": ETAS_BAD, "power": POWER_BAD}
    return _call("irslc.minimize_energy", ["sinr_com", "sinr_rad"], _maybe_bad(draw, kw, pools))


@st.composite
def call_raca(draw) -> Call:
    kw = draw(problem())
    kw["name"] = draw(st.sampled_from(["RACA1", "RACA2", "RACA3"]))
    kw["etas"] = draw(etas_strategy())
    kw["rng"] = draw(seeds())
    kw["draws"] = draw(st.sampled_from([1, 2, 7, 100]))
    pools = problem_pools(kw) | {
        "name": st.sampled_from(["raca1", "RACA4", None, 1]),
        "etas": ETAS_BAD,
        "rng": bad_rng(),
        "draws": st.sampled_from([0, -1, 10**7 + 1, 10**30, 1.5, None, True]),
    }
    kw = _maybe_bad(draw, kw, pools)
    return _call("irslc.raca", ["name", "sinr_com", "sinr_rad"], kw)


@st.composite
def call_dual_bound(draw) -> Call:
    kw = draw(problem())
    kw = _maybe_bad(draw, kw, problem_pools(kw))
    return _call("irslc.dual_bound", ["sinr_com", "sinr_rad"], kw)


@st.composite
def call_plan_allocation(draw) -> Call:
    s, t, _ = draw(world())
    kw: dict = {"scenario": s, "trial": t}
    est = draw(st.integers(0, 4))
    if est == 1:
        kw["estimate"] = Attr(t, "ue_position")
    elif est == 2:
        kw["estimate"] = Attr(t, "ue_position", "strided")
    elif est == 3:
        kw["estimate"] = draw(
            st.sampled_from(
                [[1.0, 10.0], [0.0, 0.0], [1e300, 1e300], [5e-324, 5e-324], [3.0, -4.0]]
            )
        )
    kw["etas"] = draw(etas_strategy())
    kw["power"] = draw(st.sampled_from(["waterfill", "uniform"]))
    pools = {
        "scenario": SCEN_BAD,
        "trial": TRIAL_BAD,
        "estimate": st.sampled_from([[math.nan, 1.0], [1.0], "here", [[1.0, 2.0]], [1j, 1.0]]),
        "etas": ETAS_BAD,
        "power": POWER_BAD,
    }
    return _call(
        "irslc.planning.plan_allocation",
        ["scenario", "trial", "estimate"],
        _maybe_bad(draw, kw, pools),
    )


# ---------------------------------------------------------------------------------------------
# irslc._core


def frame_kw(s: irslc.Scenario) -> dict:
    return s.frame_kwargs()


@st.composite
def call_core_frame(draw) -> Call:
    ch = draw(scenario_changes())
    kw = frame_kw(irslc.Scenario.paper().replace(**ch))
    pools = {k: bad_scalar() for k in kw} | {
        "n_sub": st.sampled_from(BAD_INTS + [1.5, None]),
        "n_sym": st.sampled_from(BAD_INTS + [None]),
        "n_tx": st.sampled_from(BAD_INTS),
        "n_rx": st.sampled_from(BAD_INTS),
        "origin": st.sampled_from([(math.nan, 0.0), (1.0,), None, (1e308, 1e308)]),
        "axis": st.sampled_from([(0.0, 0.0), (math.inf, 0.0), (3.0, 4.0), None, (1.0, 0.0, 0.0)]),
    }
    return Call("irslc._core.Frame", (), _maybe_bad(draw, kw, pools))


INIT_FIELDS = ["d_min", "d_max", "angle_min", "angle_max", "v_min", "v_max", "extra_length",
               "d_step", "angle_step", "n_v", "n_starts"]  # fmt: skip


@st.composite
def call_core_init(draw) -> Call:
    kw = dict(d_min=2.5, d_max=60.0, angle_min=0.1, angle_max=3.0, v_min=0.0, v_max=20.0,
              extra_length=110.0)  # fmt: skip
    if draw(st.booleans()):
        kw["d_step"] = draw(st.sampled_from([1e-3, 0.5, 1e3]))
    pools = {k: bad_scalar() for k in INIT_FIELDS} | {
        "n_v": st.sampled_from(BAD_INTS),
        "n_starts": st.sampled_from(BAD_INTS),
    }
    kw = _maybe_bad(draw, kw, pools)
    if draw(st.integers(0, 3)) == 0:
        kw[draw(st.sampled_from(["d_step", "angle_step", "n_v", "n_starts"]))] = draw(
            st.sampled_from([1e-300, 2**40, 0, 1])
        )
    return Call("irslc._core.InitParams", (), kw)


def _core_frame_pools(s: Scen) -> dict:
    return {
        "frame": st.sampled_from([None, "frame", Obj(), FrameKw(frame_kw(DEFAULT) | {"n_tx": 3})]),
    }


def _bad_frame_arr() -> st.SearchStrategy:
    return st.sampled_from(
        [None, "x", Arr(np.zeros((10, 10, 8))), Arr(np.zeros((10, 10, 8), np.complex64)),
         Arr(np.zeros((10, 10, 8), object)), Arr(np.zeros((0, 10, 8), complex)),
         Arr(np.full((10, 10, 8), complex(math.nan, 0))), Arr(np.zeros((10, 10, 8), complex), "F"),
         Arr(np.zeros((10, 10, 8), complex), "strided"), [[[0j]]], Arr(np.zeros((1, 1), complex))]
    )  # fmt: skip


def _bad_vec() -> st.SearchStrategy:
    return st.sampled_from(
        [None, "p", Arr(np.zeros(0)), Arr(np.zeros(7, np.float32)), Arr(np.full(7, math.nan)),
         Arr(np.full(7, 1e308)), Arr(np.zeros(7), "strided"), Arr(np.zeros(7, complex)),
         Arr(np.zeros((7, 1))), [0.0] * 7, Arr(np.zeros(7, int))]
    )  # fmt: skip


@st.composite
def call_core_columns(draw, with_h: bool = False) -> Call:
    s, t, e = draw(world(heavy=True))
    kw = {"frame": FrameOf(s), "x": Attr(e, "x"), "p": StateVec(t)}
    pos = ["frame", "x", "p"]
    if with_h:
        kw["h"] = EqGains(s, t)
        pos.append("h")
    pools = _core_frame_pools(s) | {"x": _bad_frame_arr(), "p": _bad_vec(), "h": _bad_vec()}
    fn = "irslc._core.columns_and_jacobian" if with_h else "irslc._core.columns"
    return _call(fn, pos, _maybe_bad(draw, kw, pools))


@st.composite
def call_core_echo_batch(draw) -> Call:
    n = draw(st.sampled_from([0, 1, 2, 3]))
    s, t, e = draw(world(heavy=True, batch=n))
    kw = {"frame": FrameOf(s), "x": Attr(e, "x"), "p": StateVec(t, n), "h": EqGains(s, t, n)}
    pools = _core_frame_pools(s) | {
        "x": st.sampled_from(
            [Attr(e, "x", "F"), Attr(e, "x", "strided"), None, Arr(np.zeros((n, 1)))]
        ),
        "p": st.sampled_from([Arr(np.zeros((n, 1))), Arr(np.zeros((n + 1, 7))), None, "p"]),
        "h": st.sampled_from([Arr(np.zeros((n, 1), complex)), Arr(np.zeros((n, 3))), None]),
    }
    return _call("irslc._core.echo_batch", ["frame", "x", "p", "h"], _maybe_bad(draw, kw, pools))


N_PATHS_BAD = st.sampled_from([-1, 0, 5, 2**31, 2**32, 2**63 - 1, 2**64, 10**30, 1.5, None, "2"])


def _init_bad() -> st.SearchStrategy:
    return st.sampled_from([None, "init", Obj(), {"d_min": 1.0}])


@st.composite
def call_core_locate_proposed(draw) -> Call:
    n = draw(st.sampled_from([0, 1, 2]))
    s, t, e = draw(world(heavy=True, batch=n))
    k = s.changes.get("n_scatterers", DEFAULT.n_scatterers)
    kw: dict = {
        "frame": FrameOf(s),
        "y": Attr(e, "y"),
        "x": Attr(e, "x"),
        "n_paths": k,
        "init": InitOf(s),
    }
    if n and draw(st.booleans()):
        kw["priors"] = Prior(s, t, 1, batch=n)
    if draw(st.integers(0, 3)) == 0:
        kw["max_iter"] = draw(st.sampled_from([0, 1, 5, 10**6]))
    if draw(st.integers(0, 3)) == 0:
        kw["tol"] = draw(st.sampled_from([0.0, 1e-300, 1.0]))
    if draw(st.integers(0, 5)) == 0:
        kw["init"] = InitOf(
            s, {draw(st.sampled_from(["d_max", "extra_length", "v_max"])): draw(
                st.sampled_from([math.inf, 1e308, 1e6])
            )}
        )  # fmt: skip
    pools = _core_frame_pools(s) | {
        "y": st.sampled_from([Attr(e, "y", "F"), Attr(e, "y", "strided"), Attr(e, "y", "C", "complex64"),
                              None, Arr(np.zeros((n, 1, 1, 1), complex)), Attr(e, "x")]),
        "x": st.sampled_from([Attr(e, "x", "strided"), Attr(e, "y"), None,
                              Arr(np.full((n, 10, 10, 8), complex(math.nan, 0)))]),
        "n_paths": N_PATHS_BAD,
        "init": _init_bad(),
        "priors": st.sampled_from([Arr(np.zeros((n, 3))), Arr(np.full((n, 3), math.nan)),
                                   Arr(np.zeros((n, 2))), Arr(np.full((n, 3), 1e308)), "p"]),
        "max_iter": ITER_BAD,
        "tol": bad_scalar(),
    }  # fmt: skip
    kw = _maybe_bad(draw, kw, pools)
    return _call("irslc._core.locate_batch", ["frame", "y", "x", "method", "n_paths", "init"], kw)


@st.composite
def call_core_fit_state(draw) -> Call:
    s, t, e = draw(world(heavy=True))
    kw = {"frame": FrameOf(s), "y": Attr(e, "y"), "x": Attr(e, "x"), "p0": StateVec(t)}
    if draw(st.integers(0, 3)) == 0:
        kw["max_iter"] = draw(st.sampled_from([0, 1, 10**6]))
    if draw(st.integers(0, 3)) == 0:
        kw["tol"] = draw(st.sampled_from([0.0, 1.0]))
    pools = _core_frame_pools(s) | {
        "y": _bad_frame_arr(),
        "x": _bad_frame_arr(),
        "p0": _bad_vec(),
        "max_iter": ITER_BAD,
        "tol": bad_scalar(),
    }
    return _call("irslc._core.fit_state", ["frame", "y", "x", "p0"], _maybe_bad(draw, kw, pools))


@st.composite
def call_core_subspace(draw) -> Call:
    n = draw(st.sampled_from([0, 1, 2]))
    s, t, e = draw(world(heavy=True, batch=n))
    k = s.changes.get("n_scatterers", DEFAULT.n_scatterers)
    kw = {
        "frame": FrameOf(s),
        "y": Attr(e, "y"),
        "x": Attr(e, "x"),
        "method": draw(st.sampled_from(["music", "esprit"])),
        "n_paths": k,
    }
    pools = _core_frame_pools(s) | {
        "y": st.sampled_from([Attr(e, "y", "F"), Attr(e, "y", "C", "complex64"), None]),
        "x": st.sampled_from([Attr(e, "x", "strided"), None]),
        "n_paths": N_PATHS_BAD,
        "method": st.sampled_from(["MUSIC", None, 1]),
    }
    kw = _maybe_bad(draw, kw, pools)
    return _call("irslc._core.locate_batch", ["frame", "y", "x", "method", "n_paths"], kw)


@st.composite
def call_core_crlb(draw) -> Call:
    s, t, e = draw(world(heavy=True))
    kw = {
        "frame": FrameOf(s),
        "x": Attr(e, "x"),
        "p": StateVec(t),
        "h": EqGains(s, t),
        "noise_variance": draw(st.sampled_from([1e-14, 1e-300, 5e-324, 1.0, 1e300])),
    }
    pools = _core_frame_pools(s) | {
        "x": _bad_frame_arr(),
        "p": _bad_vec(),
        "h": _bad_vec(),
        "noise_variance": bad_scalar(),
    }
    return _call(
        "irslc._core.crlb", ["frame", "x", "p", "h", "noise_variance"], _maybe_bad(draw, kw, pools)
    )


def _core_problem(draw) -> dict:
    """A problem with C-contiguous float64 arrays (what the core is documented to take)."""
    kw = draw(problem())
    for k in ("sinr_com", "sinr_rad"):
        v = kw[k]
        if isinstance(v, list):
            kw[k] = np.array(v, dtype=float)
        elif isinstance(v, Arr):
            kw[k] = Arr(v.value.astype(np.float64))
    return kw


def _core_pools(kw: dict) -> dict:
    return problem_pools(kw) | {"power": POWER_BAD}


@st.composite
def call_core_alloc_subset(draw) -> Call:
    g = draw(gain_pair(allow_link=False))[0]
    if isinstance(g, list):
        g = np.array(g, dtype=float)
    elif isinstance(g, Arr):
        g = Arr(g.value.astype(np.float64))
    kw = {
        "g": g,
        "target": draw(targets()),
        "p_max": draw(p_maxes()),
        "method": draw(st.sampled_from(["exact", "bisection", "uniform"])),
    }
    a = g.value if isinstance(g, Arr) else g
    pools = {
        "g": bad_array(a),
        "target": bad_scalar(),
        "p_max": bad_scalar(),
        "method": st.sampled_from(["Exact", None, ""]),
    }
    return _call(
        "irslc._core.alloc_subset", ["g", "target", "p_max", "method"], _maybe_bad(draw, kw, pools)
    )


CORE_POWER = st.sampled_from(["waterfill", "waterfill_bisection", "uniform"])


#: ``_core.Problem``'s arguments come first in a call of one of its methods (fuzz_worker.py).
PROBLEM = ["sinr_com", "sinr_rad", "c_min", "i_min", "p_max"]


def _problem_call(draw, method: str, pos: list[str], kw: dict, pools: dict) -> Call:
    return _call(f"irslc._core.Problem.{method}", PROBLEM + pos, _maybe_bad(draw, kw, pools))


@st.composite
def call_core_alloc_split(draw) -> Call:
    kw = _core_problem(draw)
    n = _n_of(kw["sinr_com"])
    kw["gamma"] = np.array([draw(st.booleans()) for _ in range(max(n, 0))], dtype=bool)
    kw["power"] = draw(CORE_POWER)
    pools = _core_pools(kw) | {
        "gamma": st.sampled_from([Arr(np.ones(n + 1, bool)), Arr(np.ones(max(n, 0))), None])
    }
    return _problem_call(draw, "allocate", ["power"], kw, pools)


@st.composite
def call_core_alloc_eta(draw) -> Call:
    kw = _core_problem(draw)
    kw["eta"] = draw(st.sampled_from([0.0, 5e-324, 1.0, 1e3, 1e300]))
    kw["power"] = draw(CORE_POWER)
    return _problem_call(draw, "allocate", ["power"], kw, _core_pools(kw) | {"eta": bad_scalar()})


@st.composite
def call_core_alloc_random(draw) -> Call:
    kw = _core_problem(draw)
    kw["n_com"] = draw(st.integers(0, 5))
    kw["seed"] = draw(st.integers(0, 2**64 - 1))
    kw["power"] = draw(CORE_POWER)
    pools = _core_pools(kw) | {
        "n_com": st.sampled_from([-1, 2**64, 10**30, 1000, None]),
        "seed": st.sampled_from([-1, 2**64, 1.5, None]),
    }
    return _problem_call(draw, "allocate", ["power"], kw, pools)


@st.composite
def call_core_alloc_sweep(draw) -> Call:
    kw = _core_problem(draw)
    kw["etas"] = draw(etas_strategy())
    kw["power"] = draw(CORE_POWER)
    pools = _core_pools(kw) | {"etas": ETAS_BAD}
    return _problem_call(draw, "sweep", ["power", "etas"], kw, pools)


@st.composite
def call_core_alloc_raca(draw) -> Call:
    kw = _core_problem(draw)
    kw["name"] = draw(st.sampled_from(["RACA1", "RACA2", "RACA3"]))
    kw["etas"] = draw(etas_strategy())
    kw["draws"] = draw(st.sampled_from([1, 3, 50]))
    kw["seed"] = draw(st.integers(0, 2**64 - 1))
    pools = _core_pools(kw) | {
        "name": st.sampled_from(["raca2", None]),
        "etas": ETAS_BAD,
        "draws": st.sampled_from([0, -1, 10**7 + 1, 2**64, 10**30]),
        "seed": st.sampled_from([-1, 2**64]),
    }
    return _problem_call(draw, "raca", ["name", "etas", "draws", "seed"], kw, pools)


@st.composite
def call_core_alloc_dual(draw) -> Call:
    kw = _core_problem(draw)
    return _problem_call(draw, "dual_bound", [], kw, _core_pools(kw))


#: Target name → strategy of its calls; the CI profile's example count per target.
TARGETS: dict[str, tuple[st.SearchStrategy, int]] = {
    "irslc.Scenario": (call_scenario(), 60),
    "irslc.Scenario.replace": (call_replace(), 40),
    "irslc.Scenario.from_toml": (call_from_toml(), 40),
    "irslc.draw_trial": (call_draw_trial(), 40),
    "irslc.draw_trials": (call_draw_trials(), 25),
    "irslc.simulate_echo": (call_simulate_echo(), 40),
    "irslc.simulate_echoes": (call_simulate_echoes(), 25),
    "irslc.transmit_block": (call_transmit_block(), 30),
    "irslc.link_gains": (call_link_gains(), 30),
    "irslc.locate": (call_locate(), 40),
    "irslc.locate_batch": (call_locate_batch(), 25),
    "irslc.draw_prior": (call_draw_prior(), 25),
    "irslc.crlb": (call_crlb(), 30),
    "irslc.allocate": (call_allocate(), 80),
    "irslc.minimize_energy": (call_minimize_energy(), 60),
    "irslc.raca": (call_raca(), 50),
    "irslc.dual_bound": (call_dual_bound(), 60),
    "irslc.planning.plan_allocation": (call_plan_allocation(), 25),
    "irslc._core.Frame": (call_core_frame(), 40),
    "irslc._core.InitParams": (call_core_init(), 40),
    "irslc._core.columns": (call_core_columns(), 25),
    "irslc._core.columns_and_jacobian": (call_core_columns(True), 25),
    "irslc._core.echo_batch": (call_core_echo_batch(), 25),
    "irslc._core.locate_batch": (st.one_of(call_core_locate_proposed(), call_core_subspace()), 55),
    "irslc._core.fit_state": (call_core_fit_state(), 25),
    "irslc._core.crlb": (call_core_crlb(), 25),
    "irslc._core.alloc_subset": (call_core_alloc_subset(), 50),
    "irslc._core.Problem.allocate": (
        st.one_of(call_core_alloc_split(), call_core_alloc_eta(), call_core_alloc_random()),
        120,
    ),
    "irslc._core.Problem.sweep": (call_core_alloc_sweep(), 40),
    "irslc._core.Problem.raca": (call_core_alloc_raca(), 40),
    "irslc._core.Problem.dual_bound": (call_core_alloc_dual(), 50),
}
