"""Independent plain-NumPy reference of the IRSLC sensing echo model.

Written from ``docs/model.md`` §§1–4 only (not from the Rust kernel), so that the Rust
``irslc._core`` functions can be checked against a second, separately derived implementation.
Every function cites the docs/model.md section / paper equation it implements.

Conventions (docs/model.md §§1–4):

* Subcarriers ``n = 1..N_c`` (1-based, eq. 2): baseband ``f_n = n Δf``; RF ``f'_n = f_c + f_n``.
* Symbols ``m = 1..M``; the slow-time phase uses ``(m − 1) T_sym``.
* Array elements ``t = 1..N`` enter as the 0-based index ``t − 1``.
* One frame is a complex array of shape ``(N_c, M, N_R)``; a stacked column matrix has its rows
  ordered ``(n, m, r)`` row-major, i.e. ``F.reshape(N_c, M, N_R, K + 1)``.
* Angles are radians, measured from the array axis: ``θ = arccos(direction cosine)``.
* The unknown vector is ``p = (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K)`` with ``L_k = c τ_k`` the
  IDR round-trip path length in metres (docs/model.md §4, "parametrise delays as path lengths").

Internal calls go through the module-level functions (``subcarrier_freqs``, ``steering``,
``beam_gain``, ``doppler_hz``) so that a test can substitute a deliberately wrong version of one
of them and show that its comparison would catch that mistake.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

#: Speed of light used by the paper (docs/model.md §1), m/s.
C_LIGHT = 3e8


@dataclass(frozen=True)
class RefFrame:
    """Fixed configuration of one sensing frame (mirrors ``irslc._core.Frame``'s arguments).

    All values SI. ``origin`` is Q_BS, ``axis`` the (unit) array axis e_x (docs/model.md §2).
    """

    carrier_hz: float
    subcarrier_spacing_hz: float
    n_sub: int
    n_sym: int
    n_tx: int
    n_rx: int
    symbol_time_s: float
    spacing_m: float
    c: float = C_LIGHT
    origin: tuple[float, float] = (0.0, 0.0)
    axis: tuple[float, float] = (1.0, 0.0)

    @classmethod
    def paper(cls, n_tx: int = 8, n_rx: int = 8, **changes) -> RefFrame:
        """The paper's Section V values (docs/model.md §1 table).

        f_c = 60 GHz; B = 100 MHz, N = 128 → Δf = B/N = 781.25 kHz; N_c = 10; M = 10;
        T_sym = N T_s (1 + cp) with cp = 0 → 128 / 100 MHz = 1.28 µs; d_A = c / (2 f_c);
        c = 3e8 m/s; N_T = N_R = 8 by default.
        """
        f_c = 60e9
        bandwidth = 100e6
        n_carriers = 128
        frame = cls(
            carrier_hz=f_c,
            subcarrier_spacing_hz=bandwidth / n_carriers,
            n_sub=10,
            n_sym=10,
            n_tx=n_tx,
            n_rx=n_rx,
            symbol_time_s=n_carriers / bandwidth,
            spacing_m=C_LIGHT / (2.0 * f_c),
            c=C_LIGHT,
        )
        return replace(frame, **changes)

    def kwargs(self) -> dict:
        """Keyword arguments for ``irslc._core.Frame(**frame.kwargs())``."""
        return asdict(self)

    @property
    def e_x(self) -> np.ndarray:
        """Unit array axis e_x (docs/model.md §2)."""
        a = np.asarray(self.axis, dtype=float)
        return a / np.linalg.norm(a)

    @property
    def e_y(self) -> np.ndarray:
        """Unit normal of the array pointing into the half-plane the array sees (y > 0)."""
        ex = self.e_x
        return np.array([-ex[1], ex[0]])

    @property
    def rows(self) -> int:
        """Number of stacked observations N_c · M · N_R."""
        return self.n_sub * self.n_sym * self.n_rx


# --------------------------------------------------------------------------------------------
# Frequencies, steering vectors, geometry (docs/model.md §§2–3, eqs. 2–4)
# --------------------------------------------------------------------------------------------


def subcarrier_freqs(frame: RefFrame) -> np.ndarray:
    """Baseband sensing subcarrier frequencies f_n = n Δf, n = 1..N_c (eq. 2), shape (N_c,)."""
    n = np.arange(1, frame.n_sub + 1, dtype=float)
    return n * frame.subcarrier_spacing_hz


def steering(frame: RefFrame, n_elem: int, cos_angle) -> np.ndarray:
    """ULA steering vectors for every subcarrier (eqs. 3–4 with the missing 1/c restored).

    a_n(φ)[t] = exp(−j 2π (t−1) f'_n d_A cos φ / c), t = 1..n_elem, f'_n = f_c + f_n.
    ``cos_angle`` may be a scalar or an array of shape S; the result has shape
    S + (N_c, n_elem).
    """
    cos_angle = np.asarray(cos_angle, dtype=float)
    f_rf = frame.carrier_hz + subcarrier_freqs(frame)  # (N_c,)
    t0 = np.arange(n_elem, dtype=float)  # t − 1
    phase = (
        -2.0
        * np.pi
        * cos_angle[..., None, None]
        * f_rf[:, None]
        * t0[None, :]
        * frame.spacing_m
        / frame.c
    )
    return np.exp(1j * phase)


def beam_gain(frame: RefFrame, x: np.ndarray, cos_phi: float) -> np.ndarray:
    """The scalar a_n^H(φ) x_{n,m} for every (n, m) (eq. 8), shape (N_c, M).

    ``x`` has shape (N_c, M, N_T); ^H is the conjugate transpose.
    """
    a = steering(frame, frame.n_tx, cos_phi)  # (N_c, N_T)
    return np.einsum("nt,nmt->nm", a.conj(), x)


def doppler_hz(frame: RefFrame, speed: float) -> float:
    """Doppler shift of the round trip, f_d = 2 v f_c / c (docs/model.md §1)."""
    return 2.0 * speed * frame.carrier_hz / frame.c


def slow_time_phase(frame: RefFrame, speed: float) -> np.ndarray:
    """The D1 slow-time Doppler factor e^{+j2π f_d (m−1) T_sym}, m = 1..M, shape (M,)."""
    m0 = np.arange(frame.n_sym, dtype=float)  # m − 1
    return np.exp(2j * np.pi * doppler_hz(frame, speed) * m0 * frame.symbol_time_s)


def direction_cosine(frame: RefFrame, q) -> np.ndarray:
    """(Q − Q_BS)·e_x / ‖Q − Q_BS‖ for points Q of shape (..., 2) (docs/model.md §2)."""
    d = np.asarray(q, dtype=float) - np.asarray(frame.origin, dtype=float)
    return (d @ frame.e_x) / np.linalg.norm(d, axis=-1)


def arrival_angle(frame: RefFrame, q) -> np.ndarray:
    """θ = arccos of the direction cosine of Q seen from the array (docs/model.md §2)."""
    return np.arccos(np.clip(direction_cosine(frame, q), -1.0, 1.0))


def path_delays(frame: RefFrame, q_ue, buildings) -> np.ndarray:
    """Round-trip delays τ_0..τ_K (docs/model.md §2), shape (K+1,).

    τ_0 = 2‖Q_UE − Q_BS‖/c (DR); τ_k = (‖Q_BS − Q_UE‖ + ‖Q_UE − Q_k‖ + ‖Q_k − Q_BS‖)/c (IDR,
    BS → UE → building k → BS).
    """
    q_bs = np.asarray(frame.origin, dtype=float)
    q_ue = np.asarray(q_ue, dtype=float)
    b = np.asarray(buildings, dtype=float).reshape(-1, 2)
    d_ue = np.linalg.norm(q_ue - q_bs)
    tau_idr = (d_ue + np.linalg.norm(b - q_ue, axis=1) + np.linalg.norm(b - q_bs, axis=1)) / frame.c
    return np.concatenate([[2.0 * d_ue / frame.c], tau_idr])


def path_angles(frame: RefFrame, q_ue, buildings) -> np.ndarray:
    """Arrival angles θ_0 = φ (direction of the UE) and θ_k = direction of Q_k (docs/model.md §2)."""
    b = np.asarray(buildings, dtype=float).reshape(-1, 2)
    q = np.vstack([np.asarray(q_ue, dtype=float)[None, :], b])
    return arrival_angle(frame, q)


def path_gains(frame: RefFrame, tau: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """α_k = e^{jω_k} / (c τ_k)² (docs/model.md §2), shape (K+1,)."""
    return np.exp(1j * np.asarray(omega)) / (frame.c * np.asarray(tau)) ** 2


# --------------------------------------------------------------------------------------------
# Transmit vectors (docs/model.md §3)
# --------------------------------------------------------------------------------------------


def qpsk(rng: np.random.Generator, shape) -> np.ndarray:
    """Unit-modulus QPSK symbols (±1 ± j)/√2."""
    bits = rng.integers(0, 2, size=(2, *np.atleast_1d(shape)))
    return ((2 * bits[0] - 1) + 1j * (2 * bits[1] - 1)) / np.sqrt(2.0)


def transmit_steered(
    frame: RefFrame, power_w: float, prior_direction: float, symbols: np.ndarray
) -> np.ndarray:
    """`steered` beam: x_{n,m} = √P · a_n(φ_b)/√N_T · s_{n,m} (docs/model.md §3), shape (N_c, M, N_T).

    ``prior_direction`` is φ_b in radians, ``symbols`` the (N_c, M) unit-modulus s_{n,m}.
    """
    w = steering(frame, frame.n_tx, np.cos(prior_direction)) / np.sqrt(frame.n_tx)  # (N_c, N_T)
    return np.sqrt(power_w) * w[:, None, :] * np.asarray(symbols)[:, :, None]


def transmit_paper(frame: RefFrame, power_w: float) -> np.ndarray:
    """`paper` beam (the paper's eq. 50 as quoted in docs/model.md §3): x = √P (1/√M) e^{−jπ(t−1)}.

    Same vector on every (n, m), data symbols s ≡ 1. The normalisation 1/√M is taken literally
    from docs/model.md (M = ``n_sym``); shape (N_c, M, N_T).
    """
    t0 = np.arange(frame.n_tx, dtype=float)
    w = np.exp(-1j * np.pi * t0) / np.sqrt(frame.n_sym)
    return np.broadcast_to(np.sqrt(power_w) * w, (frame.n_sub, frame.n_sym, frame.n_tx)).copy()


# --------------------------------------------------------------------------------------------
# The echo from the physical parameters (docs/model.md §3, eq. 8 + D1)
# --------------------------------------------------------------------------------------------


def echo_direct(
    frame: RefFrame, x: np.ndarray, q_ue, speed: float, buildings, alpha: np.ndarray
) -> np.ndarray:
    """Noise-free echo as the sum over paths, from the physical scene (docs/model.md §3, eq. 8 + D1).

    y_{n,m} = Σ_{k=0..K} α_k e^{−j2π(f_n − f_d)τ_k} e^{+j2π f_d (m−1) T_sym} b_n(θ_k)
    a_n^H(φ) x_{n,m}, with τ_k and θ_k from the UE and building positions (§2).
    Does not use the F matrix. Returns shape (N_c, M, N_R).
    """
    tau = path_delays(frame, q_ue, buildings)  # (K+1,)
    cos_theta = np.cos(path_angles(frame, q_ue, buildings))  # (K+1,)
    f_n = subcarrier_freqs(frame)  # (N_c,)
    f_d = doppler_hz(frame, speed)
    g = beam_gain(frame, x, direction_cosine(frame, q_ue))  # (N_c, M)
    slow = slow_time_phase(frame, speed)  # (M,)
    b = steering(frame, frame.n_rx, cos_theta)  # (K+1, N_c, N_R)
    fast = np.exp(-2j * np.pi * (f_n[None, :] - f_d) * tau[:, None])  # (K+1, N_c)
    y = np.zeros((frame.n_sub, frame.n_sym, frame.n_rx), dtype=complex)
    for k in range(tau.size):  # the sum over paths of eq. (8), term by term
        y += (
            alpha[k]
            * fast[k][:, None, None]
            * slow[None, :, None]
            * b[k][:, None, :]
            * g[:, :, None]
        )
    return y


# --------------------------------------------------------------------------------------------
# The structured model y = F(p) h (docs/model.md §4)
# --------------------------------------------------------------------------------------------


def n_paths(p) -> int:
    """K from len(p) = 3 + 2K."""
    p = np.asarray(p)
    if p.ndim != 1 or p.size < 3 or (p.size - 3) % 2:
        raise ValueError(f"p: expected length 3 + 2K, got shape {p.shape}")
    return (p.size - 3) // 2


def params_vector(frame: RefFrame, q_ue, speed: float, buildings) -> np.ndarray:
    """p = (x_UE, y_UE, v_UE, θ_1..θ_K, L_1..L_K) with L_k = c τ_k (docs/model.md §4)."""
    tau = path_delays(frame, q_ue, buildings)
    theta = path_angles(frame, q_ue, buildings)
    return np.concatenate([np.asarray(q_ue, dtype=float), [speed], theta[1:], frame.c * tau[1:]])


def equivalent_channel(frame: RefFrame, alpha: np.ndarray, speed: float, tau) -> np.ndarray:
    """h_k = α_k e^{j2π f_d τ_k} (docs/model.md §4), shape (K+1,)."""
    return np.asarray(alpha) * np.exp(2j * np.pi * doppler_hz(frame, speed) * np.asarray(tau))


def columns(frame: RefFrame, x: np.ndarray, p) -> np.ndarray:
    """F(p) of docs/model.md §4, shape (N_c·M·N_R, K+1), rows (n, m, r) row-major.

    Column k, entry (n, m, r): e^{−j2π f_n τ_k} e^{j2π f_d (m−1) T_sym} b_n(θ_k)[r]
    · a_n^H(φ(Q_UE)) x_{n,m}, with τ_0 = 2‖Q_UE − Q_BS‖/c and θ_0 = φ from Q_UE, and for
    k ≥ 1 θ_k = p[3 + k − 1], τ_k = L_k / c = p[3 + K + k − 1] / c.
    """
    p = np.asarray(p, dtype=float)
    k_idr = n_paths(p)
    q_ue = p[:2]
    speed = p[2]
    d_ue = np.linalg.norm(q_ue - np.asarray(frame.origin, dtype=float))
    tau = np.concatenate([[2.0 * d_ue / frame.c], p[3 + k_idr :] / frame.c])
    cos_phi = direction_cosine(frame, q_ue)
    cos_theta = np.concatenate([[cos_phi], np.cos(p[3 : 3 + k_idr])])
    f_n = subcarrier_freqs(frame)
    g = beam_gain(frame, x, cos_phi)  # (N_c, M)
    slow = slow_time_phase(frame, speed)  # (M,)
    b = steering(frame, frame.n_rx, cos_theta)  # (K+1, N_c, N_R)
    fast = np.exp(-2j * np.pi * f_n[None, :] * tau[:, None])  # (K+1, N_c)
    f = np.einsum("kn,m,knr,nm->nmrk", fast, slow, b, g)
    return f.reshape(frame.rows, k_idr + 1)


def default_fd_steps(k_idr: int) -> np.ndarray:
    """Central-difference steps for p: 1e-6 m (position), 1e-4 m/s (speed), 1e-7 rad (angles),
    1e-6 m (path lengths).

    Error budget at the paper's setup: the largest phase rate in F is that of the steering
    vectors, π (N−1) ∂cosφ/∂x ≲ 15π/5 m ≈ 10 rad/m (position) and π (N−1) ≲ 50 rad/rad (angle);
    truncation (κ s)²/6 ≲ 1e-10 and round-off ≈ ε/(κ s) ≲ 1e-10 relative. The speed enters only
    through the slow-time phase, ≈ 0.03 rad per m/s over the frame, so its step is larger.
    """
    return np.concatenate([[1e-6, 1e-6, 1e-4], np.full(k_idr, 1e-7), np.full(k_idr, 1e-6)])


def jacobian_fd(frame: RefFrame, x: np.ndarray, p, h, steps=None) -> np.ndarray:
    """Central finite differences of F(p) h with respect to p, shape (N_c·M·N_R, 3+2K).

    J[:, i] ≈ (F(p + s_i e_i) h − F(p − s_i e_i) h) / (2 s_i).
    """
    p = np.asarray(p, dtype=float)
    h = np.asarray(h, dtype=complex)
    steps = default_fd_steps(n_paths(p)) if steps is None else np.asarray(steps, dtype=float)
    jac = np.empty((frame.rows, p.size), dtype=complex)
    for i in range(p.size):
        dp = np.zeros_like(p)
        dp[i] = steps[i]
        jac[:, i] = (columns(frame, x, p + dp) @ h - columns(frame, x, p - dp) @ h) / (2 * steps[i])
    return jac


# --------------------------------------------------------------------------------------------
# The paper-literal unstructured equivalent-channel matrix (eqs. 20–22) — the reason for D2
# --------------------------------------------------------------------------------------------


def paper_literal_matrix(
    frame: RefFrame, x: np.ndarray, q_ue, speed: float = 0.0, *, doppler_in_idr: bool = False
) -> np.ndarray:
    """The paper's equivalent-channel matrix [G(U), F_IDR] of eqs. (20)–(22).

    Shape (N_c·M·N_R, 1 + N_R·N_c), rows (n, m, r) row-major.

    * First column G(U): the DR column of the §4 F matrix (τ_0, θ_0 = φ from Q_UE, with the D1
      slow-time Doppler of ``speed``; the paper's own model has no slow-time Doppler, which is
      ``speed = 0``).
    * Then one column per (n', r'), index 1 + n'·N_R + r': the entry at row (n, m, r) is
      δ_{nn'} δ_{rr'} a_n^H(φ) x_{n,m}, i.e. F_{n,m} = a_n^H(φ) x_{n,m} I_{N_R} placed
      block-diagonally over n — one free IDR vector H_IDR,n ∈ C^{N_R} per subcarrier.
      With ``doppler_in_idr`` these columns also carry e^{j2π f_d (m−1) T_sym} (the consistent
      D1 reading where all paths share f_d).
    """
    p = np.concatenate([np.asarray(q_ue, dtype=float), [speed]])
    g_col = columns(frame, x, p)[:, 0]
    g = beam_gain(frame, x, direction_cosine(frame, q_ue))  # (N_c, M)
    if doppler_in_idr:
        g = g * slow_time_phase(frame, speed)[None, :]
    eye_n = np.eye(frame.n_sub)
    eye_r = np.eye(frame.n_rx)
    idr = np.einsum("nm,nN,rR->nmrNR", g, eye_n, eye_r).reshape(frame.rows, -1)
    return np.column_stack([g_col, idr])


# --------------------------------------------------------------------------------------------
# Random scenes (docs/model.md §2)
# --------------------------------------------------------------------------------------------


def draw_point(
    frame: RefFrame,
    rng: np.random.Generator,
    d_min: float = 5.0,
    radius: float = 50.0,
    angle_deg: tuple[float, float] = (10.0, 170.0),
) -> np.ndarray:
    """A point uniform by area in the half-annulus d ∈ [d_min, R], angle in [10°, 170°] from the
    array axis, on the side of the array normal e_y (docs/model.md §2). World coordinates."""
    d = np.sqrt(rng.uniform(d_min**2, radius**2))
    psi = np.deg2rad(rng.uniform(*angle_deg))
    return np.asarray(frame.origin) + d * (np.cos(psi) * frame.e_x + np.sin(psi) * frame.e_y)


def draw_scene(frame: RefFrame, rng: np.random.Generator, k_idr: int, min_gap: float = 1.0):
    """UE position, speed U[0, 20] m/s, K buildings ≥ ``min_gap`` m from the UE, phases
    ω_k ~ U[−π, π) (docs/model.md §§1–2). Returns (q_ue, speed, buildings (K, 2), omega (K+1,))."""
    q_ue = draw_point(frame, rng)
    speed = rng.uniform(0.0, 20.0)
    buildings = np.empty((k_idr, 2))
    for k in range(k_idr):
        while True:
            q = draw_point(frame, rng)
            if np.linalg.norm(q - q_ue) >= min_gap:
                buildings[k] = q
                break
    omega = rng.uniform(-np.pi, np.pi, size=k_idr + 1)
    return q_ue, speed, buildings, omega


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """‖a − b‖ / ‖b‖ (Frobenius)."""
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))
