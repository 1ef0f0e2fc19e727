"""Failures of the package that exist today, each with one reproducer and a matcher.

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
from fuzz_recipes import Arr, Attr, Call, EchoR, FrameOf, InitOf, Scen, TrialR

PAPER = Scen({})
TRIAL = TrialR(PAPER, 1)
ECHO = EchoR(PAPER, TRIAL, 2)
BATCH = EchoR(PAPER, TRIAL, 2, True, "normal", 1)


@dataclass(frozen=True)
class Known:
    id: str
    cls: str  # the outcome class of the reproducer today
    call: Call
    matches: Callable[[Outcome], bool]
    issue: str = "issue 10"
    open: bool = True
    long_only: bool = False
    timeout: float | None = None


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


KNOWN: list[Known] = [
    Known(
        "core-locate-d_max-inf",
        "panic",
        Call(
            "irslc._core.locate_proposed_batch",
            (
                FrameOf(PAPER),
                Attr(BATCH, "y"),
                Attr(BATCH, "x"),
                2,
                InitOf(PAPER, {"d_max": math.inf}),
            ),
        ),
        _all(_fn("irslc._core.locate_proposed_batch"), _cls("panic", "abort"), _repro("inf")),
    ),
    Known(
        "core-locate-n_paths-2**31",
        "hang",
        Call(
            "irslc._core.locate_proposed_batch",
            (FrameOf(PAPER), Attr(BATCH, "y"), Attr(BATCH, "x"), 2**31, InitOf(PAPER)),
        ),
        _all(_fn("irslc._core.locate_proposed_batch"), _cls("hang", "abort", "panic")),
        timeout=5.0,
    ),
    Known(
        "esprit-zero-echo-converged-at-origin",
        "converged_off_scene",
        Call("irslc.locate", (EchoR(PAPER, TRIAL, 2, True, "zero"), PAPER), {"method": "esprit"}),
        _all(_cls("converged_off_scene")),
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
        lambda o: False,
    ),
    Known(
        "max_iter-10**30-overflow",
        "unnamed_error",
        Call("irslc.locate", (ECHO, PAPER), {"max_iter": 10**30}),
        _all(_cls("unnamed_error"), _detail("^OverflowError")),
    ),
    Known(
        "core-float32-not-an-instance-of-ndarray",
        "unnamed_error",
        Call(
            "irslc._core.alloc_dual",
            (Arr(np.ones(3, np.float32)), Arr(np.ones(3, np.float32)), 1.0, 1.0, 1.0),
        ),
        _all(_cls("unnamed_error"), _detail("is not an instance of")),
    ),
    Known(
        "allocate-huge-gain-feasible-with-rate-inf",
        "non_finite_output",
        Call(
            "irslc.allocate",
            (np.array([1e307]), np.array([1.0])),
            {"eta": 0.0, "c_min": 1e4, "i_min": 0.0, "p_max": 50.0},
        ),
        _all(_cls("non_finite_output", "feasible_but_short")),
    ),
    Known(
        "dual_bound-tiny-gains-hang",
        "hang",
        Call(
            "irslc.dual_bound",
            (np.array([1e-30]), np.array([5e-324])),
            {"c_min": 10.0, "i_min": 1e-300, "p_max": 1e300},
        ),
        _all(_fn("irslc.dual_bound", "irslc._core.alloc_dual"), _cls("hang")),
        timeout=5.0,
    ),
    Known(
        "dual_bound-subnormal-gain-panic",
        "panic",
        Call(
            "irslc.dual_bound",
            (np.array([5e-324, 1.0]), np.array([1.0, 5e-324])),
            {"c_min": 1.0, "i_min": 1.0, "p_max": 50.0},
        ),
        _all(_fn("irslc.dual_bound", "irslc._core.alloc_dual"), _cls("panic", "abort")),
    ),
    Known(
        "bisection-subnormal-gain-nan-power",
        "non_finite_output",
        Call("irslc._core.alloc_subset", (np.array([5e-324]), 1.0, 50.0, "bisection")),
        _all(_cls("non_finite_output"), _repro("bisection")),
    ),
]


def match_known(o: Outcome) -> Known | None:
    for k in KNOWN:
        if k.open and k.matches(o):
            return k
    return None
