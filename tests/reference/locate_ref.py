"""Independent plain-NumPy reference of Algorithm 1 (location sensing).

Written from ``docs/model.md`` §4, "Algorithm 1 as implemented" (and §4 of the project's first
model note, since folded into docs/model.md) — not from the Rust in ``rust/locate/``. The echo model (F(p), steering vectors, frame
conventions) is taken from the independent echo reference ``echo_ref.py``; the analytic
Jacobian ∂(F(p) h)/∂p is written here from the formulas of docs/model.md §4 (echo_ref has only
finite differences) and is checked against them in ``tests/test_locate_reference.py``.

The algorithm, step by step (docs/model.md §4):

1. least squares ĥ = argmin ‖y − F(p) h‖² by a thin QR of F(p); a diagonal entry of R below
   1e-7 × the largest marks F(p) rank-deficient and the point is rejected;
2. Levenberg–Marquardt on p with the variable-projection Jacobian J ← J − Q Qᴴ J,
   A = Re JᴴJ, b = Re Jᴴ r, (A + μ diag A) κ = b, μ₀ = 1e-3; accept if the cost falls and
   p + κ is physical (UE in front of the array, 2‖Q_UE − Q_BS‖ ≤ L_k ≤ 2‖Q_UE − Q_BS‖ +
   extra_length), then μ ← μ/3, else μ ← 4μ and retry;
3. stop on relative cost change < tol (1e-12), a step < 1e-12 relative in every parameter, a
   vanishing residual (≤ 1e-28 ‖y‖²), μ > 1e12 (no damped step lowers the cost), or max_iter;
4. initial state: a prior (x, y, v) or a coarse separable DR matched-filter search (3 starts,
   local maxima in angle ≥ 3 grid steps apart); DR-only fit, then successive IDR extraction
   (angle 1°, length 1 m over [2d̂, 2d̂ + extra_length]: the best length per angle, then the 3
   best local maxima in angle ≥ 3 grid steps apart, each refitted jointly, least cost kept);
   exchange moves DR ↔ path k; least cost over all starts (with a prior: the prior and the
   coarse starts).

Revision of 2026-12-14 20:09 (commit e8d9491, "bound IDR excess path length (no aliasing by
c/Δf), exchange moves with slack, prior as an extra start"), not yet in docs/model.md: the
upper bound L_k − 2d ≤ extra_length in the validity rule (F depends on L_k only through
e^{−j2π nΔf L_k/c}, so L_k and L_k + c/Δf give the same column), the exchanged state put
``exchange_slack`` = 0.25 m inside the boundary, and the prior as an extra start.
Revision of 20:29 (commit 4f1a727, "loose search fits with a final refine"), not yet in
docs/model.md: every fit of the search (each start's stages and exchanges) runs with
tol = max(tol, 1e-7) and max_iter = min(max_iter, 40); the least-cost result is then refitted
at the caller's tol / max_iter and the refit kept if its cost is not higher.

Revision of 22:40 (docs/model.md §4 steps 1 and 4): the rank tolerance is 1e-7 (the Rust fit
works on the Gram form FᴴF, which resolves pivots down to about √ε), and the IDR candidates are
the local maxima in angle of the best score over length per angle, as docs/model.md describes
(this reference used 2-D local maxima over (angle, length) before); peak separation is counted
in grid steps.

Revision of 2026-12-16 (issue 9, docs/model.md §4 steps 2 and 4): the search grids and the
fit are confined to the scene's feasible region (UE range in [d_min, R], UE and IDR angles in
the sector). This reference enforces it the plain way, by rejecting steps that leave it (Rust
projects them and takes active-set steps on the boundary, so it lands on the boundary where this
reference only approaches it), and it has none of the Rust "doubts and polish" moves or reserve
starts: where they find another minimum the agreement tests allow it (both at local minima).

Everything is plain NumPy, vectorised over the frame's (n, m, r) samples and over the search
grids. Conventions are those of echo_ref: rows (n, m, r) row-major, p = (x, y, v, θ_1..θ_K,
L_1..L_K) with L_k = c τ_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

try:
    from reference import echo_ref as ref
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import echo_ref as ref

RANK_TOL = 1e-7  # docs/model.md §4 step 1 (revision of 2026-12-14 22:40)
MU0 = 1e-3  # step 2
MU_UP, MU_DOWN, MU_MAX = 4.0, 3.0, 1e12  # step 2 and 3
STEP_TOL = 1e-12  # step 3: step below 1e-12 relative in every parameter
RESIDUAL_TOL = 1e-28  # step 3: ‖r‖² ≤ 1e-28 ‖y‖²


@dataclass(frozen=True)
class Search:
    """The initialiser's search region (docs/model.md §4 step 4; ``irslc.localization.init_params``)."""

    d_min: float
    d_max: float
    angle_min: float
    angle_max: float
    v_min: float
    v_max: float
    extra_length: float
    d_step: float = 0.5
    angle_step: float = np.radians(1.0)
    n_v: int = 5
    n_starts: int = 3
    length_step: float = 1.0
    n_peaks: int = 3
    peak_sep_steps: int = 3
    exchange_slack: float = 0.25

    @classmethod
    def for_scenario(cls, s) -> Search:
        """The feasible region of docs/model.md §4 step 2 (revision of 2026-12-16): d ∈
        [d_min, R], angles = the sector clipped to [1°, 179°]; speeds over [v_min, v_max], IDR
        lengths up to 2d̂ + 2R + 10 m. The fit is confined to the same region."""
        return cls(
            d_min=s.min_distance_m,
            d_max=s.cell_radius_m,
            angle_min=np.radians(max(s.angle_min_deg, 1.0)),
            angle_max=np.radians(min(s.angle_max_deg, 179.0)),
            v_min=s.speed_min_mps,
            v_max=s.speed_max_mps,
            extra_length=2.0 * s.cell_radius_m + 10.0,
        )


def frame_of(s) -> ref.RefFrame:
    """The echo_ref frame of an ``irslc.Scenario`` (same numbers as ``Scenario.frame()``)."""
    return ref.RefFrame(
        carrier_hz=s.carrier_hz,
        subcarrier_spacing_hz=s.subcarrier_spacing_hz,
        n_sub=s.n_sense_subcarriers,
        n_sym=s.n_symbols,
        n_tx=s.n_tx,
        n_rx=s.n_rx,
        symbol_time_s=s.symbol_time_s,
        spacing_m=s.element_spacing_m,
        c=s.speed_of_light_mps,
        origin=tuple(s.bs_position_m),
        axis=tuple(s.axis),
    )


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return lo + step * np.arange(n)


class Model:
    """F(p), F(p) h and the analytic ∂(F(p) h)/∂p for one frame (fixed x).

    Notation (docs/model.md §4): κ_n = 2π f'_n d_A / c; g_{n,m} = a_n^H(φ) x_{n,m};
    column k = e^{−j2π f_n L_k/c} e^{j2π f_d (m−1) T_sym} b_n(θ_k)[r] g_{n,m}, L_0 = 2d.
    """

    def __init__(self, frame: ref.RefFrame, x: np.ndarray, max_excess: float = np.inf, region=None):
        self.fr = frame
        self.max_excess = max_excess
        self.region = region  # (d_min, d_max, angle_min, angle_max) or None
        self.x = np.asarray(x, dtype=complex)
        self.f_n = ref.subcarrier_freqs(frame)
        self.kappa = 2 * np.pi * (frame.carrier_hz + self.f_n) * frame.spacing_m / frame.c
        self.t0 = np.arange(frame.n_tx, dtype=float)
        self.r0 = np.arange(frame.n_rx, dtype=float)
        self.m0t = np.arange(frame.n_sym, dtype=float) * frame.symbol_time_s
        self.dop = 2 * np.pi * 2 * frame.carrier_hz / frame.c  # ∂(slow phase)/∂v per second
        self.q_bs = np.asarray(frame.origin, dtype=float)
        self.ex = frame.e_x
        self.ey = frame.e_y

    # geometry ------------------------------------------------------------------------------
    def physical(self, p: np.ndarray) -> bool:
        """UE in front of the array and 2‖Q_UE − Q_BS‖ ≤ L_k ≤ 2‖Q_UE − Q_BS‖ + max_excess
        (docs/model.md §4 step 2; the upper bound from commit e8d9491)."""
        k = (p.size - 3) // 2
        dv = p[:2] - self.q_bs
        if not dv @ self.ey > 0:
            return False
        d = np.linalg.norm(dv)
        if self.region is not None:  # the feasible region (revision of 2026-12-16)
            d_lo, d_hi, a_lo, a_hi = self.region
            phi = np.arccos(np.clip(dv @ self.ex / d, -1, 1))
            th = p[3 : 3 + k]
            if not (d_lo <= d <= d_hi and a_lo <= phi <= a_hi):
                return False
            if np.any(th < a_lo) or np.any(th > a_hi):
                return False
        excess = p[3 + k :] - 2 * d
        return bool(np.all(excess >= 0) and np.all(excess <= self.max_excess))

    def gain(self, cos_phi: float):
        """g_{n,m} = a_n^H(φ) x_{n,m} and ∂g/∂cos φ, shape (N_c, M)."""
        ah = np.exp(1j * self.kappa[:, None] * self.t0[None, :] * cos_phi)  # conj a_n(φ)
        g = np.einsum("nt,nmt->nm", ah, self.x)
        dg = np.einsum("nt,nmt->nm", ah * (1j * self.kappa[:, None] * self.t0[None, :]), self.x)
        return g, dg

    def parts(self, p: np.ndarray):
        """Per-path factors: base[k, n, r] = e^{−j2π f_n L_k/c} b_n(θ_k)[r], g, dg, slow, geometry."""
        k = (p.size - 3) // 2
        dv = p[:2] - self.q_bs
        d = np.linalg.norm(dv)
        cphi = (dv @ self.ex) / d
        lengths = np.concatenate([[2 * d], p[3 + k :]])
        cth = np.concatenate([[cphi], np.cos(p[3 : 3 + k])])
        fast = np.exp(-2j * np.pi * self.f_n[None, :] * lengths[:, None] / self.fr.c)
        b = np.exp(-1j * self.kappa[None, :, None] * self.r0[None, None, :] * cth[:, None, None])
        base = fast[:, :, None] * b  # (K+1, N_c, N_R)
        g, dg = self.gain(cphi)
        slow = np.exp(1j * self.dop * p[2] * self.m0t)  # (M,)
        return base, g, dg, slow, dv, d, cphi

    def columns(self, p: np.ndarray) -> np.ndarray:
        """F(p), shape (N_c M N_R, K+1)."""
        base, g, _, slow, *_ = self.parts(p)
        f = (g * slow[None, :])[None, :, :, None] * base[:, :, None, :]  # (K+1, n, m, r)
        return f.reshape(base.shape[0], -1).T

    def jacobian(self, p: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Analytic ∂(F(p) h)/∂p, shape (N_c M N_R, 3+2K) (docs/model.md §4 formulas)."""
        k = (p.size - 3) // 2
        base, g, dg, slow, dv, d, cphi = self.parts(p)
        gs = g * slow[None, :]  # (n, m)
        hb = h[:, None, None] * base  # h_k e^{..} b_n(θ_k)
        s_all = hb.sum(axis=0)  # (n, r)
        fh = gs[:, :, None] * s_all[:, None, :]  # F h, (n, m, r)
        dd_dq = dv / d
        dc_dq = self.ex / d - (dv @ self.ex) * dv / d**3
        # DR column: through d (fast time) and cos φ (receive steering b_n(θ_0 = φ))
        f0h = gs[:, :, None] * hb[0][:, None, :]
        ph_d = (-2j * np.pi * 2 * self.f_n / self.fr.c)[:, None, None]
        ph_c = (-1j * self.kappa[:, None] * self.r0[None, :])[:, None, :]
        # every column: through a_n^H(φ) x (transmit gain)
        tx = (dg * slow[None, :])[:, :, None] * s_all[:, None, :]
        cols = []
        for i in range(2):
            cols.append(f0h * (ph_d * dd_dq[i] + ph_c * dc_dq[i]) + tx * dc_dq[i])
        cols.append(fh * (1j * self.dop * self.m0t)[None, :, None])
        for j in range(1, k + 1):  # θ_j
            th = p[3 + j - 1]
            fj = gs[:, :, None] * hb[j][:, None, :]
            cols.append(fj * (1j * self.kappa[:, None] * self.r0[None, :] * np.sin(th))[:, None, :])
        for j in range(1, k + 1):  # L_j
            fj = gs[:, :, None] * hb[j][:, None, :]
            cols.append(fj * (-2j * np.pi * self.f_n / self.fr.c)[:, None, None])
        return np.stack([c.reshape(-1) for c in cols], axis=1)


@dataclass
class Fit:
    p: np.ndarray
    h: np.ndarray
    cost: float
    iterations: int
    reason: str
    converged: bool


def least_squares(model: Model, y: np.ndarray, p: np.ndarray):
    """Step 1: ĥ by thin QR of F(p), with the rank check. Returns (h, Q, cost, r) or None."""
    f = model.columns(p)
    q, rr = np.linalg.qr(f)
    dg = np.abs(np.diag(rr))
    if dg.min() < RANK_TOL * dg.max():
        return None
    qy = q.conj().T @ y
    h = np.linalg.solve(rr, qy)  # R upper triangular
    r = y - q @ qy
    return h, q, float(np.vdot(r, r).real), r


def fit(model: Model, y: np.ndarray, p0, max_iter: int = 200, tol: float = 1e-12) -> Fit:
    """Steps 1–3: damped variable-projection Gauss–Newton (Levenberg–Marquardt) from p0."""
    y = np.asarray(y, dtype=complex).reshape(-1)
    p = np.asarray(p0, dtype=float).copy()
    yy = float(np.vdot(y, y).real)
    ls = least_squares(model, y, p) if model.physical(p) else None
    if ls is None:
        return Fit(p, np.full((p.size - 1) // 2, np.nan + 0j), np.inf, 0, "degenerate start", False)
    h, q, cost, r = ls
    if cost <= RESIDUAL_TOL * yy:
        return Fit(p, h, cost, 0, "residual vanished", True)
    mu = MU0
    for it in range(1, max_iter + 1):
        jac = model.jacobian(p, h)
        jac = jac - q @ (q.conj().T @ jac)  # variable projection (Kaufman)
        a = (jac.conj().T @ jac).real
        b = (jac.conj().T @ r).real
        da = np.diag(np.diag(a))
        while True:
            try:
                step = np.linalg.solve(a + mu * da, b)
            except np.linalg.LinAlgError:
                step = None
            ls_new = None
            if step is not None and np.all(np.isfinite(step)):
                p_new = p + step
                if model.physical(p_new):
                    ls_new = least_squares(model, y, p_new)
            if ls_new is not None and ls_new[2] < cost:
                break
            mu *= MU_UP
            if mu > MU_MAX:
                return Fit(p, h, cost, it - 1, "no damped step lowers the cost", True)
        mu /= MU_DOWN
        old = cost
        p = p_new
        h, q, cost, r = ls_new
        if cost <= RESIDUAL_TOL * yy:
            return Fit(p, h, cost, it, "residual vanished", True)
        if old - cost < tol * old:
            return Fit(p, h, cost, it, "relative cost change below tol", True)
        if np.all(np.abs(step) <= STEP_TOL * np.abs(p)):
            return Fit(p, h, cost, it, "step below step_tol", True)
    return Fit(p, h, cost, max_iter, "max_iter reached", False)


# ------------------------------------------------------------------------------------------
# Initialiser (docs/model.md §4 step 4)
# ------------------------------------------------------------------------------------------


def coarse_starts(model: Model, y: np.ndarray, sr: Search) -> list[np.ndarray]:
    """Coarse DR search: |f_0ᴴ y|²/‖f_0‖² over (d, φ, v), separably; the best ``n_starts``
    local maxima of the angle profile (≥ 3° apart) give the starts (x, y, v)."""
    fr = model.fr
    y3 = np.asarray(y, dtype=complex).reshape(fr.n_sub, fr.n_sym, fr.n_rx)
    ang = _grid(sr.angle_min, sr.angle_max, sr.angle_step)
    dist = _grid(sr.d_min, sr.d_max, sr.d_step)
    vel = np.linspace(sr.v_min, sr.v_max, sr.n_v)
    cphi = np.cos(ang)
    ah = np.exp(1j * model.kappa[None, :, None] * model.t0[None, None, :] * cphi[:, None, None])
    g = np.einsum("ant,nmt->anm", ah, model.x)  # (A, n, m)
    bh = np.exp(1j * model.kappa[None, :, None] * model.r0[None, None, :] * cphi[:, None, None])
    u = np.einsum("anr,nmr->anm", bh, y3) * g.conj()  # Σ_r conj(b) conj(g) y
    slow_h = np.exp(-1j * model.dop * vel[:, None] * model.m0t[None, :])  # (V, m)
    w = np.einsum("vm,anm->avn", slow_h, u)
    fast_h = np.exp(2j * np.pi * model.f_n[None, :] * 2 * dist[:, None] / fr.c)  # (D, n)
    z = np.einsum("dn,avn->avd", fast_h, w)
    norm = fr.n_rx * np.sum(np.abs(g) ** 2, axis=(1, 2))  # ‖f_0‖², depends on φ only
    score = np.abs(z) ** 2 / norm[:, None, None]
    flat = score.reshape(ang.size, -1)
    best = flat.argmax(axis=1)
    prof = flat[np.arange(ang.size), best]
    peaks = _local_maxima_1d(prof)
    chosen = _pick_separated(peaks, prof[peaks], peaks, sr.peak_sep_steps, sr.n_starts)
    starts = []
    for i in chosen:
        iv, idist = np.unravel_index(best[i], (vel.size, dist.size))
        q = model.q_bs + dist[idist] * (np.cos(ang[i]) * model.ex + np.sin(ang[i]) * model.ey)
        starts.append(np.array([q[0], q[1], vel[iv]]))
    return starts


def _local_maxima_1d(v: np.ndarray) -> np.ndarray:
    left = np.concatenate([[-np.inf], v[:-1]])
    right = np.concatenate([v[1:], [-np.inf]])
    idx = np.flatnonzero((v >= left) & (v >= right))
    return idx if idx.size else np.array([int(np.argmax(v))])


def _pick_separated(idx, scores, steps, sep_steps, n) -> list[int]:
    """Greedy: the highest peaks first, skipping any fewer than ``sep_steps`` grid steps from one
    already kept (``steps`` are the peaks' angle grid indices)."""
    out, kept = [], []
    for j in np.argsort(-scores, kind="stable"):
        if all(abs(int(steps[j]) - a) >= sep_steps for a in kept):
            out.append(int(idx[j]))
            kept.append(int(steps[j]))
            if len(out) == n:
                break
    return out


def idr_candidates(model: Model, fitted: Fit, y: np.ndarray, sr: Search) -> list[tuple]:
    """Score of one more column on the residual over angle (1°) and length (1 m) in
    [2d̂, 2d̂ + extra_length]; per angle the best length, then the best 3 local maxima of that
    profile in angle, ≥ 3 grid steps apart (docs/model.md §4 step 4)."""
    fr = model.fr
    p = fitted.p
    base, g, _, slow, dv, d, _ = model.parts(p)
    fh = (
        (g * slow[None, :])[None, :, :, None] * base[:, :, None, :] * fitted.h[:, None, None, None]
    ).sum(0)
    res = np.asarray(y, dtype=complex).reshape(fr.n_sub, fr.n_sym, fr.n_rx) - fh
    ang = _grid(sr.angle_min, sr.angle_max, sr.angle_step)
    lens = _grid(2 * d, 2 * d + sr.extra_length, sr.length_step)
    zr = np.einsum("nm,nmr->nr", (g * slow[None, :]).conj(), res)
    bh = np.exp(
        1j * model.kappa[None, :, None] * model.r0[None, None, :] * np.cos(ang)[:, None, None]
    )
    w = np.einsum("anr,nr->an", bh, zr)
    fast_h = np.exp(2j * np.pi * model.f_n[None, :] * lens[:, None] / fr.c)
    score = np.abs(w @ fast_h.T) ** 2  # (A, L); ‖column‖² is the same for every (θ, L)
    best_len = score.argmax(axis=1)  # the best length per angle (the first, on ties)
    prof = score[np.arange(ang.size), best_len]
    peaks = _local_maxima_1d(prof)
    chosen = _pick_separated(peaks, prof[peaks], peaks, sr.peak_sep_steps, sr.n_peaks)
    return [(ang[i], max(lens[best_len[i]], 2 * d + 1e-3)) for i in chosen]


def with_path(p: np.ndarray, theta: float, length: float) -> np.ndarray:
    k = (p.size - 3) // 2
    return np.concatenate([p[:3], p[3 : 3 + k], [theta], p[3 + k :], [length]])


def exchange(model: Model, p: np.ndarray, j: int, slack: float) -> np.ndarray:
    """Swap the DR with IDR path j (0-based): the UE goes to (θ_j, L_j/2), path j to (φ̂, 2d̂).

    The swapped state lies on the boundary L ≥ 2d' = L_j by construction; every IDR length is
    raised to at least L_j + ``slack`` (commit e8d9491: "exchange moves with slack"), so the
    refit can move both ways and round-off in 2‖Q'‖ does not decide whether it is tried."""
    k = (p.size - 3) // 2
    dv = p[:2] - model.q_bs
    d = np.linalg.norm(dv)
    phi = np.arccos(np.clip(dv @ model.ex / d, -1, 1))
    th, ln = p[3 + j], p[3 + k + j]
    q = model.q_bs + 0.5 * ln * (np.cos(th) * model.ex + np.sin(th) * model.ey)
    out = p.copy()
    out[:2] = q
    out[3 + j] = phi
    out[3 + k + j] = 2 * d
    out[3 + k :] = np.maximum(out[3 + k :], ln + slack)
    return out


SEARCH_TOL, SEARCH_MAX_ITER = 1e-7, 40  # the loose search fits (commit 4f1a727)


def extract_paths(model: Model, y, start, k: int, sr: Search, max_iter=200, tol=1e-12) -> Fit:
    """From a start (x, y, v): the DR alone, then IDR paths one at a time (3 candidates each,
    joint refit, least cost), then the exchange moves; all with the loose search settings."""
    tol, max_iter = max(tol, SEARCH_TOL), min(max_iter, SEARCH_MAX_ITER)
    best = fit(model, y, np.asarray(start, dtype=float), max_iter, tol)
    for _ in range(k):
        if not np.isfinite(best.cost):
            break
        cands = idr_candidates(model, best, y, sr)
        fits = [fit(model, y, with_path(best.p, th, ln), max_iter, tol) for th, ln in cands]
        best = min(fits, key=lambda f: f.cost) if fits else best
    if k and np.isfinite(best.cost):
        swaps = [
            fit(model, y, exchange(model, best.p, j, sr.exchange_slack), max_iter, tol)
            for j in range(k)
        ]
        best = min([best, *swaps], key=lambda f: f.cost)
    return best


def locate(frame: ref.RefFrame, y, x, k: int, sr: Search, prior=None, max_iter=200, tol=1e-12):
    """Algorithm 1 on one frame; returns the best :class:`Fit` over all starts."""
    region = (sr.d_min, sr.d_max, sr.angle_min, sr.angle_max)
    model = Model(frame, x, sr.extra_length, region)
    y = np.asarray(y, dtype=complex).reshape(-1)
    starts = coarse_starts(model, y, sr)
    if prior is not None:
        starts = [np.asarray(prior, dtype=float), *starts]
    fits = [extract_paths(model, y, s0, k, sr, max_iter, tol) for s0 in starts]
    best = min(fits, key=lambda f: f.cost)
    if not np.isfinite(best.cost):
        return best
    fine = fit(model, y, best.p, max_iter, tol)  # refine the winner at the full tolerance
    return fine if fine.cost <= best.cost else best


def locate_batch(scenario, y, x, priors=None, max_iter=200, tol=1e-12) -> list[Fit]:
    """``locate`` over T frames of an ``irslc.Scenario`` (y (T, N_c, M, N_R), x (T, N_c, M, N_T))."""
    fr = frame_of(scenario)
    sr = Search.for_scenario(scenario)
    k = scenario.n_scatterers
    return [
        locate(fr, y[i], x[i], k, sr, None if priors is None else priors[i], max_iter, tol)
        for i in range(len(y))
    ]
