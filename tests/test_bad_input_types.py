"""Issue 10 item 4 and issue 11 item 5: wrong types and values raise the package's one error type,
``irslc.InvalidInputError`` (a ``ValueError``), naming the argument; a wrong type is also a
``TypeError``. The reproducers are the fuzz campaign's."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys

import numpy as np
import pytest

import irslc
from irslc import InvalidInputError
from irslc.localization import fit_state
from irslc.planning import plan_allocation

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
    # an InvalidTypeError is both an InvalidInputError and a TypeError
    pattern = rf"^{name.replace('[', '.').replace(']', '.')}: expected"
    with pytest.raises(irslc.InvalidTypeError, match=pattern):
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
    # a sector entirely below Algorithm 1's 1° clip (the fuzz suite: it blamed InitParams)
    ("scenario", lambda: irslc.locate(S.replace(angle_min_deg=1e-6, angle_max_deg=6e-5), E)),
    # the subspace baselines' sub-arrays (it blamed the core's n_sub)
    (
        "method",
        lambda: irslc.locate_batch(
            S.replace(n_sense_subcarriers=1), irslc.simulate_echoes(S, [T], 2), method="music"
        ),
    ),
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
        irslc._core.Problem(np.ones(2), np.ones(2), 1.0, 1.0, 1.0).allocate("nope", eta=1.0)


@pytest.mark.parametrize("command", ["simulate", "reproduce"])
@pytest.mark.parametrize(
    "text,needle",
    [
        ("bs_position_m = 5\n", "Scenario.bs_position_m"),
        ("n_rx = = 5\n", "not valid TOML"),
        ("n_rx = 1000000000\n", "Scenario.n_rx"),
        ("carrier_hz = 'high'\n", "Scenario.carrier_hz"),
        ("n_tx = 1e3\n", "Scenario.n_tx"),
        ("n_tx = 4\n\xff\n", "not valid TOML"),
        (None, "path: cannot read"),  # a missing file
    ],
)
def test_a_bad_scenario_file_is_one_line_from_the_cli(tmp_path, command, text, needle):
    """Issue 10 item 4: a TOML type error (and any bad file) is one line on stderr, exit 2,
    from both commands that read a scenario, in a real subprocess."""
    path = tmp_path / "s.toml"
    if text is not None:
        path.write_bytes(text.encode("latin-1"))
    extra = ["--out", str(tmp_path / "out"), "--quiet"] if command == "reproduce" else []
    r = subprocess.run(
        [sys.executable, "-m", "irslc", command, "--config", str(path), *extra],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and needle in lines[0], r.stderr
    assert lines[0].startswith("irslc: error: "), r.stderr
    assert r.stdout == ""


def test_a_negative_seed_is_named_by_the_cli():
    r = subprocess.run(
        [sys.executable, "-m", "irslc", "simulate", "--seed", "-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (
        r.returncode == 2
        and r.stderr.strip() == "irslc: error: --seed: a seed must be >= 0, got -1"
    )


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
    irslc.locate_batch(s, (y, x))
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
        irslc._core.locate_batch(S.frame(), E.y[None], E.x[None], "proposed", 2**31, init)


# ---------------------------------------------------------------------------------------------
# Issue 11 item 5: one table of bad inputs across the whole public API. Every public function
# gets, for every one of its arguments, at least one bad value; each call raises
# irslc.InvalidInputError whose message starts with the argument's name.

EB = irslc.simulate_echoes(S, [T, irslc.draw_trial(S, 3)], 4)  # a batch of two frames
G = irslc.link_gains(S, T)
SINR = {"sinr_com": G.sinr_com, "sinr_rad": G.sinr_rad}
TARGETS = {"c_min": 1.0, "i_min": 1.0, "p_max": 50.0}
NOT_A_SCENARIO = [None, "paper", T]
NOT_A_TRIAL = [None, E, [T]]
BAD_RNG = ["seed", -1, 1.5, [1, 2]]
BAD_REAL = [np.nan, np.inf, "1.0", 1 + 1j, True, 10**400]  # (None: given for optional ones)
BAD_VECTOR = [None, "array", 3.0, [[1.0, 2.0], [3.0]], np.ones(128) + 1j, np.ones((2, 128))]
#: sinr_rad is checked against sinr_com's length
BAD_RAD = [*BAD_VECTOR, np.ones(5), []]


def _reproduce(**kw):
    from irslc.experiments import reproduce

    return reproduce(**kw)


def _from_toml(path):
    return irslc.Scenario.from_toml(path)


def _to_toml(path):
    return S.to_toml(path)


def _replace(**changes):
    return S.replace(**changes)


#: function → (its good arguments by name, {argument: [bad values]}).
TRAJ = irslc.draw_trajectory(S, 2, 0)
API = {
    irslc.draw_trajectory: (
        {"scenario": S, "n_frames": 2, "rng": 0},
        {
            "scenario": NOT_A_SCENARIO,
            "n_frames": [0, 10**7, 2.5, "3", None, True, 10**30],
            "rng": BAD_RNG,
        },
    ),  # fmt: skip
    irslc.track: (
        {
            "scenario": S,
            "trajectory": TRAJ,
            "rng": 0,
            "confidence": 0.95,
            "margin": None,
            "warm": True,
            "warm_sigma": 1.0,
            "max_coast": 5,
            "gate": 0.999,
            "switch": True,
            "n_samples": 128,
            "baselines": (),
            "extra_confidences": (),
            "progress": False,
            "workers": 1,
        },
        {
            "scenario": NOT_A_SCENARIO,
            "trajectory": [None, T, [], [None], irslc.draw_trajectory(S.replace(n_tx=4), 2, 0)],
            "rng": BAD_RNG,
            "confidence": [0.0, 1.0, -0.5, *BAD_REAL],
            "margin": [-0.1, 11.0, 0.01, *BAD_REAL],
            "warm": ["yes", None, 1],
            "warm_sigma": [-1.0, *BAD_REAL],
            "max_coast": [0, 2.5, None, True, 10**30],
            "gate": [0.5, "0.999", None, True],
            "switch": ["yes", None, 1],
            "n_samples": [0, 2.5, None, 10**30],
            "baselines": [[float("inf")], ["x"], 3],
            "extra_confidences": [[1.5], [0.0], ["x"], 3],
            "progress": ["yes", None],
            "workers": [0, 2.5, None, True, 10**30],
        },
    ),  # fmt: skip
    irslc.draw_trial: (
        {"scenario": S, "rng": 0, "distance": 20.0, "angle": 1.0},
        {
            "scenario": NOT_A_SCENARIO,
            "rng": BAD_RNG,
            # 1e210 gave inf delays, 5e-324 inf gains (issue 10, the fuzz suite)
            "distance": [1e210, 5e-324, 0.0, -1.0, *BAD_REAL],
            "angle": [4.0, 0.0, *BAD_REAL],
        },
    ),
    irslc.draw_trials: (
        {"scenario": S, "n": 2, "rng": 0, "distance": None, "angle": None},
        {
            "scenario": NOT_A_SCENARIO,
            "n": [-2, 10**30, 2.5, "3", None, True],
            "rng": BAD_RNG,
            "distance": [1e210, "20"],
            "angle": [4.0, 1j],
        },
    ),
    irslc.simulate_echo: (
        {"scenario": S, "trial": T, "rng": 0, "beam": None, "prior_direction": None, "noise": True},
        {
            "scenario": NOT_A_SCENARIO,
            "trial": NOT_A_TRIAL,
            "rng": BAD_RNG,
            "beam": ["omni", 3],
            "prior_direction": [np.nan, "x", 1j],
            "noise": ["yes", None, 1],
        },
    ),
    irslc.simulate_echoes: (
        {
            "scenario": S,
            "trials": [T, T],
            "rng": 0,
            "beam": None,
            "prior_directions": None,
            "noise": True,
            "progress": False,
        },
        {
            "scenario": NOT_A_SCENARIO,
            "trials": [5, T, None, "ab", [T, "t"], [T, E]],
            "rng": BAD_RNG,
            "beam": ["omni", 3],
            "prior_directions": [[0.1], 5, [np.nan, 1.0], ["a", "b"]],
            "noise": ["yes", None],
            "progress": ["yes", None, 1],
        },
    ),  # fmt: skip
    irslc.transmit_block: (
        {"scenario": S, "rng": 0, "beam": "steered", "direction": 1.0},
        {
            "scenario": NOT_A_SCENARIO,
            "rng": BAD_RNG,
            "beam": ["omni", 3],
            "direction": [None, *BAD_REAL],
        },
    ),
    irslc.link_gains: (
        {"scenario": S, "trial": T, "direction": None},
        # a list of trials is a batch (issue 13 item 5); a list holding a non-trial is bad
        {"scenario": NOT_A_SCENARIO, "trial": [None, E, [None]], "direction": BAD_REAL},
    ),
    irslc.crlb: (
        {"scenario": S, "trial": T, "echo": E, "progress": False},
        {
            "scenario": NOT_A_SCENARIO,
            "trial": [None, E, [None], irslc.draw_trial(S.replace(n_scatterers=1), 0)],
            "echo": [None, T, EB],
            "progress": ["yes", None],
        },
    ),
    irslc.locate: (
        {
            "echo": E,
            "scenario": S,
            "x": None,
            "method": "proposed",
            "prior": None,
            "max_iter": 200,
            "tol": 1e-12,
            "smoothing": None,
            "noise_variance": None,
            "warm_start": None,
        },
        {
            "noise_variance": [-1.0, np.nan, np.inf, "x", 1j, True],
            "warm_start": [np.zeros(3), np.full(7, np.nan), "x", np.ones(7) * 1j],
            "echo": [None, T, "y", EB],
            "x": [None, "x", np.ones((10, 10, 7)), np.full(E.x.shape, np.inf), E.x + 0j * np.nan],
            "scenario": NOT_A_SCENARIO,
            "method": ["capon", 3, None],
            "prior": [[1.0, np.nan, 0.0], [1.0, -5.0, 0.0], [1.0, 5.0], [1j, 5.0, 0.0], "p"],
            "max_iter": [0, 10**30, 2.5, "200", None],
            "tol": [-1.0, None, *BAD_REAL],
            "smoothing": ["yes", 1, True],  # True: only for the baselines
        },
    ),  # fmt: skip
    irslc.locate_batch: (
        {
            "echoes": EB,
            "scenario": S,
            "method": "proposed",
            "priors": None,
            "max_iter": 200,
            "tol": 1e-12,
            "smoothing": None,
            "noise_variance": None,
            "progress": False,
        },
        {
            "progress": ["yes", 2],
            "noise_variance": [-1.0, np.nan, "x", 1j],
            "echoes": [None, T, E, (EB.y,), 5],
            "scenario": NOT_A_SCENARIO,
            "method": ["capon", 3],
            "priors": [np.zeros((3, 3)), np.zeros((2, 2)), np.full((2, 3), np.nan), "p"],
            "max_iter": [0, 10**30, 2.5],
            "tol": [-1.0, np.nan, "x"],
            "smoothing": ["yes", True],
        },
    ),  # fmt: skip
    irslc.draw_prior: (
        {"scenario": S, "trial": T, "rng": 0, "sigma_position": 1.0, "sigma_speed": 2.0},
        {
            "scenario": NOT_A_SCENARIO,
            "trial": NOT_A_TRIAL,
            "rng": BAD_RNG,
            "sigma_position": [-1.0, 1e308, None, *BAD_REAL],
            "sigma_speed": [-1.0, 1e308, None, *BAD_REAL],
        },
    ),
    fit_state: (
        {
            "echo": E,
            "scenario": S,
            "p0": T.state_vector(),
            "constrained": True,
            "max_iter": 200,
            "tol": 1e-12,
        },
        {
            "echo": [None, T, EB],
            "scenario": NOT_A_SCENARIO,
            "p0": [np.zeros(3), np.full(7, np.nan), np.zeros(7) + 1j, None],
            "constrained": ["yes", None],
            "max_iter": [0, 10**30, 2.5],
            "tol": [-1.0, np.nan],
        },
    ),  # fmt: skip
    irslc.allocate: (
        {
            **SINR,
            "eta": 1.0,
            **TARGETS,
            "subcarriers": "sinr",
            "power": "waterfill",
            "rng": 0,
            "n_com": None,
        },
        {
            "sinr_com": [*BAD_VECTOR, -G.sinr_com],
            "sinr_rad": [*BAD_RAD, -G.sinr_rad],
            "eta": [-1.0, *BAD_REAL],  # (None: use n_com)
            "c_min": [-1.0, None, *BAD_REAL],
            "i_min": [-1.0, None, *BAD_REAL],
            "p_max": [0.0, None, *BAD_REAL],
            "subcarriers": ["best", 3, np.ones(2, bool), np.ones(128), [[True], [False, True]]],
            "power": ["greedy", None],
            "rng": BAD_RNG,
            "n_com": [-1, 129, 10**30, 2.5, "3"],
        },
    ),  # fmt: skip
    irslc.minimize_energy: (
        {**SINR, "etas": None, **TARGETS, "power": "waterfill"},
        {
            "sinr_com": BAD_VECTOR,
            "sinr_rad": BAD_RAD,
            "etas": [[], [-1.0], [np.inf], [1j], "etas", [[1.0], [2.0, 3.0]]],
            "c_min": BAD_REAL,
            "i_min": BAD_REAL,
            "p_max": [0.0, *BAD_REAL],
            "power": ["greedy", 0],
        },
    ),
    irslc.raca: (
        {"name": "RACA2", **SINR, "etas": None, **TARGETS, "rng": 0, "draws": 3},
        {
            "name": ["RACA4", "raca2", None],
            "sinr_com": BAD_VECTOR,
            "sinr_rad": BAD_RAD,
            "etas": [[], [-1.0], [1j]],
            "c_min": BAD_REAL,
            "i_min": BAD_REAL,
            "p_max": [0.0, *BAD_REAL],
            "rng": BAD_RNG,
            "draws": [0, -1, 10**7 + 1, 2**64, 10**30, 2.5, "3"],
        },
    ),
    irslc.dual_bound: (
        {**SINR, **TARGETS},
        {
            "sinr_com": BAD_VECTOR,
            "sinr_rad": BAD_RAD,
            "c_min": BAD_REAL,
            "i_min": BAD_REAL,
            "p_max": [0.0, *BAD_REAL],
        },
    ),
    plan_allocation: (
        {
            "scenario": S,
            "trial": T,
            "estimate": None,
            "etas": None,
            "power": "waterfill",
            "covariance": None,
            "confidence": None,
            "rng": None,
        },  # fmt: skip
        {
            "scenario": NOT_A_SCENARIO,
            "trial": NOT_A_TRIAL,
            "covariance": [np.full((2, 2), np.nan), np.eye(3), -np.eye(2), "x", np.eye(2) * 1j],
            "confidence": [0.0, 1.0, -0.5, *BAD_REAL],
            "rng": BAD_RNG,
            # [0, 0] is the BS itself: it has no direction (it blamed `direction`)
            "estimate": [[0.0, 0.0], [1e-300, 0.0], [np.nan, 1.0], [1.0, 2.0, 3.0], "x", [1j, 1]],
            "etas": [[-1.0], [1j]],
            "power": ["greedy", None],
        },
    ),
    _from_toml: (
        {"path": "s.toml"},
        {"path": [3, 0, None, b"s.toml", "", "/", "/nonexistent.toml"]},
    ),
    _to_toml: ({"path": "s.toml"}, {"path": [3, None, b"s.toml", ""]}),
    _replace: ({}, {"n_antennas": [4], "n_tx": [0, "8", 8.0]}),
    _reproduce: (
        {
            "out": "OUT",
            "trials": 1,
            "seed": 0,
            "scenario": None,
            "only": ("fig2",),
            "fmt": "png",
            "quiet": True,
            "progress": None,
            "clean": False,
        },
        {
            "out": [3, None, "/proc/irslc-not-writable"],
            "trials": [0, -1, 10**30, 2.5, "1"],
            "seed": [-1, 10**30, "0", 1.5],
            "scenario": ["paper", T],
            "only": [("fig9",), (), "fig2", 2],
            "fmt": ["jpg", None],
            "quiet": ["no", None],
            "progress": ["yes", 1],
            "clean": ["no", None],
        },
    ),  # fmt: skip
}

#: Arguments whose bad value is reported under another name, documented in the function:
#: ``Scenario.replace(n_tx="8")`` names the field ``Scenario.n_tx``.
REPORTED_AS = {(_replace, "n_tx"): "Scenario.n_tx"}


def _cases():
    for fn, (good, bad) in API.items():
        for arg, values in bad.items():
            for i, v in enumerate(values):
                yield pytest.param(fn, good, arg, v, id=f"{fn.__name__}-{arg}-{i}")


def _fill(good: dict, tmp_path) -> dict:
    out = {}
    for k, v in good.items():
        out[k] = str(tmp_path / v) if k in ("path", "out") and isinstance(v, str) else v
    return out


@pytest.mark.parametrize("fn,good,arg,bad", list(_cases()))
def test_every_public_argument_refuses_a_bad_value_naming_it(fn, good, arg, bad, tmp_path):
    kwargs = _fill(good, tmp_path)
    if fn is _from_toml:
        S.to_toml(kwargs["path"])  # a good file, so that only the bad path is at fault
    kwargs[arg] = bad
    if fn is irslc.locate and arg == "x":
        kwargs["echo"] = E.y  # x is read only when echo is the array y
    with pytest.raises(InvalidInputError) as info:
        fn(**kwargs)
    name = REPORTED_AS.get((fn, arg), arg)
    assert re.match(rf"{re.escape(name)}\b", str(info.value)), str(info.value)


def test_the_table_covers_every_argument_of_every_public_function():
    """A new public function or argument without a bad-input case fails here."""
    public = {getattr(irslc, n) for n in irslc.__all__ if inspect.isfunction(getattr(irslc, n))}
    public |= {plan_allocation, fit_state}
    wrapped = {_from_toml: irslc.Scenario.from_toml, _to_toml: irslc.Scenario.to_toml}
    from irslc.experiments import reproduce

    wrapped[_reproduce] = reproduce
    assert public <= set(API), public - set(API)
    for fn, (good, bad) in API.items():
        real = wrapped.get(fn, fn)
        if fn is _replace:
            continue  # **changes: any Scenario field, checked in tests/test_scenario.py
        params = set(inspect.signature(real).parameters) - {"self", "cls"}
        assert set(bad) == params, (fn.__name__, params ^ set(bad))
        assert set(good) == params, (fn.__name__, params ^ set(good))
