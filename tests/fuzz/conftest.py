"""Fixtures of the fuzz suite: one isolated worker for the whole session, one tally."""

from __future__ import annotations

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from fuzz_harness import Harness, Tally  # noqa: E402

LONG = os.environ.get("IRSLC_FUZZ", "") == "long"
FAILURES_JSON = os.environ.get("IRSLC_FUZZ_FAILURES", os.path.join(HERE, "last_failures.json"))
_TALLY = Tally()


@pytest.fixture(scope="session")
def harness():
    with Harness() as h:
        yield h


@pytest.fixture(scope="session")
def tally() -> Tally:
    return _TALLY


def pytest_terminal_summary(terminalreporter):
    if not _TALLY.total():
        return
    terminalreporter.section("irslc fuzz")
    terminalreporter.write_line(_TALLY.report() if LONG else _TALLY.report().split("\n  ")[0])
    if LONG or "IRSLC_FUZZ_FAILURES" in os.environ:
        _TALLY.write_json(FAILURES_JSON)
        terminalreporter.write_line(f"failures written to {FAILURES_JSON}")
