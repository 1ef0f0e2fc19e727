"""Golden-section search, the one scalar search the NumPy references share (a numerical tool,
not model maths): ``music_ref`` refines the MUSIC null, ``alloc_exact_ref`` the dual maximum."""

from __future__ import annotations

import numpy as np

INVPHI = (np.sqrt(5.0) - 1.0) / 2.0


def golden_max(f, a, b, *, tol=None, iters=None):
    """Shrink [a, b] around a maximum of the unimodal scalar f, to width ``tol`` or ``iters`` times.

    Invariant: the maximiser stays in [a, b] (if f(x1) ≥ f(x2) with x1 < x2, unimodality puts it
    in [a, x2]; symmetrically otherwise). Values only, so kinks do not matter. Exactly one of
    ``tol`` and ``iters`` is given. Returns the final ``a, b`` and the two inner points with their
    values, ``(x1, f1), (x2, f2)``.
    """
    x1 = b - INVPHI * (b - a)
    x2 = a + INVPHI * (b - a)
    f1, f2 = f(x1), f(x2)
    step = 0
    while b - a > tol if iters is None else step < iters:
        if f1 >= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - INVPHI * (b - a)
            f1 = f(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + INVPHI * (b - a)
            f2 = f(x2)
        step += 1
    return a, b, (x1, f1), (x2, f2)
