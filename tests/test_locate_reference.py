"""Rust Algorithm 1 and the Rust CRLB against independent NumPy references.

(a) The plain-NumPy Algorithm 1 of ``tests/reference/locate_ref.py`` (written from
    docs/model.md §4 "Algorithm 1 as implemented") and Rust ``locate_batch`` reach the same
    estimate on the same frames (paper preset, K = 2, 8 + 8, priors σ = 1 m, 2 m/s):
    noise-free to ≤ 1e-6 m, noisy to ≤ 1e-3 m in ≥ 90 % of frames, and where they differ both
    sit at a local minimum (a reference refit from either estimate does not move).
(b) ``irslc.bound.crlb`` against a Fisher matrix built by central finite differences of the
    NumPy reference model F(p) h (``echo_ref.columns``), exact columns F, jF for Re h, Im h:
    FIM = (2/σ²) Re(JᴴJ); PEB, speed and AoA bounds to ≤ 1e-3 relative (8 + 8 and 4 + 4).
(c) CRLB sanity: on fixed well-conditioned scenes, the empirical position MSE of Rust
    ``locate_batch`` over ≥ 200 noise realisations is not below PEB² beyond Monte Carlo noise,
    MSE ≥ PEB² (1 − 4 √(2/N)), and ≤ 1.5 PEB².

Reference values all come from the two NumPy references (docs/model.md §§1–4, docs/model.md §4);
the scenes are seeded draws per docs/model.md §2.
"""

from __future__ import annotations

import numpy as np
import pytest

import irslc
from irslc.bound import crlb
from irslc.localization import draw_prior, locate_batch

try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import echo_ref as ref
    from reference import locate_ref as lref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import echo_ref as ref
    from tests.reference import locate_ref as lref

SEED = 20261214
N_AGREE = 30  # frames per noise setting in (a)
TOL_NOISE_FREE = 1e-6  # m, acceptance (issue 3 / brief)
TOL_NOISY = 1e-3  # m
MIN_SHARE = 0.90
TOL_BOUND = 1e-3  # relative, PEB / speed / AoA bound (issue 3)
N_BOUND = 12  # trials per array size in (b)
COND_MAX = 1e10  # (b): trials whose diagonally scaled FIM is worse conditioned are skipped
N_MC = 200  # (c) noise realisations per scene (≥ 200)


def _scenario(n: int = 8) -> irslc.Scenario:
    return irslc.Scenario.paper().replace(n_tx=n, n_rx=n)


def _frames(s, n, key, noise):
    rng = np.random.default_rng([SEED, *key])
    trials = irslc.draw_trials(s, n, rng)
    echo = irslc.simulate_echoes(s, trials, rng, noise=noise)
    priors = np.array([draw_prior(s, t, rng) for t in trials])
    return trials, echo, priors


def _rust_state(b, i):
    return np.concatenate([b.position[i], [b.speed[i]], b.idr_angles[i], b.idr_lengths[i]])


# ------------------------------------------------------------------------------------------
# (a) the reference Algorithm 1 and Rust locate_batch
# ------------------------------------------------------------------------------------------


def test_reference_jacobian_matches_finite_differences():
    """The reference's analytic Jacobian (written from docs/model.md §4) against echo_ref's
    central differences, ≤ 1e-6 per column; and its F(p) against echo_ref.columns, ≤ 1e-12."""
    s = _scenario()
    trials, echo, _ = _frames(s, 5, (0,), noise=False)
    fr = lref.frame_of(s)
    for i, t in enumerate(trials):
        m = lref.Model(fr, echo.x[i])
        p, h = t.state_vector(), t.equivalent_gains(s)
        f_ref = ref.columns(fr, echo.x[i], p)
        assert ref.relative_error(m.columns(p), f_ref) <= 1e-12
        assert ref.relative_error(f_ref @ h, echo.y[i].reshape(-1)) <= 1e-12
        j_fd = ref.jacobian_fd(fr, echo.x[i], p, h)
        err = np.linalg.norm(m.jacobian(p, h) - j_fd, axis=0) / np.linalg.norm(j_fd, axis=0)
        assert err.max() <= 1e-6, err


def test_reference_locate_matches_rust_noise_free():
    s = _scenario()
    trials, echo, priors = _frames(s, N_AGREE, (1,), noise=False)
    rust = locate_batch(s, echo, priors=priors)
    mine = lref.locate_batch(s, echo.y, echo.x, priors)
    truth = np.array([t.ue_position for t in trials])
    pos = np.array([f.p[:2] for f in mine])
    diff = np.linalg.norm(pos - rust.position, axis=1)
    speeds = np.array([f.p[2] for f in mine])
    # Known weakness of the documented algorithm: an IDR angle that reaches endfire (θ_k = 0
    # or π) sits where ∂F/∂θ_k ∝ sin θ_k vanishes; a fit can stall there with a nonzero
    # residual. Rust's damping floor (A + μ max(diag A, 1e-14 max diag A) + floor, not the
    # documented μ diag A) lets it step through more often than the reference, so a frame
    # is excluded when either implementation stalls there (reported, ≤ 10 % allowed).
    yy = np.sum(np.abs(echo.y) ** 2, axis=(1, 2, 3))

    def stalled(cost, angles, i):
        return cost > 1e-20 * yy[i] and np.abs(np.sin(angles)).min() < 1e-3

    stuck = np.array(
        [
            stalled(mine[i].cost, mine[i].p[3 : 3 + s.n_scatterers], i)
            or stalled(rust.cost[i], rust.idr_angles[i], i)
            for i in range(N_AGREE)
        ]
    )
    # The multi-start search branches on near-ties (which candidate, which exchange wins); a
    # rounding-level difference between the implementations can send one of them to another
    # local minimum. As in the noisy test, such a frame is allowed when both end at a local
    # minimum of the reference cost and Rust's cost is not the higher one (a Rust regression
    # into a worse minimum still fails), and it is reported.
    split = (~stuck) & (diff > TOL_NOISE_FREE)
    lines = []
    for i in np.flatnonzero(split):
        both, line = _split_frame(s, echo, mine, rust, truth, i)
        lines.append(line)
        assert both, line
        assert rust.cost[i] <= mine[i].cost * (1 + 1e-9) + 1e-28 * yy[i], line
    ok = ~stuck & ~split
    print(
        f"\nnoise-free: max |ref − rust| = {diff[ok].max():.2e} m over {ok.sum()} frames; "
        f"stalled at an endfire IDR angle (excluded): {np.flatnonzero(stuck).tolist()} "
        f"(|Δ| {np.round(diff[stuck], 4).tolist()} m); different local minima: "
        f"{np.flatnonzero(split).tolist()}\n" + "\n".join(lines)
    )
    assert stuck.mean() <= 0.1
    assert ok.mean() >= MIN_SHARE
    assert diff[ok].max() <= TOL_NOISE_FREE, diff
    assert np.linalg.norm(pos - truth, axis=1)[ok].max() <= TOL_NOISE_FREE
    assert np.abs(speeds - rust.speed)[ok].max() <= TOL_NOISE_FREE


def _split_frame(s, echo, mine, rust, truth, i) -> tuple[bool, str]:
    """Frame i where the reference and Rust disagree: are both at a local minimum of the
    reference cost, in the feasible region both are confined to? With a one-line report."""
    sr = lref.Search.for_scenario(s)  # the fit's feasible region (docs/model.md §4 step 2)
    m = lref.Model(
        lref.frame_of(s),
        echo.x[i],
        sr.extra_length,
        (sr.d_min, sr.d_max, sr.angle_min, sr.angle_max),
    )
    y = echo.y[i].reshape(-1)
    both = _stays(m, y, mine[i].p) and _stays(m, y, _rust_state(rust, i))
    d = np.linalg.norm(mine[i].p[:2] - rust.position[i])
    return both, (
        f"  frame {i}: |Δ| = {d:.3g} m, cost ref {mine[i].cost:.6e} rust {rust.cost[i]:.6e}, "
        f"err ref {np.linalg.norm(mine[i].p[:2] - truth[i]):.3g} m rust "
        f"{np.linalg.norm(rust.position[i] - truth[i]):.3g} m, both local minima: {both}"
    )


def _stays(model, y, p, tol=1e-4) -> bool:
    """A local minimum: a reference refit from the full state p moves the UE by ≤ tol m.

    The stop rule (relative cost change < 1e-12) fixes the position only to about
    PEB·√(1e-12 · cost/σ²) ≈ 3e-6 m at PEB = 0.1 m (a refit moves it by that much), hence 1e-4 m."""
    f = lref.fit(model, y, p)
    return f.converged and np.linalg.norm(f.p[:2] - p[:2]) <= tol and f.cost <= np.inf


def test_reference_locate_matches_rust_noisy():
    s = _scenario()
    trials, echo, priors = _frames(s, N_AGREE, (2,), noise=True)
    rust = locate_batch(s, echo, priors=priors)
    mine = lref.locate_batch(s, echo.y, echo.x, priors)
    pos = np.array([f.p[:2] for f in mine])
    diff = np.linalg.norm(pos - rust.position, axis=1)
    agree = diff <= TOL_NOISY
    truth = np.array([t.ue_position for t in trials])
    lines = []
    for i in np.flatnonzero(~agree):
        both, line = _split_frame(s, echo, mine, rust, truth, i)
        lines.append(line)
        assert both, line
    print(f"\nnoisy: {agree.sum()}/{N_AGREE} = {agree.mean():.0%} agree to {TOL_NOISY} m")
    print("\n".join(lines))
    assert agree.mean() >= MIN_SHARE


# ------------------------------------------------------------------------------------------
# (b) the Rust CRLB against a finite-difference Fisher matrix
# ------------------------------------------------------------------------------------------


def fd_fisher(s, trial, x) -> np.ndarray:
    """FIM over η = (p, Re h, Im h) from central differences of the reference F(p) h.

    Steps ``echo_ref.default_fd_steps`` (1e-6 m, 1e-4 m/s, 1e-7 rad, 1e-6 m); their error
    budget there gives ≲ 1e-9 relative per column, checked in (a)."""
    fr = lref.frame_of(s)
    p, h = trial.state_vector(), trial.equivalent_gains(s)
    j_p = ref.jacobian_fd(fr, x, p, h)
    f = ref.columns(fr, x, p)
    j = np.hstack([j_p, f, 1j * f])
    return 2.0 / s.sense_noise_variance_w * (j.conj().T @ j).real


def bounds_from_fim(s, trial, fim):
    """(PEB, speed bound, AoA bound, condition number of the diagonally scaled FIM)."""
    dsc = 1.0 / np.sqrt(np.diag(fim))
    scaled = fim * dsc[:, None] * dsc[None, :]
    cov = np.linalg.inv(scaled) * dsc[:, None] * dsc[None, :]
    q = trial.ue_position - np.array(s.bs_position_m)
    d = np.linalg.norm(q)
    ex = np.array(s.axis)
    dcos = ex / d - (q @ ex) * q / d**3
    grad = -dcos / np.sqrt(1.0 - (q @ ex / d) ** 2)  # ∂θ_0/∂Q, θ_0 = arccos(cos φ)
    peb = np.sqrt(np.trace(cov[:2, :2]))
    aoa = np.sqrt(grad @ cov[:2, :2] @ grad)
    return peb, np.sqrt(cov[2, 2]), aoa, np.linalg.cond(scaled)


@pytest.mark.parametrize("n", [8, 4], ids=["8+8", "4+4"])
def test_crlb_matches_finite_difference_fisher(n):
    s = _scenario(n)
    trials, echo, _ = _frames(s, N_BOUND, (3, n), noise=False)
    rows, skipped = [], []
    for i, t in enumerate(trials):
        fim = fd_fisher(s, t, echo.x[i])
        peb, spd, aoa, cond = bounds_from_fim(s, t, fim)
        if cond > COND_MAX:
            skipped.append((i, cond))
            continue
        b = crlb(s, t, echo[i])
        fim_err = np.linalg.norm(b.fim - fim) / np.linalg.norm(fim)
        rel = (abs(b.peb / peb - 1), abs(b.speed / spd - 1), abs(b.aoa / aoa - 1))
        rows.append((i, peb, cond, fim_err, *rel))
    r = np.array(rows)
    print(
        f"\n{n}+{n}: {len(rows)} trials, PEB {np.median(r[:, 1]):.3g} m (median), "
        f"cond ≤ {r[:, 2].max():.2e}; max rel. err FIM {r[:, 3].max():.2e}, PEB "
        f"{r[:, 4].max():.2e}, speed {r[:, 5].max():.2e}, AoA {r[:, 6].max():.2e}; "
        f"skipped (ill-conditioned): {skipped}"
    )
    assert len(rows) >= 10
    assert r[:, 4:].max() <= TOL_BOUND


# ------------------------------------------------------------------------------------------
# (c) CRLB sanity: the MSE of the estimator is not below the bound
# ------------------------------------------------------------------------------------------

SCENES = [  # (distance m, UE angle deg): fixed UE; buildings drawn, kept if well separated
    pytest.param((20.0, 60.0), id="d20-60deg"),
    pytest.param((15.0, 85.0), id="d15-85deg"),
    pytest.param((35.0, 40.0), id="d35-40deg"),
    # the scene that showed the c/Δf path-length aliasing before commit e8d9491 bounded the
    # IDR excess length (11/300 outliers of ~35 m, MSE/PEB² ≈ 3500)
    pytest.param((30.0, 110.0), id="d30-110deg"),
]


def _separated_trial(s, distance, angle_deg, key):
    """The first seeded draw whose buildings are ≥ 20° from the UE and from each other in angle
    and whose IDR lengths are ≥ 10 m apart and ≥ 10 m longer than the DR."""
    for j in range(1000):
        t = irslc.draw_trial(
            s,
            np.random.default_rng([SEED, *key, j]),
            distance=distance,
            angle=np.radians(angle_deg),
        )
        a = np.degrees(t.aoas)
        sep_a = min(abs(a[i] - a[k]) for i in range(3) for k in range(i))
        ln = t.path_lengths
        sep_l = min(abs(ln[i] - ln[k]) for i in range(3) for k in range(i))
        if sep_a >= 20 and sep_l >= 10:
            return t
    raise AssertionError("no well-separated scene found")  # pragma: no cover


@pytest.mark.parametrize("scene", SCENES)
def test_position_mse_is_not_below_the_peb(scene):
    s = _scenario()
    dist, ang = scene
    key = (int(dist), int(ang))
    rng = np.random.default_rng([SEED, 4, *key])
    t = _separated_trial(s, dist, ang, (4, *key))
    e0 = irslc.simulate_echoes(s, [t], rng, noise=False)
    peb = crlb(s, t, e0[0]).peb
    var = s.sense_noise_variance_w
    noise = np.sqrt(var / 2) * (
        rng.standard_normal((N_MC, *e0.y.shape[1:]))
        + 1j * rng.standard_normal((N_MC, *e0.y.shape[1:]))
    )
    y = e0.y + noise
    x = np.broadcast_to(e0.x, (N_MC, *e0.x.shape[1:])).copy()
    priors = np.array([draw_prior(s, t, rng) for _ in range(N_MC)])
    est = locate_batch(s, (y, x), priors=priors)
    err2 = np.sum((est.position - t.ue_position) ** 2, axis=1)
    mse = err2.mean()
    low = peb**2 * (1 - 4 * np.sqrt(2 / N_MC))
    print(
        f"\nscene (d = {dist} m, φ = {ang}°, buildings at "
        f"{np.round(np.degrees(t.aoas[1:]), 1)}°): PEB = {peb:.4g} m, RMSE = {np.sqrt(mse):.4g} m, "
        f"MSE/PEB² = {mse / peb**2:.3f} (lower limit {low / peb**2:.3f}), "
        f"max error {np.sqrt(err2.max()):.3g} m, not converged {np.sum(~est.converged)}, "
        f"outliers (> 10 PEB) {np.sum(err2 > 100 * peb**2)}/{N_MC}"
    )
    assert mse >= low
    assert mse <= 1.5 * peb**2
