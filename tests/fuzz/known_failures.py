"""Failures of the package, each with one reproducer (a regression test once closed) and, while open, a matcher.

``KNOWN`` entries with ``open=True`` run as ``xfail(strict=True)`` tests: when the package is
fixed the test XPASSes, which fails the run: then set ``open=False`` (the reproducer stays as a
regression test) and delete the entry's matcher. ``match_known`` tells the CI profile which
fuzz outcomes are already accounted for; any other failure fails the CI profile.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from fuzz_harness import Outcome
from fuzz_recipes import Arr, Attr, Call, EchoR, EqGains, FrameOf, Gains, InitOf, Scen, TrialR

PAPER = Scen({})
TRIAL = TrialR(PAPER, 1)
ECHO = EchoR(PAPER, TRIAL, 2)
BATCH = EchoR(PAPER, TRIAL, 2, True, "normal", 1)


@dataclass(frozen=True)
class Known:
    id: str
    cls: str  # the outcome class of the reproducer today
    call: Call
    #: which fuzz outcomes this failure accounts for (an open entry's; deleted when it closes)
    matches: Callable[[Outcome], bool] | None = None
    issue: str = "issue 10"
    open: bool = True
    long_only: bool = False
    timeout: float | None = None

    def __post_init__(self) -> None:
        if self.open and self.matches is None:
            raise ValueError(f"known failure {self.id!r} is open and needs a matcher")


# Matchers for the open entries (a closed entry has none).
def _fn(*names: str) -> Callable[[Outcome], bool]:
    return lambda o: o.fn in names


def _all(*preds) -> Callable[[Outcome], bool]:
    return lambda o: all(p(o) for p in preds)


def _cls(*classes: str) -> Callable[[Outcome], bool]:
    return lambda o: o.cls in classes


def _detail(pattern: str) -> Callable[[Outcome], bool]:
    return lambda o: re.search(pattern, o.detail) is not None


def _repro(pattern: str) -> Callable[[Outcome], bool]:
    return lambda o: re.search(pattern, o.repro) is not None


_DUAL_PANIC_COM = [1.0, 1e-30, 0.0, 1e-310, 1e12, 1e-12, 2.2250738585072014e-308, 1e-12, 1e307,
                   1e30, 1.7976931348623157e308, 1e300, 1e-12, 1e30, 1.7976931348623157e308,
                   2.2250738585072014e-308, 1e-310, 1e30, 1.0, 1.7976931348623157e308,
                   1.7976931348623157e308]  # fmt: skip
_DUAL_PANIC_RAD = [1e-310, 1e-12, 2.2250738585072014e-308, 5e-324, 1.7976931348623157e308,
                   1.7976931348623157e308, 2.2250738585072014e-308, 1.7976931348623157e308, 1e-30,
                   1e12, 1e12, 1e300, 1.0, 1e12, 1e300, 0.0, 1e-12, 1e-300,
                   1.7976931348623157e308, 1e-300, 1e307]  # fmt: skip


def _core_proposed(n_paths: int, init: InitOf) -> Call:
    """``_core.locate_batch`` of Algorithm 1 on the paper batch."""
    frames = (FrameOf(PAPER), Attr(BATCH, "y"), Attr(BATCH, "x"))
    return Call("irslc._core.locate_batch", (*frames, "proposed", n_paths, init))


KNOWN: list[Known] = [
    # --- location ---
    Known(
        "locate-max-iter-1e6-tol-0-slow",
        "hang",
        Call(
            "irslc.locate",
            (
                Scen(
                    _FAR := {
                        "n_rx": 8,
                        "n_scatterers": 3,
                        "bandwidth_hz": 1000.0,
                        "bs_axis_deg": -3600.0,
                        "bs_position_m": (1e7, -1e7),
                        "beam_offset_deg": 0.0,
                    }
                ),
                EchoR(Scen(_FAR), TrialR(Scen(_FAR)), noise=False),
            ),
            {"method": "proposed", "max_iter": 1_000_000, "tol": 0.0},
        ),  # fmt: skip
        issue="new (long fuzz run, session 6): Algorithm 1 with max_iter = 10**6 and tol = 0 on a"
        " 1000 km scene ran past the 20 s watchdog (a non-identifiable fit crawling along its"
        " valley: 65 s of CPU for the million attempts); now max_iter ≤ 10**5 (a named error"
        " above) and every fit polls the batch's cancel token (docs/model.md §4, §7)",
        open=False,
    ),
    Known(
        "core-locate-d_max-inf",
        "panic",
        _core_proposed(2, InitOf(PAPER, {"d_max": math.inf})),
        open=False,
    ),
    Known(
        "core-locate-d_max-1e6-alloc-panic",
        "panic",
        _core_proposed(2, InitOf(PAPER, {"d_max": 1e6})),
        issue="new (fuzz suite): a 4 GB grid is allocated, unwrap() panics on failure",
        open=False,
    ),
    Known(
        "core-locate-n_paths-2**31",
        "hang",
        _core_proposed(2**31, InitOf(PAPER)),
        timeout=5.0,
        open=False,
    ),
    Known(
        "esprit-zero-echo-converged-at-origin",
        "converged_off_scene",
        Call("irslc.locate", (PAPER, EchoR(PAPER, TRIAL, 2, True, "zero")), {"method": "esprit"}),
        open=False,
    ),
    Known(
        "music-huge-echo-converged-at-origin",
        "converged_off_scene",
        Call("irslc.locate", (PAPER, EchoR(PAPER, TRIAL, 2, False, "huge")), {"method": "music"}),
        issue="new (fuzz suite): y · 1e300 overflows the covariance",
        open=False,
    ),
    Known(
        "core-subspace-huge-echo-nan",
        "non_finite_output",
        Call(
            "irslc._core.locate_batch",
            (
                FrameOf(PAPER),
                Attr(EchoR(PAPER, TRIAL, 2, False, "huge", 1), "y"),
                Attr(EchoR(PAPER, TRIAL, 2, False, "huge", 1), "x"),
                "music",
                2,
            ),
        ),  # fmt: skip
        issue="new (fuzz suite)",
        open=False,
    ),
    Known(
        "one-plus-one-antennas-converged-off",
        "converged_off_scene",
        Call(
            "check.converged_is_identifiable",
            (
                Scen({"n_tx": 1, "n_rx": 1}),
                TrialR(Scen({"n_tx": 1, "n_rx": 1}), 1),
                EchoR(Scen({"n_tx": 1, "n_rx": 1}), TrialR(Scen({"n_tx": 1, "n_rx": 1}), 1), 2),
            ),
        ),
        open=False,
    ),
    Known(
        "max_iter-10**30-overflow",
        "unnamed_error",
        Call("irslc.locate", (PAPER, ECHO), {"max_iter": 10**30}),
        open=False,
    ),
    # --- the _core bindings' argument extraction ---
    Known(
        "core-float32-not-an-instance-of-ndarray",
        "unnamed_error",
        Call(
            "irslc._core.Problem.dual_bound",
            (Arr(np.ones(3, np.float32)), Arr(np.ones(3, np.float32)), 1.0, 1.0, 1.0),
        ),
        open=False,
    ),
    Known(
        "core-wrong-scalar-type-unnamed",
        "unnamed_error",
        Call(
            "irslc._core.Problem.allocate",
            (np.ones(2),) * 2 + (1.0,) * 3 + ("waterfill",),
            {"eta": "1"},
        ),  # fmt: skip
        issue="new (fuzz suite): pyo3 extraction errors do not name the argument",
        open=False,
    ),
    Known(
        "core-negative-int-overflow-unnamed",
        "unnamed_error",
        Call(
            "irslc._core.Frame",
            (),
            dict(
                carrier_hz=6e10,
                subcarrier_spacing_hz=781250.0,
                n_sub=10,
                n_sym=10,
                n_tx=-1,
                n_rx=8,
                symbol_time_s=1.28e-06,
                spacing_m=0.0025,
                c=3e8,
            ),
        ),  # fmt: skip
        issue="new (fuzz suite)",
        open=False,
    ),
    # --- the public API's input checks ---
    Known(
        "public-wrong-type-attribute-error",
        "unnamed_error",
        Call("irslc.locate", (None, ECHO)),
        issue="new (fuzz suite): locate, locate_batch, transmit_block, draw_prior, plan_allocation",
        open=False,
    ),
    Known(
        "public-wrong-type-python-error",
        "unnamed_error",
        Call("irslc.simulate_echoes", (PAPER, 5, 0)),
        issue="new (fuzz suite)",
        open=False,
    ),
    Known(
        "simulate_echoes-no-trials",
        "unnamed_error",
        Call("irslc.simulate_echoes", (PAPER, [], 0)),
        issue="new (fuzz suite): the empty p/h arrays are float64, not complex",
        open=False,
    ),
    Known(
        "from_toml-int-is-a-file-descriptor",
        "unnamed_error",
        Call("irslc.Scenario.from_toml", (3,)),
        issue="new (fuzz suite): open(int) reads that fd (from_toml(0) reads stdin); a bad path"
        " (None, '') gives Python's unnamed OSError/TypeError",
        open=False,
    ),
    Known(
        "plan_allocation-estimate-at-the-bs-blames-direction",
        "unnamed_error",
        Call("irslc.planning.plan_allocation", (PAPER, TRIAL), {"estimate": [0.0, 0.0]}),
        issue="new (fuzz suite)",
        open=False,
    ),
    Known(
        "draw_trial-subnormal-distance-inf-gain",
        "non_finite_output",
        Call("irslc.draw_trial", (PAPER, 0), {"distance": 5e-324}),
        issue="new (fuzz suite): alphas = 1/(2d)² overflows",
        open=False,
    ),
    # --- allocation ---
    Known(
        "allocate-huge-gain-feasible-with-rate-inf",
        "non_finite_output",
        Call(
            "irslc.allocate",
            (np.array([1e307]), np.array([1.0])),
            {"eta": 0.0, "c_min": 1e4, "i_min": 0.0, "p_max": 50.0},
        ),
        open=False,
    ),
    Known(
        "dual_bound-infeasible-with-a-feasible-allocation",
        "bound_inverted",
        Call(
            "irslc.dual_bound",
            (np.array([1e308]), np.array([1.0])),
            {"c_min": 15.0, "i_min": 0.0, "p_max": 50.0},
        ),
        issue="new (fuzz suite): lower = inf (status infeasible) above a feasible upper",
        open=False,
    ),
    Known(
        "dual_bound-extreme-gains-sort-panic",
        "panic",
        Call(
            "irslc.dual_bound",
            (np.array(_DUAL_PANIC_COM), np.array(_DUAL_PANIC_RAD)),
            {"c_min": 1e4, "i_min": 1e-12, "p_max": 728.9544974348775},
        ),
        open=False,
    ),
    Known(
        "bisection-subnormal-gain-nan-power",
        "non_finite_output",
        Call("irslc._core.alloc_subset", (np.array([5e-324, 1.0]), 1.0, 50.0, "bisection")),
        open=False,
    ),
    Known(
        "allocate-mask-of-wrong-length-blames-gamma",
        "unnamed_error",
        Call(
            "irslc.allocate",
            (np.ones(3), np.ones(3)),
            {"c_min": 1.0, "i_min": 1.0, "p_max": 1.0, "subcarriers": np.ones(2, bool)},
        ),
        issue="new (fuzz suite): the argument is `subcarriers`",
        open=False,
    ),
    Known(
        "waterfill-huge-gain-feasible-but-short",
        "feasible_but_short",
        Call(
            "irslc._core.alloc_subset",
            (np.array([1.0, 8.1025442074986723e307]), 1e4, 985.0, "exact"),
        ),
        issue="new (fuzz suite): P·g overflows to inf, so any rate looks reachable",
        open=False,
    ),
    Known(
        "core-crlb-huge-state-nan",
        "non_finite_output",
        Call(
            "irslc._core.crlb",
            (FrameOf(PAPER), Attr(ECHO, "x"), Arr(np.full(7, 1e308)), EqGains(PAPER, TRIAL), 1e-14),
        ),
        issue="new (fuzz suite)",
        open=False,
    ),
    Known(
        "plan_allocation-8192-carriers-slow",
        "hang",
        Call(
            "irslc.planning.plan_allocation",
            (
                Scen(
                    _SLOW := {
                        "n_symbols": 8,
                        "n_carriers": 8192,
                        "delay_spread_s": 1e-15,
                        "speed_of_light_mps": 1e6,
                        "beam_offset_deg": 0.0,
                    }
                ),
                TrialR(Scen(_SLOW), 60487902),
                Attr(TrialR(Scen(_SLOW), 60487902), "ue_position"),
            ),
            {"etas": None, "power": "uniform"},
        ),  # fmt: skip
        issue="new (fuzz suite): more than the 20 s watchdog for N = 8192 (the exact sweep"
        " with uniform power was O(N²) passes; now incremental sums along the chain of splits,"
        " docs/model.md §6.4)",
        open=False,
    ),
    Known(
        "raca2-8192-carriers-waterfill-slow",
        "hang",
        Call(
            "irslc._core.Problem.raca",
            (
                Attr(
                    Gains(
                        Scen(
                            _W := {
                                "n_sense_subcarriers": 3,
                                "n_symbols": 1,
                                "n_carriers": 8192,
                                "eta_max": 1e7,
                            }
                        ),
                        trial=TrialR(Scen(_W), seed=396),
                    ),
                    name="sinr_com",
                ),
                Attr(Gains(Scen(_W), trial=TrialR(Scen(_W), seed=396)), name="sinr_rad"),
                200.0,
                550.0,
                50.0,
                "RACA2",
                None,
                3,
                322,
            ),
        ),  # fmt: skip
        issue="new (long fuzz run, session 5): the exact sweep with water-filling was O(N) per"
        " split, O(N²) per call (2.3–2.9 s of CPU time at N = 8192, past the 20 s watchdog on the"
        " loaded machine); now a Fenwick tree along the chain of splits, O(log² N) per split"
        " (docs/model.md §6.4)",
        open=False,
    ),
    Known(
        "sweep-8192-carriers-bisection-slow",
        "hang",
        Call(
            "irslc._core.Problem.sweep",
            (
                Attr(
                    Gains(
                        Scen(_B := {"n_rx": 3, "n_scatterers": 4, "n_carriers": 8192}),
                        trial=TrialR(Scen(_B), seed=148),
                    ),
                    name="sinr_com",
                ),
                Attr(Gains(Scen(_B), trial=TrialR(Scen(_B), seed=148)), name="sinr_rad"),
                1e-310,
                550.0,
                0.001,
                "waterfill_bisection",
                None,
            ),
        ),  # fmt: skip
        issue="new (long fuzz run, session 6): the exact sweep with *bisection* water-filling"
        " solved each split by the full path (up to 200 passes over the subset), O(N²)"
        " passes at N = 8192; now the chain of docs/model.md §6.4 serves it too (the winner is"
        " re-solved by bisection)",
        open=False,
    ),
    Known(
        "core-columns-1e308-parameters-non-finite",
        "non_finite_output",
        Call(
            "irslc._core.columns",
            (
                FrameOf(Scen(_C := {"n_downlink_taps": 64, "beam_offset_deg": 89.999})),
                Attr(EchoR(Scen(_C), TrialR(Scen(_C), seed=9585), seed=33, noise=False), name="x"),
                Arr(np.array([1e308] * 7), "C"),
            ),
        ),  # fmt: skip
        issue="new (long fuzz run, session 6): _core.columns at parameters of 1e308 returned"
        " NaN/inf columns (the delay and Doppler phases overflow); now a named error on p, or"
        " on x / h when the products overflow (docs/model.md §4, *Domain of the kernel*)",
        open=False,
    ),
    Known(
        "dual_bound-min-normal-c_min-called-infeasible",
        "bound_inverted",
        Call(
            "irslc.dual_bound",
            (
                np.array([0.048943900142600125, 0.0011119230319535918, 0.04511005492003906]),
                np.array([0.031032411202784452, 11.31954345555579, 6.6716765326245]),
            ),
            {"c_min": 2.2250738585072014e-308, "i_min": 41.51061360026611, "p_max": 1e300},
        ),
        issue="new (long fuzz run, session 7, 2 calls): C_min at the smallest normal float with"
        " P_max = 1e300: the relaxation's fraction C_min / cap was subnormal, the greedy fell"
        " short of C_min and called the instance infeasible (lower = inf above a feasible"
        " upper); the fractional step now meets C_min exactly (docs/model.md §6.7)",
        open=False,
    ),
    # fixed since the earlier campaign: regression tests
    Known(
        "dual_bound-tiny-gains-hang",
        "hang",
        Call(
            "irslc.dual_bound",
            (np.array([1e-30]), np.array([5e-324])),
            {"c_min": 10.0, "i_min": 1e-300, "p_max": 1e300},
        ),
        open=False,
        timeout=5.0,
    ),
]


def match_known(o: Outcome) -> Known | None:
    for k in KNOWN:
        if k.open and k.matches is not None and k.matches(o):
            return k
    return None
