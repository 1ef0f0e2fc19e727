"""Peers for the tracking benchmarks (issue 14): a plain SciPy ``least_squares`` fit of the echo
model from a given full state, written from docs/model.md §4 on the independent echo reference
``echo_ref.py`` (not from the Rust).

The fit is the variable-projection form of eq. (26): for a state p the gains are the least
squares ĥ(p) = argmin ‖y − F(p) h‖² (``numpy.linalg.lstsq``), and ``least_squares`` minimises
the real-stacked residual [Re r; Im r], r = y − F(p) ĥ(p), over p with SciPy's default
trust-region reflective method and a 2-point finite-difference Jacobian, from the same start
the warm fit gets. It has no constraints (the warm starts are well inside the region).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from reference import echo_ref as ref


def projected_residual(frame: ref.RefFrame, x: np.ndarray, y: np.ndarray, p: np.ndarray):
    """[Re r; Im r] with r = y − F(p) ĥ(p) (ĥ by least squares), y flattened (n, m, r)."""
    f = ref.columns(frame, x, p)
    yv = y.reshape(-1)
    h, *_ = np.linalg.lstsq(f, yv, rcond=None)
    r = yv - f @ h
    return np.concatenate([r.real, r.imag])


def scipy_fit(frame: ref.RefFrame, x: np.ndarray, y: np.ndarray, p0: np.ndarray, tol=1e-12):
    """SciPy ``least_squares`` from ``p0``: (p̂, cost ‖r‖², the OptimizeResult)."""
    res = least_squares(lambda p: projected_residual(frame, x, y, p), np.asarray(p0, float),
                        ftol=tol, xtol=tol, gtol=tol, max_nfev=2000)  # fmt: skip
    return res.x, float(2 * res.cost), res
