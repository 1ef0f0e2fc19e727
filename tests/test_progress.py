"""``progress=True`` on the batch calls (issue 13 item 3): a tqdm bar on stderr, and the same
results bit for bit as one un-chunked call (every frame is computed independently)."""

from __future__ import annotations

import numpy as np
import pytest

import irslc

FIELDS = ("position", "speed", "aoa", "gains", "idr_angles", "idr_lengths", "iterations",
          "converged", "cost")  # fmt: skip


@pytest.fixture(scope="module")
def batch():
    s = irslc.Scenario(n_tx=6, n_rx=6, n_scatterers=1)
    trials = irslc.draw_trials(s, 19, rng=20261216)  # 19: chunks of 8, 8 and 3 frames
    return s, trials


def test_simulate_echoes_progress_is_bitwise_the_same(batch, capsys):
    s, trials = batch
    a = irslc.simulate_echoes(s, trials, rng=5)
    assert capsys.readouterr().err == ""
    b = irslc.simulate_echoes(s, trials, rng=5, progress=True)
    assert "19/19" in capsys.readouterr().err
    assert np.array_equal(a.y, b.y) and np.array_equal(a.x, b.x)


@pytest.mark.parametrize("method", ["proposed", "music", "esprit"])
def test_locate_batch_progress_is_bitwise_the_same(batch, capsys, method):
    s, trials = batch
    echo = irslc.simulate_echoes(s, trials, rng=6)
    priors = (
        np.array([t.state_vector()[:3] for t in trials]) + 0.5 if method == "proposed" else None
    )
    a = irslc.locate_batch(s, echo, method=method, priors=priors)
    capsys.readouterr()
    b = irslc.locate_batch(s, echo, method=method, priors=priors, progress=True)
    err = capsys.readouterr().err
    assert f"locate ({method})" in err and "19/19" in err
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    assert list(a.reason) == list(b.reason)


def test_crlb_progress_is_bitwise_the_same(batch, capsys):
    s, trials = batch
    echo = irslc.simulate_echoes(s, trials, rng=7)
    a = irslc.crlb(s, trials, echo)
    b = irslc.crlb(s, trials, echo, progress=True)
    assert "19/19" in capsys.readouterr().err
    assert np.array_equal(a.fim, b.fim) and np.array_equal(a.peb, b.peb)


@pytest.mark.parametrize("call", ["simulate_echoes", "locate_batch", "crlb"])
def test_progress_must_be_a_bool(batch, call):
    s, trials = batch
    echo = irslc.simulate_echoes(s, trials[:2], rng=8)
    with pytest.raises(irslc.InvalidInputError, match="progress"):
        if call == "simulate_echoes":
            irslc.simulate_echoes(s, trials[:2], rng=8, progress="yes")
        elif call == "locate_batch":
            irslc.locate_batch(s, echo, progress="yes")
        else:
            irslc.crlb(s, trials[:2], echo, progress="yes")
