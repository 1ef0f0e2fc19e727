"""The allocation on extreme but valid inputs (issue 10; docs/model.md §6.3, §6.7).

Gains from 5e-324 to 1e308 and zeros, targets 0..1e6, P_max 1e-300..1e300: every call either
raises a ValueError naming its argument or returns an honest result. Honest: a feasible
allocation meets both targets as recomputed here in 50-digit decimal arithmetic (to 1e-12
relative), every power is finite and in [0, P_max], an infeasible one has a positive shortfall,
and the dual's lower bound is never above its upper bound. The fuzz campaign's reproducers are
pinned first; the ones that used to hang run in a subprocess with a timeout.
"""

from __future__ import annotations

import collections
import subprocess
import sys
import textwrap
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import irslc
from irslc import _core
from irslc.allocation import Allocation

ARGUMENTS = {"sinr_com", "sinr_rad", "c_min", "i_min", "p_max", "eta", "etas", "g", "target"}

with localcontext() as _ctx:
    _ctx.prec = 50
    LN2 = Decimal(2).ln()


def _log2_1p(p: float, g: float) -> Decimal:
    """log2(1 + p g) to 50 digits from the floats as given (Decimal(float) is exact)."""
    with localcontext() as ctx:
        ctx.prec = 50
        x = Decimal(p) * Decimal(g)
        if x == 0:
            return Decimal(0)
        # 1 + x would drop a tiny x: the series, whose next term is below x * 1e-60.
        ln = x - x * x / 2 + x * x * x / 3 if x < Decimal("1e-20") else (1 + x).ln()
        return ln / LN2


def exact_rate(power, gain) -> Decimal:
    return sum((_log2_1p(float(p), float(g)) for p, g in zip(power, gain, strict=True)), Decimal(0))


def meets_exactly(rate: Decimal, target: float) -> bool:
    return rate >= Decimal(target) * (1 - Decimal("1e-12"))


def check_allocation(a: Allocation, sc, sr, c_min, i_min, p_max):
    """The honesty contract, against an independent high-precision recomputation."""
    sc, sr = np.asarray(sc, float), np.asarray(sr, float)
    assert np.all(np.isfinite(a.power)), a.power
    assert np.all(a.power >= 0) and np.all(a.power <= p_max), a.power
    assert np.isfinite(a.total) and np.isfinite(a.rate) and np.isfinite(a.mutual_information)
    rate = exact_rate(a.power[a.gamma], sc[a.gamma])
    mi = exact_rate(a.power[~a.gamma], sr[~a.gamma])
    # The reported rates are the delivered ones (relative 1e-12; absolute 1e-300 for tiny ones).
    assert abs(Decimal(a.rate) - rate) <= Decimal("1e-12") * rate + Decimal("1e-300")
    assert abs(Decimal(a.mutual_information) - mi) <= Decimal("1e-12") * mi + Decimal("1e-300")
    if a.feasible:
        assert a.failed is None
        assert meets_exactly(rate, c_min), (float(rate), c_min)
        assert meets_exactly(mi, i_min), (float(mi), i_min)
        assert a.shortfall_com == 0 and a.shortfall_rad == 0
    else:
        assert a.failed in ("communication", "sensing", "both")
        if a.failed in ("communication", "both"):
            assert a.shortfall_com > 0
        if a.failed in ("sensing", "both"):
            assert a.shortfall_rad > 0


def check_sweep(sw, sc, sr, c_min, i_min, p_max):
    for k in range(len(sw.etas)):
        if sw.feasible[k]:
            assert sw.shortfall[k] == 0 and np.isfinite(sw.total[k]) and sw.total[k] >= 0
        else:
            assert sw.shortfall[k] > 0, (k, sw.shortfall[k])
    if sw.best.feasible:
        assert sw.best.feasible and sw.feasible[sw.best_index]
        check_allocation(sw.best, sc, sr, c_min, i_min, p_max)


def check_dual(d, sc, sr, c_min, i_min, p_max):
    assert d.status in ("optimal", "infeasible", "ceiling", "iteration_limit")
    assert d.converged == (d.status == "optimal")
    check_allocation(d.allocation, sc, sr, c_min, i_min, p_max)
    assert not np.isnan(d.lower)
    if d.allocation.feasible:
        assert d.upper == d.allocation.total
    else:
        assert d.upper == np.inf
    if d.status == "infeasible":
        assert d.lower == np.inf and not d.allocation.feasible
    else:
        assert d.lower <= d.upper, (d.lower, d.upper, d.status)


def _run_isolated(code: str, timeout: float = 60.0) -> str:
    """Runs code in a fresh interpreter; a hang fails the test instead of the suite."""
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


# ---------------------------------------------------------------------------------------------
# The reproducers


def test_overflowing_product_is_not_feasible():
    # P·SINR = 5e308 overflows: the rate is log2(1 + 50e307) ≈ 1025.5 bit, far below 1e4.
    kw = dict(c_min=1e4, i_min=0.0, p_max=50.0)
    a = irslc.allocate([1e307], [1.0], eta=0, **kw)
    assert not a.feasible and a.failed == "communication"
    assert a.rate == pytest.approx(np.log2(50.0) + np.log2(1e307), rel=1e-15)
    assert a.shortfall_com == pytest.approx(1e4 - a.rate, rel=1e-15)
    check_allocation(a, [1e307], [1.0], **kw)
    d = irslc.dual_bound([1e307], [1.0], **kw)
    check_dual(d, [1e307], [1.0], **kw)
    assert d.status == "infeasible"
    # Within reach it is met, with the power the closed form gives.
    b = irslc.allocate([1e307], [1.0], eta=0, c_min=1000.0, i_min=0.0, p_max=50.0)
    assert b.feasible
    check_allocation(b, [1e307], [1.0], 1000.0, 0.0, 50.0)


def test_dual_on_subnormal_and_huge_gains_does_not_panic():
    rng = np.random.default_rng(10)
    specials = np.array([0.0, 5e-324, 1e-310, 2.2e-308, 1e-300, 1.0, 1e300, 1e308, 1.79e308])
    for _ in range(60):
        n = int(rng.integers(1, 7))
        sc, sr = rng.choice(specials, n), rng.choice(specials, n)
        c, i = (float(x) for x in rng.choice([0.0, 1e-300, 1.0, 10.0, 1e3], 2))
        pm = float(rng.choice([1e-300, 1e-10, 50.0, 1e300]))
        check_dual(irslc.dual_bound(sc, sr, c_min=c, i_min=i, p_max=pm), sc, sr, c, i, pm)


def test_dual_reproducer_returns_promptly_with_an_honest_status():
    out = _run_isolated(
        """
        import irslc
        d = irslc.dual_bound([1e-30], [5e-324], c_min=10, i_min=1e-300, p_max=1e300)
        print(d.status, d.lower, d.upper, d.allocation.feasible)
        """
    )
    status, lower, upper, feasible = out.split()
    # One subcarrier cannot serve both targets; the sensing multiplier would have to pass
    # ln 2 / 5e-324 ≈ 1.4e323 to turn the sensing side on, beyond 1e300: "ceiling".
    assert status == "ceiling" and feasible == "False"
    assert float(upper) == np.inf and float(lower) <= float(upper)
    d = irslc.dual_bound([1e-30], [5e-324], c_min=10, i_min=1e-300, p_max=1e300)
    check_dual(d, [1e-30], [5e-324], 10.0, 1e-300, 1e300)


def test_exact_waterfill_sweep_is_not_quadratic_in_n():
    # The long fuzz run of session 5: RACA2 at N = 8192 took 2.3–2.9 s of CPU time, the exact
    # sweep with water-filling being O(N) per split. At N = 2^16 that is about 150 s; along the
    # chain of splits (docs/model.md §6.4) about a second. The timeout is a hang detector.
    out = _run_isolated(
        """
        import numpy as np, irslc
        rng = np.random.default_rng(5)
        n = 1 << 16
        c, r = 10 ** rng.uniform(1, 4, n), rng.uniform(0.5, 10, n)
        s = irslc.minimize_energy(c, r, c_min=0.5 * n, i_min=0.8 * n, p_max=50.0)
        b = s.best
        print(s.status, s.etas.size, b.feasible, b.rate >= 0.5 * n, b.mutual_information >= 0.8 * n)
        """,
        timeout=60.0,
    )
    assert out.split() == ["optimal", str((1 << 16) + 1), "True", "True", "True"]


def test_p_max_or_targets_whose_total_overflows_is_a_named_error():
    # Long fuzz run, session 6: P_max = 1.8e308 on 16 subcarriers gave p_rad = inf (the best
    # effort's total). N P_max must be finite (docs/model.md §6.3); N = 1 still works.
    big = float(np.finfo(float).max)
    for call in (
        lambda: irslc.allocate([1.0, 2.0], [1.0, 1.0], eta=1.0, c_min=1.0, i_min=1.0, p_max=big),
        lambda: irslc.minimize_energy([1.0, 2.0], [1.0, 1.0], c_min=1.0, i_min=1.0, p_max=big),
        lambda: irslc.dual_bound([1.0, 2.0], [1.0, 1.0], c_min=1.0, i_min=1.0, p_max=big),
        lambda: _core.alloc_subset(np.array([1.0, 2.0]), 1.0, big, "exact"),
    ):
        with pytest.raises(irslc.InvalidInputError, match="p_max"):
            call()
    a = irslc.allocate([1.0], [1.0], eta=1.0, c_min=1.0, i_min=0.0, p_max=big)
    assert a.feasible and np.isfinite(a.total)
    # And targets whose total shortfall overflows (RACA3 with C_min = 1e300, I_min = 1.8e308).
    with pytest.raises(irslc.InvalidInputError, match="i_min"):
        _core.Problem(np.array([7e4, 3e307]), np.array([2e5, 1e8]), 1e300, big, 1.5).raca(
            "RACA3", None, 3, 159
        )


@pytest.mark.parametrize(
    "sc, sr, kw",
    [
        ([5.7, 1e300], [49600870.04682396] * 2, dict(c_min=1e-7, i_min=-0.0, p_max=1.0)),
        ([5.7, 1e300], [49600870.04682396, 7.695489294498678], dict(c_min=1e-7, i_min=0.0, p_max=1.0)),
        ([0.008368256235865583], [0.008368256235865583],
         dict(c_min=5.206354518380604e-10, i_min=0.0, p_max=535.1246860941329)),
    ],
)  # fmt: skip
def test_dual_lower_stays_below_upper_when_the_options_tie_to_rounding(sc, sr, kw):
    # Long fuzz run, session 6: the communication term at the best λ_c (e.g. ≈ 6.9e-301 on the
    # 1e300 gain, a difference of ±997-bit logarithms) came out positive, lost to the zero
    # sensing term, and the bound, without that term's rounding scale, was 2e-8..7e-8 relative
    # above the allocation.
    d = irslc.dual_bound(sc, sr, **kw)
    assert d.status == "optimal" and d.lower <= d.upper, (d.lower, d.upper)
    check_dual(d, sc, sr, **kw)


@pytest.mark.parametrize("method", ["exact", "bisection", "uniform"])
@pytest.mark.parametrize("g", [[5e-324], [1e-310], [5e-324, 1.0], [1e308, 5e-324]])
def test_subset_on_subnormal_gains_is_finite_and_honest(method, g):
    g = np.array(g)
    for target, p_max in [(1e-30, 1e300), (1.0, 50.0), (1e-300, 1e-300), (2.0, 1e300)]:
        d = _core.alloc_subset(g, target, p_max, method)
        power, feasible, shortfall, achieved = (
            d.power,
            d.feasible,
            d.shortfall,
            d.achieved,
        )
        assert np.all(np.isfinite(power)) and np.all((power >= 0) & (power <= p_max)), power
        rate = exact_rate(power, g)
        if feasible:
            assert meets_exactly(rate, target), (float(rate), target)
        else:
            assert shortfall > 0
        assert abs(Decimal(float(achieved)) - rate) <= Decimal("1e-12") * rate + Decimal("1e-300")


def test_complex_input_is_rejected_naming_the_argument():
    kw = dict(c_min=1.0, i_min=0.0, p_max=50.0)
    cases = [
        (lambda: irslc.allocate(np.array([1 + 1j]), [1.0], eta=0, **kw), "sinr_com"),
        (lambda: irslc.allocate([1.0], [1 + 0j], eta=0, **kw), "sinr_rad"),
        (lambda: irslc.allocate([1.0], [1.0], eta=np.complex128(1), **kw), "eta"),
        (
            lambda: irslc.minimize_energy([1.0], [1.0], c_min=1 + 1j, i_min=0.0, p_max=50.0),
            "c_min",
        ),
        (lambda: irslc.dual_bound([1.0], [1.0], c_min=1.0, i_min=0.0, p_max=50 + 0j), "p_max"),
        (lambda: irslc.minimize_energy([1.0], [1.0], etas=[1j], **kw), "etas"),
        (lambda: irslc.raca("RACA1", np.array([2.0 + 0j]), [1.0], **kw), "sinr_com"),
    ]
    for call, arg in cases:
        with pytest.raises(irslc.InvalidInputError, match=f"^{arg}: .*complex"):
            call()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0, -5e-324])
def test_bad_gains_are_named_by_every_entry_point(bad):
    kw = dict(c_min=1.0, i_min=1.0, p_max=50.0)
    calls = [
        lambda g: irslc.allocate(g, [1.0, 1.0], eta=1.0, **kw),
        lambda g: irslc.minimize_energy(g, [1.0, 1.0], **kw),
        lambda g: irslc.raca("RACA2", g, [1.0, 1.0], draws=3, rng=0, **kw),
        lambda g: irslc.dual_bound(g, [1.0, 1.0], **kw),
    ]
    for call in calls:
        with pytest.raises(irslc.InvalidInputError, match="^sinr_com: "):
            call(np.array([1.0, bad]))
    for method in ("exact", "bisection", "uniform"):
        with pytest.raises(irslc.InvalidInputError, match="^g: "):
            _core.alloc_subset(np.array([1.0, bad]), 1.0, 50.0, method)


def test_subnormal_target_is_decided_at_the_smallest_normal_float():
    tiny = 2.2250738585072014e-308
    for t in (5e-324, 1e-310, tiny):
        a = irslc.allocate([1.0], [1.0], eta=0, c_min=t, i_min=0.0, p_max=1.0)
        check_allocation(a, [1.0], [1.0], tiny, 0.0, 1.0)
        assert a.feasible
    # Capacity between the target and 2.2e-308: infeasible, the shortfall measured from 2.2e-308.
    a = irslc.allocate([1e-300], [1.0], eta=0, c_min=1e-310, i_min=0.0, p_max=1e-300)
    assert not a.feasible and a.shortfall_com == pytest.approx(tiny - a.rate, rel=1e-12)
    d = irslc.dual_bound([1.0], [1.0], c_min=0.0, i_min=1e-310, p_max=1.0)
    check_dual(d, [1.0], [1.0], 0.0, tiny, 1.0)


# ---------------------------------------------------------------------------------------------
# The property

SPECIAL_GAINS = [0.0, 5e-324, 1e-315, 5.6e-309, 2.2250738585072014e-308, 1e-300, 1.0, 1e300]
SPECIAL_GAINS += [1e308, 1.7976931348623157e308]
gains = st.one_of(
    st.sampled_from(SPECIAL_GAINS),
    st.floats(-323.3, 308.0).map(lambda e: float(10.0**e)),
)
targets = st.one_of(
    st.just(0.0),
    st.floats(0.0, 1e6, allow_subnormal=True),
    st.floats(-310.0, 6.0).map(lambda e: float(10.0**e)),
)
p_maxes = st.one_of(
    st.sampled_from([1e-300, 1.0, 50.0, 1e300]),
    st.floats(-300.0, 300.0).map(lambda e: float(10.0**e)),
)


@st.composite
def problems(draw):
    n = draw(st.integers(1, 6))
    sc = draw(st.lists(gains, min_size=n, max_size=n))
    sr = draw(st.lists(gains, min_size=n, max_size=n))
    return np.array(sc), np.array(sr), draw(targets), draw(targets), draw(p_maxes)


OUTCOMES: collections.Counter = collections.Counter()

PROPERTY = settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _outcome(name, call, check):
    """Runs one call: a named InvalidInputError, or a result that passes `check`."""
    try:
        r = call()
    except irslc.InvalidInputError as e:
        arg = str(e).split(":")[0]
        assert arg in ARGUMENTS, str(e)
        OUTCOMES[(name, f"InvalidInputError({arg})")] += 1
        return
    feasible = check(r)
    OUTCOMES[(name, "feasible" if feasible else "infeasible")] += 1


def _target(t: float) -> float:
    """The target the verdict is made on (a subnormal one counts as 2.2e-308, §6.3)."""
    return 2.2250738585072014e-308 if 0 < t < 2.2250738585072014e-308 else t


@PROPERTY
@given(
    problems(),
    st.sampled_from([0.0, 1.0, 1e-300, 1e300]),
    st.sampled_from(["waterfill", "uniform"]),
)
def test_allocate_is_honest_on_extreme_inputs(prob, eta, power):
    sc, sr, c, i, pm = prob
    ct, it = _target(c), _target(i)

    def check(a):
        check_allocation(a, sc, sr, ct, it, pm)
        return a.feasible

    _outcome(
        "allocate",
        lambda: irslc.allocate(sc, sr, eta=eta, c_min=c, i_min=i, p_max=pm, power=power),
        check,
    )


@PROPERTY
@given(problems(), st.sampled_from(["waterfill", "uniform"]))
def test_minimize_energy_is_honest_on_extreme_inputs(prob, power):
    sc, sr, c, i, pm = prob
    ct, it = _target(c), _target(i)

    def check(sw):
        check_sweep(sw, sc, sr, ct, it, pm)
        return sw.best.feasible

    _outcome(
        "minimize_energy",
        lambda: irslc.minimize_energy(sc, sr, c_min=c, i_min=i, p_max=pm, power=power),
        check,
    )


@PROPERTY
@given(problems(), st.sampled_from(["RACA1", "RACA2", "RACA3"]))
def test_raca_is_honest_on_extreme_inputs(prob, name):
    sc, sr, c, i, pm = prob
    ct, it = _target(c), _target(i)

    def check(r):
        check_sweep(r.sweep, sc, sr, ct, it, pm)
        assert 0.0 <= r.infeasible_share <= 1.0
        assert np.all(np.isfinite(r.totals[r.feasible])) and np.all(r.totals[r.feasible] >= 0)
        if r.allocation is not None:
            check_allocation(r.allocation, sc, sr, ct, it, pm)
        return r.allocation is not None and r.allocation.feasible

    _outcome(
        "raca",
        lambda: irslc.raca(name, sc, sr, c_min=c, i_min=i, p_max=pm, rng=1, draws=5),
        check,
    )


@PROPERTY
@given(problems())
def test_dual_bound_is_honest_on_extreme_inputs(prob):
    sc, sr, c, i, pm = prob
    ct, it = _target(c), _target(i)

    def check(d):
        check_dual(d, sc, sr, ct, it, pm)
        return d.allocation.feasible

    _outcome("dual_bound", lambda: irslc.dual_bound(sc, sr, c_min=c, i_min=i, p_max=pm), check)


def test_property_outcome_counts():
    """Prints the outcome counts of the properties above (run with -s to see them)."""
    if not OUTCOMES:
        pytest.skip("the property tests did not run in this session")
    for (name, outcome), k in sorted(OUTCOMES.items()):
        print(f"{name:16s} {outcome:24s} {k}")
    names = {name for name, _ in OUTCOMES}
    for name in names:
        assert sum(k for (n, o), k in OUTCOMES.items() if n == name and o == "feasible") > 0


@pytest.mark.parametrize("name", ["RACA2", "RACA3"])
def test_raca_with_2_to_63_draws_is_a_named_error(name):
    # Issue 10's reproducer (was a Rust "capacity overflow" panic): a named error, nothing
    # allocated.
    with pytest.raises(irslc.InvalidInputError, match="draws"):
        irslc.raca(name, [1.0, 2.0], [1.0, 1.0], c_min=1, i_min=1, p_max=50, rng=0, draws=2**63)
