"""The Rust echo kernel (``irslc._core``) against the independent NumPy reference.

The reference ``tests/reference/echo_ref.py`` is written from docs/model.md §§1–4 only. Checked here:

(a) ``columns`` equals the reference F(p) (docs/model.md §4) to ≤ 1e-12 relative;
(b) ``echo_batch`` with h_k = α_k e^{j2π f_d τ_k} equals the reference echo computed directly
    as the sum over paths of docs/model.md §3 (eq. 8 + D1) from the physical scene, ≤ 1e-12;
(c) the analytic Jacobian equals central finite differences of F(p) h, ≤ 1e-6 per column;
(d) the paper-literal equivalent-channel matrix (eqs. 20–22) is rank-deficient for the paper's
    setup, while the project's (K+1)-column F has full column rank — the reason for D2;
(e) bad inputs raise ``InvalidInputError`` (a ``ValueError``) naming the argument.

Each comparison is also run against deliberately wrong variants of the reference (mutants) to
show that it would catch a sign, index or conjugation mistake.

Paper parameters (docs/model.md §1, the paper's Section V): f_c = 60 GHz, Δf = 100 MHz / 128,
N_c = 10, M = 10, T_sym = 128 / 100 MHz = 1.28 µs, d_A = c / (2 f_c), c = 3e8 m/s; random scenes
per docs/model.md §2 (UE and buildings uniform by area in the 5–50 m half-annulus, 10°–170°,
speed U[0, 20] m/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import irslc._core as core

try:  # pytest's default "prepend" import mode puts tests/ on sys.path
    from reference import echo_ref as ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import echo_ref as ref

BEAMS = ("steered", "paper")
KS = (0, 1, 2, 4)
ARRAY_SIZES = (4, 8, 16)
TOL_F = 1e-12  # acceptance: F and the noise-free echo, relative (issue 2)
TOL_J = 1e-6  # acceptance: Jacobian vs finite differences, relative per column (issue 2)
SEED = 20261214
TRIALS_PER_CASE = 2  # (a): 2 beams × 4 K × 3 N_T × 3 N_R × 2 = 144 random trials (≥ 50)
BATCH = 3  # (b): 72 cases × 3 = 216 random trials

GRID = [
    pytest.param(beam, k, nt, nr, id=f"{beam}-K{k}-T{nt}-R{nr}")
    for beam in BEAMS
    for k in KS
    for nt in ARRAY_SIZES
    for nr in ARRAY_SIZES
]


def case_rng(*key: int) -> np.random.Generator:
    """A seeded generator per test case, so every case is reproducible on its own."""
    return np.random.default_rng([SEED, *key])


@dataclass
class Case:
    frame: ref.RefFrame
    q_ue: np.ndarray
    speed: float
    buildings: np.ndarray
    tau: np.ndarray
    alpha: np.ndarray
    x: np.ndarray
    p: np.ndarray
    h: np.ndarray


def transmit(frame: ref.RefFrame, rng: np.random.Generator, beam: str, q_ue) -> np.ndarray:
    """Transmit block for either beam of docs/model.md §3 with a random sensing power P ∈ [0.5, 50] W.

    ``steered`` points at a prior direction within ±5° of the true UE direction.
    """
    power = rng.uniform(0.5, 50.0)
    if beam == "steered":
        phi_b = ref.arrival_angle(frame, q_ue) + np.deg2rad(rng.uniform(-5.0, 5.0))
        symbols = ref.qpsk(rng, (frame.n_sub, frame.n_sym))
        return ref.transmit_steered(frame, power, phi_b, symbols)
    return ref.transmit_paper(frame, power)


def draw_case(frame: ref.RefFrame, rng: np.random.Generator, k_idr: int, beam: str) -> Case:
    q_ue, speed, buildings, omega = ref.draw_scene(frame, rng, k_idr)
    tau = ref.path_delays(frame, q_ue, buildings)
    alpha = ref.path_gains(frame, tau, omega)
    return Case(
        frame=frame,
        q_ue=q_ue,
        speed=speed,
        buildings=buildings,
        tau=tau,
        alpha=alpha,
        x=transmit(frame, rng, beam, q_ue),
        p=ref.params_vector(frame, q_ue, speed, buildings),
        h=ref.equivalent_channel(frame, alpha, speed, tau),
    )


def core_frame(frame: ref.RefFrame) -> core.Frame:
    return core.Frame(**frame.kwargs())


def general_frame(rng: np.random.Generator, n_tx: int, n_rx: int) -> ref.RefFrame:
    """A non-paper frame: other carrier, N_c, M, cyclic prefix, BS position and axis direction."""
    f_c = rng.uniform(20e9, 80e9)
    bandwidth = rng.uniform(50e6, 400e6)
    n_carriers = int(rng.choice([64, 128, 256]))
    cp = rng.uniform(0.0, 0.25)
    rot = rng.uniform(-np.pi, np.pi)
    return ref.RefFrame(
        carrier_hz=f_c,
        subcarrier_spacing_hz=bandwidth / n_carriers,
        n_sub=int(rng.integers(3, 17)),
        n_sym=int(rng.integers(2, 13)),
        n_tx=n_tx,
        n_rx=n_rx,
        symbol_time_s=n_carriers / bandwidth * (1.0 + cp),
        spacing_m=ref.C_LIGHT / (2.0 * f_c),
        origin=(float(rng.uniform(-100, 100)), float(rng.uniform(-100, 100))),
        axis=(float(np.cos(rot)), float(np.sin(rot))),
    )


def column_errors(j_test: np.ndarray, j_ref: np.ndarray) -> np.ndarray:
    """Per-column ‖J_test − J_ref‖ / ‖J_ref‖."""
    return np.linalg.norm(j_test - j_ref, axis=0) / np.linalg.norm(j_ref, axis=0)


# ============================================================================================
# Self-checks of the reference (numpy only): it must agree with docs/model.md's stated facts
# ============================================================================================


@pytest.mark.parametrize("k_idr", KS)
@pytest.mark.parametrize("beam", BEAMS)
def test_reference_structured_model_equals_sum_over_paths(beam, k_idr):
    """docs/model.md §4's F(p) h with h_k = α_k e^{j2π f_d τ_k} reproduces §3's echo (eq. 8 + D1)."""
    rng = case_rng(0, BEAMS.index(beam), k_idr)
    for _ in range(5):
        c = draw_case(ref.RefFrame.paper(), rng, k_idr, beam)
        y = ref.echo_direct(c.frame, c.x, c.q_ue, c.speed, c.buildings, c.alpha)
        y_f = (ref.columns(c.frame, c.x, c.p) @ c.h).reshape(y.shape)
        assert ref.relative_error(y_f, y) < 1e-13
        # without the conversion h_k = α_k e^{j2π f_d τ_k} the two routes disagree
        y_bad = (ref.columns(c.frame, c.x, c.p) @ c.alpha).reshape(y.shape)
        if c.speed > 1.0:
            assert ref.relative_error(y_bad, y) > 1e-6


def test_reference_steering_vectors():
    """Eqs. 3–4: first element 1, unit modulus, broadside = all ones, half-wavelength phase step
    −π (f'_n/f_c) cos φ between neighbours, a(π − φ) = conj a(φ)."""
    fr = ref.RefFrame.paper()
    phi = np.deg2rad(37.0)
    a = ref.steering(fr, 8, np.cos(phi))
    assert a.shape == (fr.n_sub, 8)
    np.testing.assert_allclose(a[:, 0], 1.0, rtol=0, atol=0)
    np.testing.assert_allclose(np.abs(a), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ref.steering(fr, 8, 0.0), 1.0, rtol=0, atol=0)
    f_rf = fr.carrier_hz + fr.subcarrier_spacing_hz * np.arange(1, fr.n_sub + 1)
    step = np.angle(a[:, 1] / a[:, 0])
    np.testing.assert_allclose(step, -np.pi * f_rf / fr.carrier_hz * np.cos(phi), atol=1e-13)
    np.testing.assert_allclose(ref.steering(fr, 8, np.cos(np.pi - phi)), a.conj(), atol=1e-14)
    # batching over angles
    assert ref.steering(fr, 4, np.cos([0.3, 0.7, 1.1])).shape == (3, fr.n_sub, 4)


def test_reference_subcarriers_and_doppler():
    """Eq. 2 (1-based f_n = n Δf) and f_d = 2 v f_c / c (docs/model.md §1)."""
    fr = ref.RefFrame.paper()
    f_n = ref.subcarrier_freqs(fr)
    assert f_n[0] == 781.25e3 and f_n[-1] == 7.8125e6
    assert ref.doppler_hz(fr, 20.0) == pytest.approx(8000.0, rel=1e-15)
    assert fr.symbol_time_s == pytest.approx(1.28e-6, rel=1e-15)
    assert fr.spacing_m == pytest.approx(2.5e-3, rel=1e-15)


def test_reference_paper_beam_nulls():
    """docs/model.md §3: the paper beam has nulls at 60°, 90°, 120° for N_T = 8 (exact at 90°; at
    60°/120° up to the f_n/f_c ≈ 1e-4 beam squint) and points at endfire."""
    fr = ref.RefFrame.paper(n_tx=8)
    x = ref.transmit_paper(fr, 1.0)
    peak = np.abs(ref.beam_gain(fr, x, 1.0)).max()
    assert peak == pytest.approx(8 / np.sqrt(fr.n_sym), rel=1e-3)  # endfire, coherent sum
    for deg, tol in ((60.0, 1e-3), (90.0, 1e-13), (120.0, 1e-3)):
        g = np.abs(ref.beam_gain(fr, x, np.cos(np.deg2rad(deg))))
        assert g.max() / peak < tol, deg
    # and a direction that is not a null is seen
    assert np.abs(ref.beam_gain(fr, x, np.cos(np.deg2rad(20.0)))).min() / peak > 0.5


def test_reference_steered_beam_gain():
    """The steered beam pointed exactly at the UE gives |a_n^H x| = √(P N_T) |s| (docs/model.md §3)."""
    fr = ref.RefFrame.paper(n_tx=16)
    rng = case_rng(1)
    phi = np.deg2rad(63.0)
    x = ref.transmit_steered(fr, 4.0, phi, ref.qpsk(rng, (fr.n_sub, fr.n_sym)))
    np.testing.assert_allclose(np.abs(x), np.sqrt(4.0 / 16), rtol=1e-15)
    np.testing.assert_allclose(np.abs(ref.beam_gain(fr, x, np.cos(phi))), np.sqrt(4.0 * 16), 1e-13)


def test_reference_geometry():
    """docs/model.md §2: θ_0 = φ, τ_k ≥ τ_0 and |α_k| ≤ |α_0| (triangle inequality), draws in the
    half-annulus, buildings ≥ 1 m from the UE."""
    rng = case_rng(2)
    for axis_angle in (0.0, 1.0, -2.5):
        fr = ref.RefFrame.paper(origin=(3.0, -7.0), axis=(np.cos(axis_angle), np.sin(axis_angle)))
        for _ in range(50):
            q, v, b, om = ref.draw_scene(fr, rng, 4)
            d = np.linalg.norm(q - np.asarray(fr.origin))
            assert 5.0 <= d <= 50.0 and 0.0 <= v <= 20.0
            phi = ref.arrival_angle(fr, q)
            assert np.deg2rad(10.0) - 1e-12 <= phi <= np.deg2rad(170.0) + 1e-12
            assert (q - np.asarray(fr.origin)) @ fr.e_y > 0
            assert np.all(np.linalg.norm(b - q, axis=1) >= 1.0)
            tau = ref.path_delays(fr, q, b)
            assert tau[0] == pytest.approx(2 * d / fr.c, rel=1e-15)
            assert np.all(tau[1:] >= tau[0])
            alpha = ref.path_gains(fr, tau, om)
            assert np.all(np.abs(alpha[1:]) <= np.abs(alpha[0]))
            theta = ref.path_angles(fr, q, b)
            # θ_0 and φ are the arccos of the direction cosine computed for a single point and
            # for a stack of points, whose products may round differently (seen: 1 ulp, 2.2e-16,
            # at θ = 0.195 rad, 1.2e-15 in the angle); a few ulps over sin θ ≥ sin 10° < 1e-14 rad
            assert theta[0] == pytest.approx(phi, abs=1e-14)
            np.testing.assert_allclose(np.cos(theta[1:]), ref.direction_cosine(fr, b), atol=1e-15)


@pytest.mark.parametrize("beam", BEAMS)
def test_reference_finite_differences_are_accurate(beam):
    """The FD Jacobian with the default steps agrees with a 5-point stencil at 20× the steps to
    1e-7 per column, so (c)'s 1e-6 tolerance measures the kernel, not the FD error."""
    rng = case_rng(3, BEAMS.index(beam))
    for k_idr in KS:
        c = draw_case(ref.RefFrame.paper(), rng, k_idr, beam)
        j1 = ref.jacobian_fd(c.frame, c.x, c.p, c.h)
        big = 20 * ref.default_fd_steps(k_idr)
        j2 = np.empty_like(j1)
        for i in range(c.p.size):
            dp = np.zeros_like(c.p)
            dp[i] = big[i]

            def fh(shift, c=c):
                return ref.columns(c.frame, c.x, c.p + shift) @ c.h

            j2[:, i] = (-fh(2 * dp) + 8 * fh(dp) - 8 * fh(-dp) + fh(-2 * dp)) / (12 * big[i])
        assert column_errors(j1, j2).max() < 1e-7


# ============================================================================================
# (a) columns == reference F
# ============================================================================================


@pytest.mark.parametrize(("beam", "k_idr", "n_tx", "n_rx"), GRID)
def test_columns_match_reference(beam, k_idr, n_tx, n_rx):
    frame = ref.RefFrame.paper(n_tx=n_tx, n_rx=n_rx)
    cf = core_frame(frame)
    assert cf.shape == (frame.n_sub, frame.n_sym, n_tx, n_rx)
    rng = case_rng(10, BEAMS.index(beam), k_idr, n_tx, n_rx)
    for _ in range(TRIALS_PER_CASE):
        c = draw_case(frame, rng, k_idr, beam)
        f_rust = core.columns(cf, c.x, c.p)
        assert f_rust.shape == (frame.rows, k_idr + 1)
        assert f_rust.dtype == np.complex128
        f_ref = ref.columns(frame, c.x, c.p)
        assert ref.relative_error(f_rust, f_ref) <= TOL_F


@pytest.mark.parametrize("k_idr", KS)
@pytest.mark.parametrize("beam", BEAMS)
def test_columns_match_reference_general_frame(beam, k_idr):
    """Same as (a) on non-paper frames: BS off the origin, rotated axis, other f_c, Δf, N_c, M,
    cyclic prefix — the frame arguments of ``Frame`` all matter."""
    rng = case_rng(11, BEAMS.index(beam), k_idr)
    for _ in range(6):
        frame = general_frame(rng, int(rng.choice(ARRAY_SIZES)), int(rng.choice(ARRAY_SIZES)))
        c = draw_case(frame, rng, k_idr, beam)
        f_rust = core.columns(core_frame(frame), c.x, c.p)
        assert ref.relative_error(f_rust, ref.columns(frame, c.x, c.p)) <= TOL_F


def _steering_one_based(frame, n_elem, cos_angle):
    cos_angle = np.asarray(cos_angle, dtype=float)
    f_rf = frame.carrier_hz + ref.subcarrier_freqs(frame)
    t = np.arange(1, n_elem + 1, dtype=float)
    phase = -2 * np.pi * cos_angle[..., None, None] * f_rf[:, None] * t * frame.spacing_m / frame.c
    return np.exp(1j * phase)


def _steering_carrier_only(frame, n_elem, cos_angle):
    cos_angle = np.asarray(cos_angle, dtype=float)
    t0 = np.arange(n_elem, dtype=float)
    phase = -2 * np.pi * cos_angle[..., None, None] * frame.carrier_hz * t0 * frame.spacing_m
    return np.exp(1j * np.broadcast_to(phase / frame.c, (*cos_angle.shape, frame.n_sub, n_elem)))


_ORIG_STEERING = ref.steering
_ORIG_DOPPLER = ref.doppler_hz

MUTANTS = {
    "subcarriers-0-based": (
        "subcarrier_freqs",
        lambda fr: np.arange(fr.n_sub, dtype=float) * fr.subcarrier_spacing_hz,
    ),
    "elements-1-based": ("steering", _steering_one_based),
    "steering-carrier-only": ("steering", _steering_carrier_only),
    "steering-sign": ("steering", lambda fr, n, c: _ORIG_STEERING(fr, n, c).conj()),
    "beam-aT-not-aH": (
        "beam_gain",
        lambda fr, x, c: np.einsum("nt,nmt->nm", ref.steering(fr, fr.n_tx, c), x),
    ),
    "doppler-sign": ("doppler_hz", lambda fr, v: -_ORIG_DOPPLER(fr, v)),
    "doppler-carrier-x1": ("doppler_hz", lambda fr, v: v * fr.carrier_hz / fr.c),
}


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_columns_comparison_detects_mutants(mutant, monkeypatch):
    """The (a) comparison fails for a reference with one deliberate mistake (and passes without).

    Fixed mid-size case: paper frame, N_T = N_R = 8, K = 2, steered beam, v = 15 m/s.
    """
    frame = ref.RefFrame.paper()
    c = draw_case(frame, case_rng(12), 2, "steered")
    c.p[2] = 15.0
    f_rust = core.columns(core_frame(frame), c.x, c.p)
    assert ref.relative_error(f_rust, ref.columns(frame, c.x, c.p)) <= TOL_F
    name, fn = MUTANTS[mutant]
    monkeypatch.setattr(ref, name, fn)
    assert ref.relative_error(f_rust, ref.columns(frame, c.x, c.p)) > 1e3 * TOL_F


# ============================================================================================
# (b) echo_batch == the direct sum over paths
# ============================================================================================


@pytest.mark.parametrize(("beam", "k_idr", "n_tx", "n_rx"), GRID)
def test_echo_batch_matches_direct_echo(beam, k_idr, n_tx, n_rx):
    frame = ref.RefFrame.paper(n_tx=n_tx, n_rx=n_rx)
    rng = case_rng(20, BEAMS.index(beam), k_idr, n_tx, n_rx)
    cases = [draw_case(frame, rng, k_idr, beam) for _ in range(BATCH)]
    x = np.stack([c.x for c in cases])
    p = np.stack([c.p for c in cases])
    h = np.stack([c.h for c in cases])
    y = core.echo_batch(core_frame(frame), x, p, h)
    assert y.shape == (BATCH, frame.n_sub, frame.n_sym, n_rx)
    assert y.dtype == np.complex128
    for t, c in enumerate(cases):
        y_ref = ref.echo_direct(frame, c.x, c.q_ue, c.speed, c.buildings, c.alpha)
        assert ref.relative_error(y[t], y_ref) <= TOL_F


@pytest.mark.parametrize("k_idr", KS)
@pytest.mark.parametrize("beam", BEAMS)
def test_echo_batch_matches_direct_echo_general_frame(beam, k_idr):
    rng = case_rng(21, BEAMS.index(beam), k_idr)
    for _ in range(4):
        frame = general_frame(rng, int(rng.choice(ARRAY_SIZES)), int(rng.choice(ARRAY_SIZES)))
        cases = [draw_case(frame, rng, k_idr, beam) for _ in range(BATCH)]
        y = core.echo_batch(
            core_frame(frame),
            np.stack([c.x for c in cases]),
            np.stack([c.p for c in cases]),
            np.stack([c.h for c in cases]),
        )
        for t, c in enumerate(cases):
            y_ref = ref.echo_direct(frame, c.x, c.q_ue, c.speed, c.buildings, c.alpha)
            assert ref.relative_error(y[t], y_ref) <= TOL_F


def test_echo_batch_empty_and_single():
    frame = ref.RefFrame.paper()
    cf = core_frame(frame)
    k_idr = 2
    y0 = core.echo_batch(
        cf,
        np.zeros((0, frame.n_sub, frame.n_sym, frame.n_tx), complex),
        np.zeros((0, 3 + 2 * k_idr)),
        np.zeros((0, k_idr + 1), complex),
    )
    assert y0.shape == (0, frame.n_sub, frame.n_sym, frame.n_rx)
    c = draw_case(frame, case_rng(22), k_idr, "steered")
    y1 = core.echo_batch(cf, c.x[None], c.p[None], c.h[None])[0]
    assert ref.relative_error(y1.reshape(-1), core.columns(cf, c.x, c.p) @ c.h) <= TOL_F


@pytest.mark.parametrize(
    "wrong_h",
    ["h=alpha", "h=alpha*exp(-j2pi fd tau)"],
)
def test_echo_comparison_detects_wrong_channel_conversion(wrong_h):
    """(b) would catch a wrong h_k = α_k e^{j2π f_d τ_k} (i.e. a wrong fast-time Doppler term)."""
    frame = ref.RefFrame.paper()
    c = draw_case(frame, case_rng(23), 2, "steered")
    c.speed = 15.0
    c.p[2] = 15.0
    c.h = ref.equivalent_channel(frame, c.alpha, c.speed, c.tau)
    y_ref = ref.echo_direct(frame, c.x, c.q_ue, c.speed, c.buildings, c.alpha)
    cf = core_frame(frame)
    y_ok = core.echo_batch(cf, c.x[None], c.p[None], c.h[None])[0]
    assert ref.relative_error(y_ok, y_ref) <= TOL_F
    h_bad = c.alpha if wrong_h == "h=alpha" else c.alpha**2 / c.h
    y_bad = core.echo_batch(cf, c.x[None], c.p[None], h_bad[None])[0]
    assert ref.relative_error(y_bad, y_ref) > 1e3 * TOL_F


# ============================================================================================
# (c) analytic Jacobian == central finite differences of F(p) h
# ============================================================================================


@pytest.mark.parametrize(("beam", "k_idr", "n_tx", "n_rx"), GRID)
def test_jacobian_matches_finite_differences(beam, k_idr, n_tx, n_rx):
    """Per-column relative error ≤ 1e-6 for every parameter, including the speed column, which
    is compared with its own (small) norm. Steps: see ``echo_ref.default_fd_steps``."""
    frame = ref.RefFrame.paper(n_tx=n_tx, n_rx=n_rx)
    rng = case_rng(30, BEAMS.index(beam), k_idr, n_tx, n_rx)
    c = draw_case(frame, rng, k_idr, beam)
    f_rust, j_rust = core.columns_and_jacobian(core_frame(frame), c.x, c.p, c.h)
    assert j_rust.shape == (frame.rows, 3 + 2 * k_idr)
    assert j_rust.dtype == np.complex128
    assert ref.relative_error(f_rust, ref.columns(frame, c.x, c.p)) <= TOL_F
    j_fd = ref.jacobian_fd(frame, c.x, c.p, c.h)
    assert np.all(np.linalg.norm(j_fd, axis=0) > 0)
    err = column_errors(j_rust, j_fd)
    assert err.max() <= TOL_J, dict(enumerate(err))


@pytest.mark.parametrize("k_idr", KS)
@pytest.mark.parametrize("beam", BEAMS)
def test_jacobian_general_frame_random_h(beam, k_idr):
    """(c) on non-paper frames and with a random h (not tied to the α's): J = ∂(F h)/∂p for any
    h. Steps scale with the wavelength via the same error budget (f_c ≤ 80 GHz here)."""
    rng = case_rng(31, BEAMS.index(beam), k_idr)
    for _ in range(4):
        frame = general_frame(rng, int(rng.choice(ARRAY_SIZES)), int(rng.choice(ARRAY_SIZES)))
        c = draw_case(frame, rng, k_idr, beam)
        h = (rng.normal(size=k_idr + 1) + 1j * rng.normal(size=k_idr + 1)) * 1e-4
        _, j_rust = core.columns_and_jacobian(core_frame(frame), c.x, c.p, h)
        err = column_errors(j_rust, ref.jacobian_fd(frame, c.x, c.p, h))
        assert err.max() <= TOL_J, dict(enumerate(err))


JAC_MUTANTS = ("negate-column", "swap-theta-L", "fd-of-0-based-subcarriers", "conj-h")


@pytest.mark.parametrize("mutant", JAC_MUTANTS)
def test_jacobian_comparison_detects_mutants(mutant, monkeypatch):
    """(c) fails for a sign error in any one column, swapped θ/L ordering, an FD of a wrong model,
    or the Jacobian of F conj(h)."""
    frame = ref.RefFrame.paper()
    k_idr = 2
    c = draw_case(frame, case_rng(32), k_idr, "steered")
    cf = core_frame(frame)
    _, j_rust = core.columns_and_jacobian(cf, c.x, c.p, c.h)
    j_fd = ref.jacobian_fd(frame, c.x, c.p, c.h)
    assert column_errors(j_rust, j_fd).max() <= TOL_J
    if mutant == "negate-column":
        for i in range(j_fd.shape[1]):
            j_bad = j_fd.copy()
            j_bad[:, i] *= -1
            assert column_errors(j_rust, j_bad)[i] > 1.0
        return
    if mutant == "swap-theta-L":
        order = [0, 1, 2, *range(3 + k_idr, 3 + 2 * k_idr), *range(3, 3 + k_idr)]
        assert column_errors(j_rust, j_fd[:, order]).max() > TOL_J
        return
    if mutant == "fd-of-0-based-subcarriers":
        monkeypatch.setattr(
            ref,
            "subcarrier_freqs",
            lambda fr: np.arange(fr.n_sub, dtype=float) * fr.subcarrier_spacing_hz,
        )
        j_bad = ref.jacobian_fd(frame, c.x, c.p, c.h)
    else:
        j_bad = ref.jacobian_fd(frame, c.x, c.p, c.h.conj())
    assert column_errors(j_rust, j_bad).max() > TOL_J


# ============================================================================================
# (d) the paper-literal equivalent channel (eqs. 20–22) is rank-deficient — D2
# ============================================================================================


def numerical_rank(a: np.ndarray) -> tuple[int, np.ndarray, float]:
    """SVD rank with tolerance σ_max · max(rows, cols) · ε (numpy.linalg.matrix_rank's default)."""
    s = np.linalg.svd(a, compute_uv=False)
    tol = s[0] * max(a.shape) * np.finfo(float).eps
    return int(np.sum(s > tol)), s, tol


PAPER_SETUPS = [
    pytest.param("steered", 20.0, id="steered-phi20"),
    pytest.param("paper", 20.0, id="paper-phi20"),
    pytest.param("steered", None, id="steered-random"),
    pytest.param("paper", None, id="paper-random"),
]


@pytest.mark.parametrize(("beam", "phi_deg"), PAPER_SETUPS)
def test_paper_literal_channel_matrix_is_rank_deficient(beam, phi_deg):
    """Paper setup N_c = 10, M = 10, N_T = N_R = 8, K = 2 (docs/model.md §1). The matrix [G(U), F_IDR]
    of eqs. (20)–(22) has N_R N_c + 1 = 81 columns but numerical rank N_R N_c = 80 (tolerance
    σ_max · 800 · ε ≈ 1.8e-13 σ_max), because G(U) lies in the span of the per-subcarrier IDR
    blocks; the project's F (K + 1 = 3 columns) has full column rank 3."""
    frame = ref.RefFrame.paper(n_tx=8, n_rx=8)
    k_idr = 2
    nr_nc = frame.n_rx * frame.n_sub
    rng = case_rng(40, BEAMS.index(beam), 0 if phi_deg is None else int(phi_deg))
    checked = 0
    for _ in range(3):
        c = draw_case(frame, rng, k_idr, beam)
        if phi_deg is not None:  # Fig. 2 fixes φ = 20°; keep the drawn distance
            d = np.linalg.norm(c.q_ue)
            c.q_ue = d * np.array([np.cos(np.deg2rad(phi_deg)), np.sin(np.deg2rad(phi_deg))])
            c.p[:2] = c.q_ue
            c.x = transmit(frame, rng, beam, c.q_ue)
        # a paper-beam UE in a null is invisible (every column ≈ 0); keep visible UEs only.
        # The peak of |a_n^H x| is Σ_t |x_t| (coherent sum at endfire).
        g = ref.beam_gain(frame, c.x, ref.direction_cosine(frame, c.q_ue))
        if np.abs(g).min() / np.abs(c.x[0, 0]).sum() < 1e-2:
            continue
        checked += 1
        # paper-literal: the paper's model has no slow-time Doppler (speed 0) ...
        a_lit = ref.paper_literal_matrix(frame, c.x, c.q_ue, 0.0)
        # ... and the D1 reading with the same Doppler on every path (all share f_d)
        a_d1 = ref.paper_literal_matrix(frame, c.x, c.q_ue, c.speed, doppler_in_idr=True)
        for a in (a_lit, a_d1):
            assert a.shape == (frame.rows, 1 + nr_nc)
            rank, s, tol = numerical_rank(a)
            assert rank == nr_nc, (rank, s[-3:] / s[0])
            assert s[nr_nc - 1] / s[0] > 1e-3  # a clear gap: 80 well-conditioned directions
            assert s[nr_nc] / s[0] < 1e-13  # and one that is zero to rounding
            rank_idr, _, _ = numerical_rank(a[:, 1:])
            assert rank_idr == nr_nc  # the IDR block alone is full rank: G(U) adds nothing
        # the project's structured F: full column rank K + 1 (the Rust kernel's matrix)
        f_rust = core.columns(core_frame(frame), c.x, c.p)
        rank_f, s_f, _ = numerical_rank(f_rust)
        assert rank_f == k_idr + 1
        assert s_f[-1] / s_f[0] > 1e-3
    assert checked >= 1


def test_rank_check_detects_structure():
    """The rank check can fail: a G(U) that is not a subcarrier-wise copy of a_n^H x (here: the
    DR column of a UE moving at 15 m/s against Doppler-free IDR columns) raises the rank to 81."""
    frame = ref.RefFrame.paper()
    c = draw_case(frame, case_rng(41), 2, "steered")
    a = ref.paper_literal_matrix(frame, c.x, c.q_ue, 15.0, doppler_in_idr=False)
    rank, s, _ = numerical_rank(a)
    assert rank == frame.n_rx * frame.n_sub + 1


# ============================================================================================
# (e) bad inputs raise InvalidInputError (a ValueError) whose message starts with the argument
# ============================================================================================


def _good_inputs():
    frame = ref.RefFrame.paper()
    c = draw_case(frame, case_rng(50), 2, "steered")
    return core_frame(frame), c


def _bad(kind: str, c: Case, batched: bool):
    x, p, h = c.x.copy(), c.p.copy(), c.h.copy()
    if kind == "x-shape":
        x = x[:, :, :-1].copy()
    elif kind == "p-nan":
        p[1] = np.nan
    elif kind == "p-even":
        p = p[:-1].copy()
    elif kind == "h-length":
        h = np.concatenate([h, [1.0 + 0j]])
    if batched:
        return x[None], p[None], h[None]
    return x, p, h


BAD = [
    pytest.param(fn, kind, arg, id=f"{fn}-{kind}")
    for fn, kinds in (
        ("columns", ("x-shape", "p-nan", "p-even")),
        ("columns_and_jacobian", ("x-shape", "p-nan", "p-even", "h-length")),
        ("echo_batch", ("x-shape", "p-nan", "p-even", "h-length")),
    )
    for kind in kinds
    for arg in (kind.split("-")[0],)
]


@pytest.mark.parametrize(("fn", "kind", "arg"), BAD)
def test_bad_inputs_raise_naming_the_argument(fn, kind, arg):
    cf, c = _good_inputs()
    x, p, h = _bad(kind, c, batched=fn == "echo_batch")
    call = {
        "columns": lambda: core.columns(cf, x, p),
        "columns_and_jacobian": lambda: core.columns_and_jacobian(cf, x, p, h),
        "echo_batch": lambda: core.echo_batch(cf, x, p, h),
    }[fn]
    with pytest.raises(core.InvalidInputError) as info:
        call()
    assert str(info.value).startswith(arg), str(info.value)


def test_invalid_input_error_is_value_error():
    assert issubclass(core.InvalidInputError, ValueError)


def test_good_inputs_do_not_raise():
    """Control for (e): the unmodified inputs are accepted by all three functions."""
    cf, c = _good_inputs()
    core.columns(cf, c.x, c.p)
    core.columns_and_jacobian(cf, c.x, c.p, c.h)
    core.echo_batch(cf, c.x[None], c.p[None], c.h[None])


F_ORDER = [
    pytest.param(fn, arg, id=f"{fn}-{arg}")
    for fn, args in (
        ("columns", ("x",)),
        ("columns_and_jacobian", ("x",)),
        ("echo_batch", ("x", "p", "h")),
    )
    for arg in args
]


@pytest.mark.parametrize(("fn", "arg"), F_ORDER)
def test_fortran_ordered_input_is_not_misread(fn, arg):
    """A Fortran-ordered (non-C-contiguous) array must be rejected naming the argument, or give
    the right answer — never be silently read in the wrong memory order.

    Minimal reproduction of the failure: ``core.columns(frame, np.asfortranarray(x), p)`` returns
    a matrix ≈ 100 % off the C-ordered result (the binding's ``slice`` uses ``as_slice``, which
    also accepts F-contiguous memory). A strided view is correctly rejected.
    """
    frame = ref.RefFrame.paper()
    cf = core_frame(frame)
    rng = case_rng(51)
    cases = [draw_case(frame, rng, 2, "steered") for _ in range(2)]
    c = cases[0]
    if fn == "echo_batch":
        args = {
            "x": np.stack([d.x for d in cases]),
            "p": np.stack([d.p for d in cases]),
            "h": np.stack([d.h for d in cases]),
        }
    else:
        args = {"x": c.x, "p": c.p, "h": c.h}
    expected = {
        "columns": lambda: ref.columns(frame, c.x, c.p),
        "columns_and_jacobian": lambda: ref.columns(frame, c.x, c.p),
        "echo_batch": lambda: ref.echo_direct(frame, c.x, c.q_ue, c.speed, c.buildings, c.alpha),
    }[fn]()
    args[arg] = np.asfortranarray(args[arg])
    assert not args[arg].flags.c_contiguous
    call = {
        "columns": lambda a: core.columns(cf, a["x"], a["p"]),
        "columns_and_jacobian": lambda a: core.columns_and_jacobian(cf, a["x"], a["p"], a["h"])[0],
        "echo_batch": lambda a: core.echo_batch(cf, a["x"], a["p"], a["h"])[0],
    }[fn]
    try:
        got = call(args)
    except core.InvalidInputError as err:
        assert str(err).startswith(arg), str(err)
    else:
        assert ref.relative_error(got, expected) <= TOL_F


def test_strided_input_is_rejected():
    """A strided (neither C- nor F-contiguous) x is rejected naming x."""
    cf, c = _good_inputs()
    x_strided = np.concatenate([c.x, c.x], axis=2)[:, :, ::2]
    with pytest.raises(core.InvalidInputError, match=r"^x"):
        core.columns(cf, x_strided, c.p)
