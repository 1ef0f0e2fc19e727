"""Issue 10 item 6: the fuzz suite (see tests/fuzz/README.md).

Every public function of ``irslc`` and every ``irslc._core`` function is called with
hypothesis-drawn arguments in an isolated worker process. Per call the property is: a *named*
error (InvalidInputError / ValueError / TypeError naming the argument) or a finite, honest
result. ``IRSLC_FUZZ`` unset: the bounded, derandomised CI profile; ``IRSLC_FUZZ=long``: at
least ``IRSLC_FUZZ_CALLS`` (default 100000) calls in total, counts printed, failures written to
``IRSLC_FUZZ_FAILURES`` (default tests/fuzz/last_failures.json).

Failures that exist today are *known* (``known_failures.py``): the CI profile tolerates a fuzz
outcome that matches a known failure, and each known failure has its own
``xfail(strict=True)`` test running its reproducer, which flips to a failure the day it is
fixed (then delete the entry).
"""

from __future__ import annotations

import os
import time

import pytest
from fuzz_harness import Outcome, failures_json
from fuzz_strategies import TARGETS
from hypothesis import HealthCheck, Phase, given, settings
from known_failures import KNOWN, match_known

LONG = os.environ.get("IRSLC_FUZZ", "") == "long"
TOTAL_CALLS = int(os.environ.get("IRSLC_FUZZ_CALLS", "100000"))
#: The CI profile's share of the example counts of ``TARGETS`` (≤ 3 min on the 2-core machine).
CI_SCALE = float(os.environ.get("IRSLC_FUZZ_CI_SCALE", "0.7"))
#: Optional time budget of the long profile (s), shared by the targets like the calls.
BUDGET = float(os.environ.get("IRSLC_FUZZ_SECONDS", "0"))
#: Targets whose calls build scenes and echoes or run the locators (tens of ms each): the long
#: profile gives them a tenth of the share of the cheap ones.
HEAVY = {
    "irslc.simulate_echo", "irslc.simulate_echoes", "irslc.link_gains", "irslc.locate",
    "irslc.locate_batch", "irslc.crlb", "irslc.planning.plan_allocation",
    "irslc._core.columns", "irslc._core.columns_and_jacobian", "irslc._core.echo_batch",
    "irslc._core.locate_batch", "irslc._core.fit_state", "irslc._core.crlb",
}  # fmt: skip


def _weight(target: str) -> int:
    return TARGETS[target][1] * (1 if target in HEAVY else 10)


_WEIGHT = sum(_weight(t) for t in TARGETS)


def _examples(target: str) -> int:
    n_ci = TARGETS[target][1]
    if not LONG:
        return max(5, int(CI_SCALE * n_ci))
    return max(n_ci, -(-TOTAL_CALLS * _weight(target) // _WEIGHT))


class _Enough(Exception):
    """Raised in a hypothesis body when the target has its calls (or its time is up)."""


def _run(body) -> None:
    try:
        body()
    except _Enough:
        pass


def _show(o: Outcome) -> str:
    return f"[{o.cls}] {o.repro}\n    -> {o.detail}"


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_fuzz(target, harness, tally):
    strategy, _ = TARGETS[target]
    want = _examples(target)
    outcomes: list[Outcome] = []
    deadline = None
    if LONG and BUDGET:  # a time budget: this target's share of it
        deadline = time.monotonic() + BUDGET * _weight(target) / _WEIGHT

    @settings(
        max_examples=min(want, 5000),
        derandomize=not LONG,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
        print_blob=False,
    )
    @given(strategy)
    def body(call):
        if len(outcomes) >= want or (deadline and time.monotonic() > deadline):
            raise _Enough  # stops hypothesis generating more
        o = harness.run(call)
        outcomes.append(o)
        tally.add(o)

    _run(body)
    while LONG and len(outcomes) < want and not (deadline and time.monotonic() > deadline):
        before = len(outcomes)
        _run(body)
        if len(outcomes) == before:  # the strategy space is exhausted, or the time is up
            break
    failed = [o for o in outcomes if o.failed]
    unknown = [o for o in failed if match_known(o) is None]
    if LONG:  # counted; progress saved after each target, the summary prints the counts
        tally.write_json(failures_json())
        print(f"\n[fuzz] {target}: {len(outcomes)} calls, {len(failed)} failures;"
              f" total {tally.total()} {tally.by_class()}", flush=True)  # fmt: skip
        return
    assert len(outcomes) >= min(want, 1)
    assert not unknown, f"{len(unknown)} new fuzz failure(s) of {target}:\n" + "\n".join(
        _show(o) for o in unknown[:10]
    )


@pytest.mark.parametrize(
    "known",
    [
        pytest.param(
            k,
            id=k.id,
            marks=pytest.mark.xfail(strict=True, reason=f"known {k.cls} ({k.issue}): {k.call!r}"),
        )
        if k.open
        else pytest.param(k, id=k.id)
        for k in KNOWN
    ],
)
def test_known_failure(known, harness):
    """The reproducer of a known failure; xfail(strict) while it fails, a regression test
    once fixed (set ``open=False``)."""
    if not LONG and known.long_only:
        pytest.skip("long profile only")
    o = harness.run(known.call, timeout=known.timeout)
    assert not o.failed, _show(o)
