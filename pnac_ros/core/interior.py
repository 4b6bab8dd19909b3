"""Interior and boundedness facts about a polytope {x : A x <= b}, from small LPs (HiGHS)."""

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from scipy.optimize import linprog

__all__ = ['chebyshev_centre', 'unbounded_direction', 'InfeasibleRegionError']


class InfeasibleRegionError(ValueError):
    """The polytope A x <= b is empty or has no interior."""


def chebyshev_centre(A: ArrayLike, b: ArrayLike, *,
                     radius_cap: float | None = None) -> FloatArray:
    """
    Return the centre c of the largest ball in A x <= b: max r, a_i^T c + r |a_i| <= b_i.

    Shapes: A (m, n), b (m,), c (n,). The returned point is verified strictly interior
    (A c < b in floating point). For an unbounded region the radius is capped at 1 and the
    centre kept in a large box, which keeps the LP bounded and still gives a strictly
    interior point. Raises InfeasibleRegionError when the region is empty or flat (no
    interior).
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    m, n = A.shape
    norms = np.linalg.norm(A, axis=1)
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    A_ub = np.hstack([A, norms[:, None]])
    scale = np.min(norms[norms > 0]) if np.any(norms > 0) else 1.0
    box = None if radius_cap is None else 1e3 * (1.0 + np.max(np.abs(b)) / scale)
    bounds = [(None if box is None else -box, box)] * n + [(0.0, radius_cap)]
    res = linprog(cost, A_ub=A_ub, b_ub=b, bounds=bounds, method='highs')
    if res.status == 3 and radius_cap is None:
        return chebyshev_centre(A, b, radius_cap=1.0)
    if res.status == 2:
        raise InfeasibleRegionError('the region A x <= b is empty (no point satisfies it)')
    if res.status != 0:
        raise InfeasibleRegionError(f'the Chebyshev-centre LP failed: {res.message}')
    c: FloatArray
    c, r = res.x[:n], res.x[n]
    if not r > 1e-12 * (1.0 + np.max(np.abs(b))):
        raise InfeasibleRegionError('the region A x <= b has no interior (largest ball radius '
                                    f'{r:.3g})')
    if not np.all(A @ c < b):
        raise InfeasibleRegionError('the Chebyshev centre is not strictly inside in floating '
                                    'point; the region is too thin')
    return c


def unbounded_direction(A: ArrayLike) -> FloatArray | None:
    """
    Return a unit direction d with A d <= 0 (the region is unbounded), or None if bounded.

    Shapes: A (m, n), d (n,). The region {A x <= b}, when non-empty, is bounded iff the
    recession cone {d : A d <= 0} is {0}; each coordinate of that cone is maximised and
    minimised within the unit box.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    for i in range(n):
        for sign in (1.0, -1.0):
            cost = np.zeros(n)
            cost[i] = -sign
            res = linprog(cost, A_ub=A, b_ub=np.zeros(len(A)), bounds=[(-1, 1)] * n,
                          method='highs')
            if res.status == 0 and -res.fun > 1e-9:
                d: FloatArray = res.x
                return d / np.linalg.norm(d)
    return None
