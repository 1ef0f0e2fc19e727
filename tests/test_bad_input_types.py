"""Issue 10 item 4 and issue 11 item 5: wrong types and values raise the package's one error type,
``irslc.InvalidInputError`` (a ``ValueError``), naming the argument; a wrong type is also a
``TypeError``. The reproducers are the fuzz campaign's."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import irslc
from irslc import InvalidInputError

S = irslc.Scenario.paper()
T = irslc.draw_trial(S, 1)
E = irslc.simulate_echo(S, T, 2)

WRONG_TYPES = [
    ("scenario", lambda: irslc.draw_trial(None, 0)),
    ("scenario", lambda: irslc.draw_trials("paper", 2, 0)),
    ("scenario", lambda: irslc.simulate_echo(None, T, 0)),
    ("trial", lambda: irslc.simulate_echo(S, None, 0)),
    ("trials[1]", lambda: irslc.simulate_echoes(S, [T, "t"], 0)),
    ("scenario", lambda: irslc.crlb(None, T, E)),
    ("trial", lambda: irslc.crlb(S, None, E)),
    ("echo", lambda: irslc.crlb(S, T, None)),
    ("scenario", lambda: irslc.link_gains(None, T)),
    ("trial", lambda: irslc.link_gains(S, None)),
    ("rng", lambda: irslc.draw_trial(S, "seed")),
    ("rng", lambda: irslc.draw_trial(S, 1.5)),
    ("rng", lambda: irslc.simulate_echo(S, T, object())),
]


@pytest.mark.parametrize("name,call", WRONG_TYPES)
def test_a_wrong_type_is_a_named_type_error(name, call):
    with pytest.raises(TypeError, match=rf"^{name.replace('[', '.').replace(']', '.')}: expected"):
        call()
    with pytest.raises(InvalidInputError):
        call()


BAD_VALUES = [
    ("rng", lambda: irslc.draw_trial(S, -1)),
    ("n", lambda: irslc.draw_trials(S, 10**30, 0)),
    ("n", lambda: irslc.draw_trials(S, -2, 0)),
    ("distance", lambda: irslc.draw_trial(S, 0, distance=1e210)),
    ("distance", lambda: irslc.draw_trial(S, 0, distance=-1.0)),
    ("angle", lambda: irslc.draw_trial(S, 0, angle=1j)),
    ("direction", lambda: irslc.link_gains(S, T, direction=0.3 + 0.1j)),
    ("Scenario.carrier_hz", lambda: irslc.Scenario(carrier_hz=1e-310)),
    ("Scenario.n_rx", lambda: irslc.Scenario(n_rx=10**9)),
    ("Scenario.cell_radius_m", lambda: irslc.Scenario(cell_radius_m=1e12)),
]


@pytest.mark.parametrize("name,call", BAD_VALUES)
def test_a_bad_value_is_a_named_invalid_input_error(name, call):
    with pytest.raises(InvalidInputError, match=rf"^{name.replace('.', '[.]')}\b"):
        call()


def test_rng_follows_spec_7():
    """None, an int, a SeedSequence and a Generator are all accepted; equal seeds agree."""
    a = irslc.draw_trial(S, np.random.SeedSequence(5))
    b = irslc.draw_trial(S, np.random.default_rng(np.random.SeedSequence(5)))
    np.testing.assert_array_equal(a.ue_position, b.ue_position)
    np.testing.assert_array_equal(
        irslc.draw_trial(S, 7).ue_position, irslc.draw_trial(S, np.int64(7)).ue_position
    )
    assert irslc.simulate_echo(S, T).y.shape == E.y.shape  # rng=None


def test_invalid_input_error_is_the_core_exception():
    assert issubclass(InvalidInputError, ValueError)
    with pytest.raises(InvalidInputError):
        irslc._core.alloc_eta(np.ones(2), np.ones(2), 1.0, 1.0, 1.0, 1.0, "nope")


@pytest.mark.parametrize(
    "text,needle",
    [
        ("bs_position_m = 5\n", "Scenario.bs_position_m"),
        ("n_rx = = 5\n", "not valid TOML"),
        ("n_rx = 1000000000\n", "Scenario.n_rx"),
        ("carrier_hz = 'high'\n", "Scenario.carrier_hz"),
    ],
)
def test_a_bad_scenario_file_is_one_line_from_the_cli(tmp_path, text, needle):
    path = tmp_path / "s.toml"
    path.write_text(text)
    r = subprocess.run(
        [sys.executable, "-m", "irslc", "simulate", "--config", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and needle in lines[0], r.stderr


INTERRUPT_SCRIPT = """
import time, numpy as np, irslc
from irslc import _core
s = irslc.Scenario.paper()
T = 40000
x = np.ones((T, 10, 10, 8), complex)
t = irslc.draw_trial(s, 0)
p = np.tile(t.state_vector(), (T, 1)); h = np.tile(t.equivalent_gains(s), (T, 1))
print("ready", flush=True)
try:
    _core.echo_batch(s.frame(), x, p, h)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def test_ctrl_c_stops_a_rust_batch_promptly():
    """Issue 10 item 5: SIGINT during a long `_core.echo_batch` (40000 frames, several seconds)
    raises KeyboardInterrupt within a second (the binding polls for signals every 50 ms)."""
    out, elapsed = _interrupt(INTERRUPT_SCRIPT)
    assert out == "interrupted" and elapsed < 1.0, (out, elapsed)


def test_echo_batch_checks_the_inner_shape_of_x():
    f = S.frame()
    with pytest.raises(InvalidInputError, match=r"^x: expected shape \(T, 10, 10, 8\)"):
        irslc._core.echo_batch(
            f, np.zeros((2, 10, 10, 7), complex), np.zeros((2, 7)), np.zeros((2, 3), complex)
        )


def test_cli_version():
    r = subprocess.run(
        [sys.executable, "-m", "irslc", "--version"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and r.stdout.strip() == f"irslc {irslc.__version__}"


LOCATE_SCRIPT = """
import numpy as np, irslc
s = irslc.Scenario.paper()
trials = irslc.draw_trials(s, 30, 0)
e = irslc.simulate_echoes(s, trials, 1)
y, x = np.concatenate([e.y] * 100), np.concatenate([e.x] * 100)  # 3000 frames
print("ready", flush=True)
try:
    irslc.locate_batch((y, x), s)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


def _interrupt(script: str) -> tuple[str, float]:
    import signal
    import time

    pr = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert pr.stdout.readline().strip() == "ready"
        time.sleep(0.5)
        t0 = time.perf_counter()
        pr.send_signal(signal.SIGINT)
        out = pr.stdout.read()
        pr.wait(timeout=60)
        return out.strip(), time.perf_counter() - t0
    finally:
        pr.kill()


def test_ctrl_c_stops_a_3000_frame_locate_batch_within_a_second():
    """Issue 13 item 3 / issue 10 item 5: a 3000-frame `locate_batch` (seconds of work)."""
    out, elapsed = _interrupt(LOCATE_SCRIPT)
    assert out == "interrupted" and elapsed < 1.0, (out, elapsed)


@pytest.mark.parametrize(
    "kw,name",
    [
        ({"d_max": float("inf")}, "d_max"),
        ({"d_max": 1e12}, "d_step"),
        ({"n_starts": 10**6}, "n_starts"),
    ],
)
def test_initialiser_settings_are_bounded_before_allocation(kw, name):
    base = dict(d_min=2.5, d_max=60.0, angle_min=0.1, angle_max=3.0, v_min=0.0, v_max=20.0,
                extra_length=110.0)  # fmt: skip
    with pytest.raises(InvalidInputError, match=rf"^{name}:"):
        irslc._core.InitParams(**{**base, **kw})


def test_a_huge_path_count_is_refused_not_a_hang():
    init = irslc._core.InitParams(d_min=2.5, d_max=60.0, angle_min=0.1, angle_max=3.0, v_min=0.0,
                                  v_max=20.0, extra_length=110.0)  # fmt: skip
    with pytest.raises(InvalidInputError, match="^n_paths: at most 32"):
        irslc._core.locate_proposed_batch(S.frame(), E.y[None], E.x[None], 2**31, init)
