"""Independent plain-NumPy reference of a full-aperture 1-D MUSIC for one path.

Written from ``docs/model.md`` §§3–4 (the echo model and "Baselines"), not from the Rust in
``rust/locate/``. It is the yardstick of the package's MUSIC on a single path (K = 0): with one
path there is nothing to decorrelate, so the plain estimator uses every receive antenna.

The estimator (angle of arrival only):

1. One path gives y_{n,m} = h e^{−j2π f_n τ} e^{j2π f_d (m−1) T_sym} u_{n,m} b_n(θ) + noise with the
   scalar transmit factor u_{n,m} = a_n^H(φ) x_{n,m} (docs/model.md §3). Every snapshot is a
   scalar multiple of b_n(θ), so the transmit factor, the delay and the Doppler change nothing
   in the signal subspace; they are not compensated (dividing by u would only reweight the
   noise of the snapshots).
2. The N_R × N_R sample covariance R = (1 / (N_c M)) Σ_n Σ_m y_{n,m} y_{n,m}^H, summed over
   subcarriers; b_n(θ) differs across the band only through f'_n = f_c + f_n (a relative
   spread of ~1e-4), so one steering vector at the centre frequency f̄' serves all.
3. Noise subspace E_n: the N_R − 1 eigenvectors of the smallest eigenvalues of R.
4. Pseudo-spectrum P(c) = 1 / ‖E_n^H b(c)‖², b(c)[r] = e^{−j2π r f̄' d_A c / c_0},
   r = 0..N_R − 1, on a fine grid of c = cos θ ∈ [−1, 1], then golden-section refinement of the
   best grid point on its two neighbouring cells; θ̂ = arccos ĉ.
"""

from __future__ import annotations

import numpy as np

try:
    from reference import echo_ref as ref
    from reference.search_ref import golden_max
except ImportError:  # pragma: no cover - when tests/ is itself a package
    from tests.reference import echo_ref as ref
    from tests.reference.search_ref import golden_max

GRID = 4001  # points of the cos θ grid (step 5e-4; the 8-element beamwidth is ~0.25)
GOLDEN_ITERS = 60


def _noise_subspace(y: np.ndarray) -> np.ndarray:
    """E_n (N_R × (N_R − 1)) of the subcarrier-summed sample covariance of y (N_c, M, N_R)."""
    snaps = y.reshape(-1, y.shape[-1])  # rows: (n, m) snapshots
    r = snaps.T @ snaps.conj() / snaps.shape[0]  # Σ y yᴴ / (N_c M)
    _, vecs = np.linalg.eigh(r)  # eigenvalues ascending
    return vecs[:, :-1]


def music_aoa(frame: ref.RefFrame, y: np.ndarray) -> float:
    """θ̂ (rad from the array axis) of the single path of one frame y (N_c, M, N_R)."""
    y = np.asarray(y, dtype=complex)
    en = _noise_subspace(y)
    f_mid = frame.carrier_hz + ref.subcarrier_freqs(frame).mean()
    kappa = 2 * np.pi * f_mid * frame.spacing_m / frame.c
    r0 = np.arange(frame.n_rx, dtype=float)

    def null_power(c):  # ‖E_nᴴ b(c)‖², c scalar or array
        c = np.asarray(c, dtype=float)
        b = np.exp(-1j * kappa * r0 * c[..., None])
        return np.sum(np.abs(b @ en.conj()) ** 2, axis=-1)

    grid = np.linspace(-1.0, 1.0, GRID)
    i = int(np.argmin(null_power(grid)))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, GRID - 1)]
    # the least null power is the greatest of its negative (negation is exact)
    lo, hi, _, _ = golden_max(lambda c: -null_power(c), lo, hi, iters=GOLDEN_ITERS)
    c = 0.5 * (lo + hi)
    if null_power(c) > null_power(grid[i]):
        c = grid[i]
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def music_aoa_batch(frame: ref.RefFrame, y: np.ndarray) -> np.ndarray:
    """``music_aoa`` over T frames y (T, N_c, M, N_R)."""
    return np.array([music_aoa(frame, yi) for yi in y])
