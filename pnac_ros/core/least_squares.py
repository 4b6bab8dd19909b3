"""
Stable least-squares solves for the critics: Cholesky or lstsq with a ridge, no inverse.

The ridge is relative (``ridge`` times the mean diagonal of the normal matrix), so one value
serves problems of any scale; a matrix that carries no information (all zeros, e.g. a
window of identical episodes after centring) gives ``None``: a defined "no estimate".
"""

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray

__all__ = ['ridge_solve', 'tikhonov_solve']


def ridge_solve(M: ArrayLike, v: ArrayLike, ridge: float) -> FloatArray | None:
    """
    Return x solving (M + ridge * s I) x = v for symmetric PSD M, s = trace(M) / n.

    Shapes: M (n, n), v (n,), x (n,). Cholesky first; if round-off makes the shifted M
    indefinite, least squares. ``None`` when s is 0 or the data are not finite.
    """
    M, v = np.asarray(M, dtype=float), np.asarray(v, dtype=float)
    n = len(v)
    s = float(np.trace(M)) / n
    if not (np.isfinite(s) and s > 0.0 and np.all(np.isfinite(v))):
        return None
    Mr = M + (max(float(ridge), 0.0) * s) * np.eye(n)
    try:
        L = np.linalg.cholesky(Mr)
        x = np.linalg.solve(L.T, np.linalg.solve(L, v))
    except np.linalg.LinAlgError:
        x = np.linalg.lstsq(Mr, v, rcond=None)[0]
    return x if np.all(np.isfinite(x)) else None


def tikhonov_solve(A: ArrayLike, b: ArrayLike, ridge: float) -> FloatArray | None:
    """
    Return argmin |A x - b|^2 + ridge * s^2 |x|^2 (A square, not symmetric; s = |A|_F / sqrt n).

    Shapes: A (n, n), b (n,), x (n,). Solved as one stacked least-squares problem (lstsq,
    SVD based); ``None`` for a zero or non-finite A.
    """
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    n = len(b)
    s = float(np.linalg.norm(A)) / np.sqrt(n) if np.all(np.isfinite(A)) else float('nan')
    if not (np.isfinite(s) and s > 0.0 and np.all(np.isfinite(b))):
        return None
    lam = np.sqrt(max(float(ridge), 0.0)) * s
    if lam > 0.0:
        A, b = np.vstack([A, lam * np.eye(n)]), np.concatenate([b, np.zeros(n)])
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    return x if np.all(np.isfinite(x)) else None
