"""irslc.allocation: honesty, edge cases, bad input, Rust vs the NumPy reference, RACA, the dual
bound. The reference is tests/reference/alloc_ref.py (written from docs/model.md §6, bisection only);
brute-force optima of small instances enumerate all 2^N splits with it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from irslc import InvalidInputError, _core
from irslc.allocation import (
    RACA_NAMES,
    Allocation,
    allocate,
    dual_bound,
    minimize_energy,
    raca,
)

try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import alloc_exact_ref as xref
    from reference import alloc_ref as ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import alloc_exact_ref as xref
    from tests.reference import alloc_ref as ref
LN2 = np.log(2.0)
P_MAX = ref.P_MAX
ETAS = ref.ETAS


def _instances(seed, count, n=ref.N):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        sc, sr = ref.instance(rng, n)
        c_min, i_min = ref.targets(rng)
        yield sc, sr, c_min, i_min


def _honest(a: Allocation, sc, sr, c_min, i_min, p_max=P_MAX):
    """The honesty contract of every returned allocation."""
    assert a.power.shape == sc.shape and a.gamma.shape == sc.shape
    assert a.gamma.dtype == np.bool_
    assert np.all(a.power >= 0) and np.all(a.power <= p_max)
    assert a.total == pytest.approx(a.power.sum(), rel=1e-13)
    assert a.p_com == pytest.approx(a.power[a.gamma].sum(), rel=1e-13, abs=1e-300)
    assert a.p_rad == pytest.approx(a.power[~a.gamma].sum(), rel=1e-13, abs=1e-300)
    rate = np.sum(np.log1p(a.power[a.gamma] * sc[a.gamma])) / LN2
    mi = np.sum(np.log1p(a.power[~a.gamma] * sr[~a.gamma])) / LN2
    assert a.rate == pytest.approx(rate, rel=1e-12, abs=1e-12)
    assert a.mutual_information == pytest.approx(mi, rel=1e-12, abs=1e-12)
    cap_c = np.sum(np.log1p(p_max * sc[a.gamma])) / LN2
    cap_r = np.sum(np.log1p(p_max * sr[~a.gamma])) / LN2
    assert a.shortfall_com == pytest.approx(max(0.0, c_min - cap_c), abs=1e-9)
    assert a.shortfall_rad == pytest.approx(max(0.0, i_min - cap_r), abs=1e-9)
    if a.feasible:
        assert a.failed is None
        assert rate >= c_min * (1 - 1e-12)
        assert mi >= i_min * (1 - 1e-12)
    else:
        com_bad, rad_bad = a.shortfall_com > 0, a.shortfall_rad > 0
        assert com_bad or rad_bad
        assert a.failed == {(True, False): "communication", (False, True): "sensing"}.get(
            (com_bad, rad_bad), "both"
        )
        # A failed side really falls short; the other side still meets its target.
        assert rate < c_min if com_bad else rate >= c_min * (1 - 1e-12)
        assert mi < i_min if rad_bad else mi >= i_min * (1 - 1e-12)


# ---------------------------------------------------------------------------------------------
# Honesty


@pytest.mark.parametrize("power", ["waterfill", "uniform"])
def test_honesty_on_realistic_instances(power):
    n_feasible = n_infeasible = 0
    for k, (sc, sr, c_min, i_min) in enumerate(_instances(1, 150)):
        for eta in (0.1, 1.0, 3.0, 10.0, 100.0):
            a = allocate(sc, sr, eta=eta, c_min=c_min, i_min=i_min, p_max=P_MAX, power=power)
            _honest(a, sc, sr, c_min, i_min)
            np.testing.assert_array_equal(a.gamma, sc >= eta * sr)
            n_feasible += a.feasible
            n_infeasible += not a.feasible
        r = allocate(
            sc, sr, eta=1.0, c_min=c_min, i_min=i_min, p_max=P_MAX, subcarriers="random", rng=k
        )
        _honest(r, sc, sr, c_min, i_min)
        assert r.n_com == np.count_nonzero(sc >= sr)
    # The instance family exercises both outcomes.
    assert n_feasible > 100 and n_infeasible > 100


def test_infeasible_target_above_capacity():
    sc, sr = np.array([1.0, 2.0, 3.0]), np.array([1.0, 1.0, 1.0])
    cap = np.sum(np.log1p(P_MAX * sc)) / LN2
    a = allocate(sc, sr, eta=0.0, c_min=cap + 5.0, i_min=0.0, p_max=P_MAX)
    assert not a.feasible and a.failed == "communication"
    assert a.shortfall_com == pytest.approx(5.0, rel=1e-12)
    assert a.shortfall == {"communication": pytest.approx(5.0, rel=1e-12), "sensing": 0.0}
    assert np.all(a.power == P_MAX)  # the best effort, flagged, never claimed feasible
    assert a.water_level_com == np.inf


def test_empty_subset_with_positive_target():
    sc, sr = np.array([1.0, 2.0]), np.array([5.0, 5.0])
    a = allocate(sc, sr, eta=1.0, c_min=3.0, i_min=2.0, p_max=P_MAX)  # every one senses
    assert not a.gamma.any()
    assert not a.feasible and a.failed == "communication"
    assert a.shortfall_com == 3.0 and a.shortfall_rad == 0.0
    assert a.rate == 0.0 and a.mutual_information >= 2.0 * (1 - 1e-12)
    b = allocate(sc, sr, eta=1.0, c_min=3.0, i_min=1e9, p_max=P_MAX)
    assert b.failed == "both"


def test_zero_targets_give_zero_power():
    sc, sr = ref.instance(np.random.default_rng(2))
    for power in ("waterfill", "uniform"):
        a = allocate(sc, sr, eta=1.0, c_min=0.0, i_min=0.0, p_max=P_MAX, power=power)
        assert a.feasible and a.total == 0.0 and np.all(a.power == 0.0)
    s = minimize_energy(sc, sr, etas=ETAS, c_min=0.0, i_min=0.0, p_max=P_MAX)
    assert s.best_index == 0 and s.best.total == 0.0
    d = dual_bound(sc, sr, c_min=0.0, i_min=0.0, p_max=P_MAX)
    assert d.upper == 0.0 and -1e-12 < d.lower <= 0.0


def test_one_subcarrier():
    # log2(1 + 4 P) = 3 -> P = 7/4 exactly (closed form).
    a = allocate([4.0], [1.0], eta=1.0, c_min=3.0, i_min=0.0, p_max=P_MAX)
    assert a.feasible and a.power[0] == pytest.approx(1.75, rel=1e-14)
    u = allocate([4.0], [1.0], eta=1.0, c_min=3.0, i_min=0.0, p_max=P_MAX, power="uniform")
    assert u.power[0] == pytest.approx(1.75, rel=1e-14)
    x = allocate([4.0], [1.0], eta=1.0, c_min=3.0, i_min=1.0, p_max=P_MAX)
    assert not x.feasible and x.failed == "sensing" and x.shortfall_rad == 1.0


def test_ties_and_equal_gains():
    # Eq. (42) is "≥": SINR_com = η SINR_rad goes to communication.
    sc, sr = np.array([2.0, 2.0, 1.0, 4.0]), np.array([1.0, 2.0, 1.0, 2.0])
    a = allocate(sc, sr, eta=2.0, c_min=1.0, i_min=1.0, p_max=P_MAX)
    np.testing.assert_array_equal(a.gamma, [True, False, False, True])
    # Equal gains: water-filling is equal power, the same as uniform, by symmetry:
    # 4 log2(1 + 3 P) = 8 -> P = 1.
    g = np.full(4, 3.0)
    w = allocate(g, g, eta=1.0, c_min=8.0, i_min=0.0, p_max=P_MAX)
    np.testing.assert_allclose(w.power, 1.0, rtol=1e-13)


def test_explicit_split_matches_sinr_rule():
    sc, sr, c_min, i_min = next(_instances(3, 1))
    a = allocate(sc, sr, eta=1.5, c_min=c_min, i_min=i_min, p_max=P_MAX)
    b = allocate(sc, sr, c_min=c_min, i_min=i_min, p_max=P_MAX, subcarriers=sc >= 1.5 * sr)
    np.testing.assert_array_equal(a.power, b.power)


def test_results_are_frozen():
    a = allocate([1.0, 2.0], [1.0, 1.0], eta=1.0, c_min=1.0, i_min=0.5, p_max=P_MAX)
    with pytest.raises(AttributeError):
        a.total = 0.0
    with pytest.raises(ValueError):
        a.power[0] = 0.0


# ---------------------------------------------------------------------------------------------
# Bad input


GOOD = {"eta": 1.0, "c_min": 1.0, "i_min": 1.0, "p_max": P_MAX}


@pytest.mark.parametrize(
    ("sc", "sr", "kw", "arg"),
    [
        ([1.0, np.nan], [1.0, 1.0], {}, "sinr_com"),
        ([1.0, -1.0], [1.0, 1.0], {}, "sinr_com"),
        ([1.0, np.inf], [1.0, 1.0], {}, "sinr_com"),
        ([1.0, 1.0], [np.nan, 1.0], {}, "sinr_rad"),
        ([1.0, 1.0], [-0.5, 1.0], {}, "sinr_rad"),
        ([1.0, 1.0], [1.0, -np.inf], {}, "sinr_rad"),
        ([1.0, 1.0], [1.0], {}, "sinr_rad"),
        ([[1.0, 1.0]], [1.0, 1.0], {}, "sinr_com"),
        (["a", "b"], [1.0, 1.0], {}, "sinr_com"),
        ([1.0, 1.0], [1.0, 1.0], {"c_min": -1.0}, "c_min"),
        ([1.0, 1.0], [1.0, 1.0], {"c_min": np.nan}, "c_min"),
        ([1.0, 1.0], [1.0, 1.0], {"i_min": -1e-9}, "i_min"),
        ([1.0, 1.0], [1.0, 1.0], {"i_min": np.inf}, "i_min"),
        ([1.0, 1.0], [1.0, 1.0], {"p_max": 0.0}, "p_max"),
        ([1.0, 1.0], [1.0, 1.0], {"p_max": -1.0}, "p_max"),
        ([1.0, 1.0], [1.0, 1.0], {"p_max": np.inf}, "p_max"),
        ([1.0, 1.0], [1.0, 1.0], {"eta": -1.0}, "eta"),
        ([1.0, 1.0], [1.0, 1.0], {"eta": np.nan}, "eta"),
        ([1.0, 1.0], [1.0, 1.0], {"power": "greedy"}, "power"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": "best"}, "subcarriers"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": np.array([True])}, "subcarriers"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": np.array([1, 0])}, "subcarriers"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": "random", "n_com": 3}, "n_com"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": "random", "n_com": -1}, "n_com"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": "random", "rng": "seed"}, "rng"),
        ([1.0, 1.0], [1.0, 1.0], {"subcarriers": "random", "rng": -5}, "rng"),
    ],
)
def test_allocate_bad_input_names_the_argument(sc, sr, kw, arg):
    with pytest.raises(InvalidInputError, match=rf"^{arg}\b"):
        allocate(sc, sr, **{**GOOD, **kw})


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(InvalidInputError, match="'waterfill', 'uniform'"):
        allocate([1.0], [1.0], **GOOD, power="x")
    with pytest.raises(InvalidInputError, match="'sinr', 'random'"):
        allocate([1.0], [1.0], **GOOD, subcarriers="x")
    with pytest.raises(InvalidInputError, match="'RACA1', 'RACA2', 'RACA3'"):
        raca("RACA4", [1.0], [1.0], etas=[1.0], c_min=1, i_min=1, p_max=1)
    with pytest.raises(InvalidInputError, match="'waterfill', 'uniform'"):
        minimize_energy([1.0], [1.0], etas=[1.0], c_min=1, i_min=1, p_max=1, power="x")


@pytest.mark.parametrize(
    ("call", "arg"),
    [
        (lambda: minimize_energy([1.0], [1.0], etas=[], c_min=1, i_min=1, p_max=1), "etas"),
        (lambda: minimize_energy([1.0], [1.0], etas=[-1.0], c_min=1, i_min=1, p_max=1), "etas"),
        (lambda: minimize_energy([1.0], [1.0], etas=[np.inf], c_min=1, i_min=1, p_max=1), "etas"),
        (
            lambda: minimize_energy([np.nan], [1.0], etas=[1.0], c_min=1, i_min=1, p_max=1),
            "sinr_com",
        ),
        (
            lambda: raca("RACA2", [1.0], [1.0], etas=[1.0], c_min=1, i_min=1, p_max=1, draws=0),
            "draws",
        ),
        (lambda: raca("RACA1", [1.0], [-1.0], etas=[1.0], c_min=1, i_min=1, p_max=1), "sinr_rad"),
        (lambda: dual_bound([1.0], [1.0, 2.0], c_min=1, i_min=1, p_max=1), "sinr_rad"),
        (lambda: dual_bound([1.0], [1.0], c_min=1, i_min=-1, p_max=1), "i_min"),
        (lambda: dual_bound([1.0], [1.0], c_min=1, i_min=1, p_max=0), "p_max"),
    ],
)
def test_other_entry_points_name_the_argument(call, arg):
    with pytest.raises(InvalidInputError, match=rf"^{arg}\b"):
        call()


# ---------------------------------------------------------------------------------------------
# Rust vs the NumPy reference


@pytest.mark.parametrize("power", ["waterfill", "uniform"])
def test_split_allocation_matches_reference(power):
    for sc, sr, c_min, i_min in _instances(4, 60):
        for eta in (0.3, 1.0, 4.0):
            a = allocate(sc, sr, eta=eta, c_min=c_min, i_min=i_min, p_max=P_MAX, power=power)
            p, pc, pr, ok = ref.allocate_split(sc, sr, sc >= eta * sr, c_min, i_min, P_MAX, power)
            assert a.feasible == ok
            if ok:
                assert a.total == pytest.approx(pc + pr, rel=1e-9)
                np.testing.assert_allclose(a.power, p, rtol=1e-9, atol=1e-9 * P_MAX)


def test_sweep_matches_reference():
    for sc, sr, c_min, i_min in _instances(5, 25):
        s = minimize_energy(sc, sr, etas=ETAS, c_min=c_min, i_min=i_min, p_max=P_MAX)
        totals, best = ref.minimize_energy(sc, sr, ETAS, c_min, i_min, P_MAX)
        np.testing.assert_array_equal(np.isnan(s.total), np.isnan(totals))
        np.testing.assert_allclose(s.total, totals, rtol=1e-9)
        assert (s.best_index is None) == (best is None)
        if best is not None:
            assert s.best.total == pytest.approx(totals[best], rel=1e-9)
            assert s.best.total == pytest.approx(np.nanmin(s.total), rel=1e-12)
        batched = ref.minimize_energy_batched(sc, sr, ETAS, c_min, i_min, P_MAX)
        np.testing.assert_allclose(batched, totals, rtol=1e-9)


def test_sweep_reports_every_eta_consistently():
    sc, sr, c_min, i_min = next(_instances(6, 1))
    s = minimize_energy(sc, sr, etas=ETAS, c_min=c_min, i_min=i_min, p_max=P_MAX)
    assert s.best.feasible and s.best_eta == ETAS[s.best_index]
    np.testing.assert_array_equal(s.n_com + s.n_rad, np.full(len(ETAS), len(sc)))
    for k in (0, 37, s.best_index, len(ETAS) - 1):
        a = allocate(sc, sr, eta=ETAS[k], c_min=c_min, i_min=i_min, p_max=P_MAX)
        assert a.n_com == s.n_com[k] and a.feasible == s.feasible[k]
        if a.feasible:
            assert a.total == pytest.approx(s.total[k], rel=1e-12)
        else:
            assert np.isnan(s.total[k])
    # n_com is non-increasing in η (eq. 42).
    assert np.all(np.diff(s.n_com) <= 0)


def test_sweep_without_any_feasible_eta():
    sc, sr = ref.instance(np.random.default_rng(7), 16)
    s = minimize_energy(sc, sr, etas=ETAS, c_min=1e6, i_min=10.0, p_max=P_MAX)
    assert not s.best.feasible and s.best_eta is None and s.best_index is None
    assert not s.feasible.any() and np.all(np.isnan(s.total))
    assert np.all(s.shortfall > 0)


# ---------------------------------------------------------------------------------------------
# Baselines


def test_raca_definitions():
    for k, (sc, sr, c_min, i_min) in enumerate(_instances(8, 10)):
        kw = {"etas": ETAS, "c_min": c_min, "i_min": i_min, "p_max": P_MAX}
        s = minimize_energy(sc, sr, **kw)
        r1 = raca("RACA1", sc, sr, **kw)
        u = minimize_energy(sc, sr, **kw, power="uniform")
        # RACA1 is the uniform-power sweep with its own best η.
        assert r1.eta == u.best_eta and r1.median_total == u.best.total
        # On every split water-filling is optimal, so Algorithm 4 <= RACA1.
        assert s.best.total <= r1.median_total * (1 + 1e-12)
        r2 = raca("RACA2", sc, sr, **kw, rng=k, draws=200)
        r3 = raca("RACA3", sc, sr, **kw, rng=k, draws=200)
        # Same number of communication subcarriers as the proposed method's best split.
        assert r2.n_com == r3.n_com == s.best.n_com and r2.eta == s.best_eta
        assert r2.totals.shape == (200,) and r2.feasible.shape == (200,)
        assert r2.infeasible_share == pytest.approx(1 - r2.feasible.mean())
        # The median counts an infeasible draw as +inf (paired with RACA3, docs/model.md §6.6).
        med = np.median(np.where(r2.feasible, r2.totals, np.inf))
        assert r2.median_total == pytest.approx(med, rel=1e-15) or r2.median_total == med == np.inf
        assert r2.median_total <= r3.median_total
        if r2.allocation is not None:  # None when the median draw is infeasible
            assert r2.allocation.n_com == s.best.n_com and r2.allocation.feasible
        else:
            assert r2.infeasible_share >= 0.5
        # The same seed draws the same splits: per draw, water-filling <= uniform.
        both = r2.feasible & r3.feasible
        assert np.all(r2.totals[both] <= r3.totals[both] * (1 + 1e-12))
        assert np.all(r2.feasible >= r3.feasible)
        again = raca("RACA2", sc, sr, **kw, rng=k, draws=200)
        np.testing.assert_array_equal(again.totals, r2.totals)
        other = raca("RACA2", sc, sr, **kw, rng=k + 1000, draws=200)
        assert not np.array_equal(other.totals, r2.totals)


def test_random_split_keeps_count_and_varies():
    sc, sr, c_min, i_min = next(_instances(9, 1))
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(20):
        kw = {"c_min": c_min, "i_min": i_min, "p_max": P_MAX}
        a = allocate(sc, sr, **kw, subcarriers="random", n_com=40, rng=rng)
        assert a.n_com == 40
        seen.add(a.gamma.tobytes())
    assert len(seen) == 20


def test_raca_names():
    assert RACA_NAMES == ("RACA1", "RACA2", "RACA3")


# ---------------------------------------------------------------------------------------------
# The dual bound


def test_dual_lower_bound_below_every_method():
    gaps = []
    for k, (sc, sr, c_min, i_min) in enumerate(_instances(10, 40)):
        kw = {"c_min": c_min, "i_min": i_min, "p_max": P_MAX}
        d = dual_bound(sc, sr, **kw)
        # Converged unless the targets are infeasible even with time sharing (docs/model.md §6.7).
        assert d.converged == xref.lp_relaxation_feasible(sc, sr, c_min, i_min, P_MAX)
        _honest(d.allocation, sc, sr, c_min, i_min)
        s = minimize_energy(sc, sr, etas=ETAS, **kw)
        if not s.best.feasible:
            continue
        assert d.allocation.feasible
        assert d.upper == d.allocation.total and d.gap == d.upper - d.lower
        totals = [d.upper, s.best.total, *s.total[s.feasible]]
        totals += list(minimize_energy(sc, sr, etas=ETAS, **kw, power="uniform").total)
        for name in ("RACA2", "RACA3"):
            r = raca(name, sc, sr, etas=ETAS, **kw, rng=k, draws=50)
            totals += list(r.totals[r.feasible])
        for eta in (0.5, 2.0):
            for power in ("waterfill", "uniform"):
                a = allocate(sc, sr, eta=eta, power=power, **kw)
                if a.feasible:
                    totals.append(a.total)
        totals = np.array(totals)
        totals = totals[np.isfinite(totals)]
        assert np.all(d.lower <= totals), (d.lower, totals.min())
        gaps.append(d.relative_gap)
    assert len(gaps) >= 20
    # Many subcarriers: the duality gap is small (Yu & Lui 2006); measured here ~1e-4.
    assert np.median(gaps) < 1e-2


def _brute_force(sc, sr, c_min, i_min, p_max):
    """The optimum of problem (41) by enumerating all 2^N splits (reference water-filling)."""
    best = np.inf
    for bits in itertools.product((False, True), repeat=len(sc)):
        _, pc, pr, ok = ref.allocate_split(sc, sr, np.array(bits), c_min, i_min, p_max)
        if ok:
            best = min(best, pc + pr)
    return best


def test_dual_brackets_the_brute_force_optimum():
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(40):
        n = int(rng.integers(1, 9))
        sc, sr = ref.instance(rng, n)
        c_min = float(rng.uniform(0.0, 2.5 * n))
        i_min = float(rng.uniform(0.0, 2.5 * n))
        opt = _brute_force(sc, sr, c_min, i_min, P_MAX)
        d = dual_bound(sc, sr, c_min=c_min, i_min=i_min, p_max=P_MAX)
        s = minimize_energy(sc, sr, etas=ETAS, c_min=c_min, i_min=i_min, p_max=P_MAX)
        if np.isinf(opt):
            assert not d.allocation.feasible or d.upper >= opt
            continue
        checked += 1
        assert d.lower <= opt * (1 + 1e-12) + 1e-12
        if d.allocation.feasible:
            assert d.upper >= opt * (1 - 1e-9)
        if s.best.feasible:
            assert s.best.total >= opt * (1 - 1e-9)
    assert checked >= 20


def test_dual_on_infeasible_problem():
    sc, sr = np.array([1.0, 1.0]), np.array([1.0, 1.0])
    d = dual_bound(sc, sr, c_min=100.0, i_min=1.0, p_max=1.0)
    assert not d.allocation.feasible and d.allocation.failed is not None
    assert d.lower == np.inf and d.upper == np.inf
    assert not d.converged and d.status == "infeasible"


def test_core_power_method_names():
    with pytest.raises(InvalidInputError, match="power"):
        _core.Problem(np.ones(2), np.ones(2), 1.0, 1.0, 1.0).allocate("nope", eta=1.0)


def test_dual_recovery_on_a_wide_family():
    """Wider SINR ranges, N from 1 to 200, targets up to 80 % of each side's capacity: the
    recovered allocation is feasible whenever Algorithm 4 finds a feasible split, and the bound
    stays below it. (Seed 5 includes instances whose dual split misses a target by a fraction
    of a bit and needs the repair step.)"""
    rng = np.random.default_rng(5)
    etas = np.geomspace(0.01, 100.0, 30)
    checked = 0
    for _ in range(300):
        n = int(rng.integers(1, 200))
        sc, sr = 10 ** rng.uniform(-2, 3, n), 10 ** rng.uniform(-1, 1.5, n)
        cap_c = np.sum(np.log1p(P_MAX * sc)) / LN2
        cap_r = np.sum(np.log1p(P_MAX * sr)) / LN2
        c_min, i_min = rng.uniform(0, 0.8) * cap_c, rng.uniform(0, 0.8) * cap_r
        kw = {"c_min": c_min, "i_min": i_min, "p_max": P_MAX}
        d = dual_bound(sc, sr, **kw)
        _honest(d.allocation, sc, sr, c_min, i_min)
        s = minimize_energy(sc, sr, etas=etas, **kw)
        if not s.best.feasible:
            continue
        checked += 1
        assert d.converged and d.allocation.feasible
        assert d.lower <= s.best.total
        assert d.upper == d.allocation.total
    assert checked > 220


def test_the_allocate_function_does_not_shadow_its_module():
    """Issue 11 item 6: the module is `irslc.allocation`; `irslc.allocate` is the function."""
    import importlib

    import irslc

    mod = importlib.import_module("irslc.allocation")
    assert callable(irslc.allocate) and irslc.allocate is mod.allocate
    assert type(mod).__name__ == "module"
