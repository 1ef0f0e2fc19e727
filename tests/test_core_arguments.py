"""Issue 10 items 3–4 at the binding: every ``irslc._core`` argument error names the argument
(docs/model.md §7, *Errors at the binding*). A wrong type is ``InvalidTypeError`` (an
``InvalidInputError`` and a ``TypeError``), a wrong value or shape ``InvalidInputError``; arrays
are not converted. Each case changes one argument of a valid call."""

from __future__ import annotations

import numpy as np
import pytest

import irslc
from irslc import InvalidInputError, _core
from irslc.localization import init_params

S = irslc.Scenario.paper()
T = irslc.draw_trial(S, 1)
E = irslc.simulate_echo(S, T, 2)
F = S.frame()
G = np.array([1.0, 2.0, 3.0])
BATCH = irslc.simulate_echoes(S, irslc.draw_trials(S, 2, 3), 4)

# the allocation calls' gains and targets (docs/model.md §6.2)
GAINS = dict(sinr_com=G, sinr_rad=G)
TARGETS = dict(c_min=1.0, i_min=1.0, p_max=10.0)


def _problem(method):
    """``_core.Problem(sinr_com, sinr_rad, c_min, i_min, p_max).<method>(**rest)``."""

    def call(sinr_com, sinr_rad, c_min, i_min, p_max, **kw):
        return getattr(_core.Problem(sinr_com, sinr_rad, c_min, i_min, p_max), method)(**kw)

    return call


# name -> (function, valid keyword arguments)
VALID = {
    "alloc_subset": (_core.alloc_subset, dict(g=G, target=1.0, p_max=1.0, method="exact")),
    "allocate/gamma": (
        _problem("allocate"),
        dict(**GAINS, **TARGETS, gamma=np.array([True, False, True]), power="waterfill"),
    ),
    "allocate/eta": (_problem("allocate"), dict(**GAINS, **TARGETS, eta=0.5, power="uniform")),
    "allocate/random": (
        _problem("allocate"),
        dict(**GAINS, **TARGETS, n_com=1, seed=3, power="uniform"),
    ),
    "sweep": (_problem("sweep"), dict(**GAINS, **TARGETS, etas=None, power="uniform")),
    "raca": (_problem("raca"), dict(name="RACA2", **GAINS, **TARGETS, etas=None, draws=3, seed=1)),
    "dual_bound": (_problem("dual_bound"), dict(**GAINS, **TARGETS)),
    "columns": (_core.columns, dict(frame=F, x=E.x, p=T.state_vector())),
    "columns_and_jacobian": (
        _core.columns_and_jacobian,
        dict(frame=F, x=E.x, p=T.state_vector(), h=T.equivalent_gains(S)),
    ),
    "echo_batch": (
        _core.echo_batch,
        dict(frame=F, x=E.x[None], p=T.state_vector()[None], h=T.equivalent_gains(S)[None]),
    ),
    "crlb": (
        _core.crlb,
        dict(frame=F, x=E.x, p=T.state_vector(), h=T.equivalent_gains(S), noise_variance=1e-14),
    ),
    "fit_state": (_core.fit_state, dict(frame=F, y=E.y, x=E.x, p0=T.state_vector(), max_iter=5)),
    "locate_batch/music": (
        _core.locate_batch,
        dict(frame=F, y=BATCH.y, x=BATCH.x, method="music", n_paths=2),
    ),
    "locate_batch/proposed": (
        _core.locate_batch,
        dict(
            frame=F,
            y=BATCH.y[:1],
            x=BATCH.x[:1],
            method="proposed",
            n_paths=0,
            init=init_params(S),
            max_iter=3,
            noise_variance=1e-14,
        ),
    ),  # fmt: skip
}


def _cases():
    for fn, (_, kw) in VALID.items():
        for name, v in kw.items():
            if isinstance(v, np.ndarray):
                single = {"f": np.float32, "c": np.complex64, "b": np.float64}[v.dtype.kind]
                yield fn, name, v.astype(single), True  # float32 / complex64
                if v.dtype != bool:
                    yield fn, name, v.astype(np.int64) if v.dtype.kind == "f" else v.real, True
                yield fn, name, v.tolist(), True
                yield fn, name, v[None], False  # one dimension too many
            elif isinstance(v, bool):
                continue
            elif isinstance(v, int):
                yield fn, name, -1, False
                yield fn, name, 2**70, False
                yield fn, name, 1.5, True
            elif isinstance(v, float):
                yield fn, name, "1", True
                yield fn, name, 1j, True
                yield fn, name, True, True
            elif isinstance(v, str):
                yield fn, name, 1, True
            elif isinstance(v, (_core.Frame, _core.InitParams)):
                yield fn, name, "frame", True


CASES = list(_cases())


@pytest.mark.parametrize(
    "fn,name,bad,is_type", CASES, ids=[f"{c[0]}-{c[1]}-{i}" for i, c in enumerate(CASES)]
)
def test_a_bad_core_argument_is_named(fn, name, bad, is_type):
    f, kw = VALID[fn]
    f(**kw)  # the valid call works
    with pytest.raises(InvalidInputError, match=rf"^{name}\b") as e:
        f(**{**kw, name: bad})
    if is_type:
        assert isinstance(e.value, TypeError), e.value
        assert type(e.value) is _core.InvalidTypeError is irslc._util.InvalidTypeError
    assert "is not an instance of" not in str(e.value)


def test_the_messages_say_what_was_expected():
    f, kw = VALID["dual_bound"]
    with pytest.raises(
        irslc.InvalidTypeError, match="^sinr_com: expected a float64 array, got float32$"
    ):
        f(**{**kw, "sinr_com": kw["sinr_com"].astype(np.float32)})
    f, kw = VALID["allocate/random"]
    with pytest.raises(InvalidInputError, match="^n_com: must be a non-negative integer, got -1"):
        f(**{**kw, "n_com": -1})
    with pytest.raises(InvalidInputError, match="^seed: .* is too large"):
        f(**{**kw, "seed": 2**64})
    with pytest.raises(InvalidInputError, match="^gamma: give exactly one of gamma, eta and n_com"):
        f(**{**kw, "eta": 1.0})


FRAME_ARGS = dict(
    carrier_hz=6e10, subcarrier_spacing_hz=781250.0, n_sub=10, n_sym=10, n_tx=8, n_rx=8,
    symbol_time_s=1.28e-06, spacing_m=0.0025, c=3e8,
)  # fmt: skip


@pytest.mark.parametrize(
    "name,bad",
    [("n_tx", -1), ("n_rx", 2**64), ("n_sub", 2.0), ("carrier_hz", "6e10"), ("c", 3e8 + 0j),
     ("origin", (0.0,)), ("axis", "x"), ("origin", (0.0, "1"))],
)  # fmt: skip
def test_frame_arguments_are_named(name, bad):
    _core.Frame(**FRAME_ARGS)
    with pytest.raises(InvalidInputError, match=rf"^{name}\b"):
        _core.Frame(**{**FRAME_ARGS, name: bad})


@pytest.mark.parametrize("name,bad", [("n_v", -3), ("n_starts", 10**30), ("d_step", "0.5")])
def test_init_params_arguments_are_named(name, bad):
    kw = dict(d_min=5.0, d_max=50.0, angle_min=0.2, angle_max=2.9, v_min=0.0, v_max=20.0,
              extra_length=110.0)  # fmt: skip
    _core.InitParams(**kw)
    with pytest.raises(InvalidInputError, match=rf"^{name}\b"):
        _core.InitParams(**kw, **{name: bad})


def test_numpy_scalars_are_accepted():
    f, kw = VALID["allocate/random"]
    a = f(**kw)
    b = f(**{**kw, "n_com": np.int64(1), "seed": np.uint64(3), "p_max": np.float32(10.0),
             "c_min": 1})  # fmt: skip
    np.testing.assert_array_equal(a.power, b.power)


@pytest.mark.parametrize(
    "fn,name,bad",
    [
        ("columns", "x", np.ones((10, 10, 7), complex)),
        ("columns", "p", np.ones(4)),
        ("columns_and_jacobian", "h", np.ones(2, complex)),
        ("echo_batch", "x", np.ones((0, 10, 10, 7), complex)),  # inner shape, also for T = 0
        ("echo_batch", "h", np.ones((1, 2), complex)),
        ("crlb", "h", np.ones(4, complex)),
        ("crlb", "x", np.ones((10, 9, 8), complex)),
        ("fit_state", "y", np.ones((10, 10, 7), complex)),
        ("fit_state", "p0", np.ones(6)),
        ("locate_batch/music", "x", np.ones((2, 10, 10, 7), complex)),
        ("locate_batch/music", "y", np.ones((2, 10, 11, 8), complex)),
        ("locate_batch/proposed", "y", np.ones((1, 9, 10, 8), complex)),
        ("allocate/gamma", "gamma", np.ones(2, bool)),
        ("dual_bound", "sinr_rad", np.ones(4)),
    ],
)
def test_a_wrong_shape_is_a_named_error(fn, name, bad):
    """Issue 10 item 3, third bullet: shapes checked everywhere in _core, never a panic."""
    f, kw = VALID[fn]
    kw = {**kw, name: bad}
    if fn == "echo_batch" and bad.shape[0] == 0:
        kw = {**kw, "p": kw["p"][:0], "h": kw["h"][:0]}
    with pytest.raises(InvalidInputError, match=rf"^(x, p, h|{name})\b"):
        f(**kw)


def test_crlb_at_a_state_beyond_f64_is_a_named_error():
    """Known failure core-crlb-huge-state-nan: a NaN bound before."""
    kw = VALID["crlb"][1]
    # Caught by the kernel's domain (docs/model.md §4, *Domain of the kernel*) before the FIM.
    with pytest.raises(InvalidInputError, match="^p: the UE at .* beyond the range of f64"):
        _core.crlb(**{**kw, "p": np.full(7, 1e308)})
    with pytest.raises(InvalidInputError, match="^noise_variance:"):
        _core.crlb(**{**kw, "noise_variance": 1e-320})
    peb = _core.crlb(**kw).peb
    assert np.isfinite(peb) and peb > 0
