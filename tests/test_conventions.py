"""Issue 13 item 5: one set of conventions across the public API — ``rng=None`` last
(SPEC 7), the scenario first (the old order deprecated), complex echoes and real SINRs only,
batches for ``crlb`` and ``link_gains``."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import irslc
from irslc import InvalidInputError, InvalidTypeError

S = irslc.Scenario.paper()
T = irslc.draw_trial(S, 21)
E = irslc.simulate_echo(S, T, 22)
G = np.array([1.0, 4.0, 2.0, 0.5])
KW = dict(c_min=0.5, i_min=0.5, p_max=10.0)


def _public_with_rng():
    out = []
    for name in irslc.__all__:
        f = getattr(irslc, name)
        if inspect.isfunction(f) and "rng" in inspect.signature(f).parameters:
            out.append(f)
    out.append(irslc.localization.draw_prior)
    return out


@pytest.mark.parametrize("f", _public_with_rng(), ids=lambda f: f.__name__)
def test_rng_is_optional_and_the_last_positional(f):
    params = inspect.signature(f).parameters
    p = params["rng"]
    assert p.default is None
    assert p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD
    positional = [q.name for q in params.values() if q.kind is q.POSITIONAL_OR_KEYWORD]
    assert positional[-1] == "rng"


# each call with the rng given as the last positional argument
CALLS = {
    "draw_trial": lambda rng: irslc.draw_trial(S, rng).ue_position,
    "draw_trials": lambda rng: irslc.draw_trials(S, 2, rng)[1].ue_position,
    "simulate_echo": lambda rng: irslc.simulate_echo(S, T, rng).y,
    "transmit_block": lambda rng: irslc.transmit_block(S, rng, direction=1.0),
    "draw_prior": lambda rng: irslc.draw_prior(S, T, rng),
    "allocate": lambda rng: irslc.allocate(G, G, rng, subcarriers="random", n_com=2, **KW).gamma,
    "raca": lambda rng: irslc.raca("RACA3", G, G[::-1], rng, draws=4, **KW).totals,
    "plan_allocation": lambda rng: (
        irslc.plan_allocation(
            S, T, T.ue_position + 0.05, rng, covariance=np.diag([4e-3, 1e-3]), confidence=0.9
        ).margin
    ),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_rng_accepts_none_int_seedsequence_generator(name):
    call = CALLS[name]
    a = call(None)  # fresh OS entropy: runs
    assert np.all(np.isfinite(np.asarray(a, dtype=complex)))
    np.testing.assert_array_equal(call(5), call(5))
    np.testing.assert_array_equal(call(np.random.SeedSequence(5)), call(np.random.SeedSequence(5)))
    np.testing.assert_array_equal(call(np.random.default_rng(5)), call(5))  # SPEC 7: same stream
    with pytest.raises(InvalidInputError, match="rng"):
        call(-1)
    with pytest.raises(InvalidTypeError, match="rng"):
        call("seed")


def test_scenario_first_and_the_old_order_deprecated():
    new = irslc.locate(S, E, method="music")
    with pytest.warns(DeprecationWarning, match=r"locate\(echo, scenario\) is deprecated"):
        old = irslc.locate(E, S, method="music")
    np.testing.assert_array_equal(new.position, old.position)
    batch = irslc.simulate_echoes(S, [T], 3)
    nb = irslc.locate_batch(S, batch, method="esprit")
    with pytest.warns(DeprecationWarning, match="locate_batch"):
        ob = irslc.locate_batch(batch, S, method="esprit")
    np.testing.assert_array_equal(nb.position, ob.position)
    p0 = T.state_vector()
    nf = irslc.localization.fit_state(S, irslc.simulate_echo(S, T, 4), p0, max_iter=3)
    with pytest.warns(DeprecationWarning, match="fit_state"):
        of = irslc.localization.fit_state(irslc.simulate_echo(S, T, 4), S, p0, max_iter=3)
    np.testing.assert_array_equal(nf.position, of.position)
    # neither a scenario: the first argument is named
    with pytest.raises(InvalidTypeError, match="^scenario"):
        irslc.locate(E, None)


def test_new_order_emits_no_warning(recwarn):
    irslc.locate(S, E, method="music")
    assert not [w for w in recwarn if issubclass(w.category, DeprecationWarning)]


def test_real_valued_echo_is_refused():
    with pytest.raises(InvalidTypeError, match="^y: expected complex"):
        irslc.locate(S, E.y.real.copy(), x=E.x)
    with pytest.raises(InvalidTypeError, match="^x: expected complex"):
        irslc.locate(S, E.y, x=np.abs(E.x))
    with pytest.raises(InvalidTypeError, match="^y: expected complex"):
        irslc.locate_batch(S, (np.abs(E.y)[None], E.x[None]))
    assert isinstance(InvalidTypeError("y"), ValueError)


@pytest.mark.parametrize("arg", ["sinr_com", "sinr_rad"])
def test_complex_sinrs_are_refused(arg):
    kw = {"sinr_com": G, "sinr_rad": G[::-1], arg: G + 0j}
    for f in (
        lambda: irslc.minimize_energy(**kw, **KW),
        lambda: irslc.allocate(**kw, eta=1.0, **KW),
        lambda: irslc.dual_bound(**kw, **KW),
    ):
        with pytest.raises(InvalidTypeError, match=f"^{arg}: expected real values"):
            f()


def test_crlb_accepts_a_batch():
    trials = irslc.draw_trials(S, 3, 30)
    batch = irslc.simulate_echoes(S, trials, 31)
    b = irslc.crlb(S, trials, batch)
    assert b.peb.shape == b.speed.shape == b.aoa.shape == (3,)
    assert b.fim.shape[0] == 3 and b.fim.shape[1] == b.fim.shape[2]
    for i in range(3):
        one = irslc.crlb(S, trials[i], batch[i])
        assert one.peb == b.peb[i] and one.aoa == b.aoa[i]
        np.testing.assert_array_equal(one.fim, b.fim[i])
    with pytest.raises(InvalidInputError, match="^trial: 2 trials for a batch of 3"):
        irslc.crlb(S, trials[:2], batch)
    with pytest.raises(InvalidInputError, match="^trial: a list of trials for one frame"):
        irslc.crlb(S, trials, batch[0])
    with pytest.raises(InvalidInputError, match="^echo: a batched Echo for one trial"):
        irslc.crlb(S, trials[0], batch)
    with pytest.raises(InvalidTypeError, match=r"^trial\[1\]"):
        irslc.crlb(S, [trials[0], "t", trials[2]], batch)


def test_link_gains_accepts_a_batch():
    trials = irslc.draw_trials(S, 3, 40)
    g = irslc.link_gains(S, trials)
    assert g.sinr_rad.shape == g.sinr_com.shape == (3, S.n_carriers)
    assert g.direction.shape == g.beta.shape == (3,)
    dirs = [0.5, 1.0, 1.5]
    gd = irslc.link_gains(S, trials, direction=dirs)
    for i, t in enumerate(trials):
        one = irslc.link_gains(S, t)
        np.testing.assert_array_equal(one.sinr_com, g.sinr_com[i])
        np.testing.assert_array_equal(one.sinr_rad, g.sinr_rad[i])
        np.testing.assert_array_equal(
            irslc.link_gains(S, t, direction=dirs[i]).sinr_com, gd.sinr_com[i]
        )
    assert np.all(irslc.link_gains(S, trials, direction=1.0).direction == 1.0)
    assert irslc.link_gains(S, []).sinr_com.shape == (0, S.n_carriers)
    with pytest.raises(InvalidInputError, match="^direction: expected 3 angles, got 2"):
        irslc.link_gains(S, trials, direction=[1.0, 2.0])
    with pytest.raises(InvalidTypeError, match=r"^trial\[0\]"):
        irslc.link_gains(S, [None])
