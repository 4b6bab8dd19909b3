"""
Uniform points of a bounded polytope {theta : A theta <= b} by hit-and-run.

Hit-and-run (Smith, Operations Research 1984; mixing: Lovasz, Math. Programming 1999): from a
point x of the region pick a direction d uniformly on the unit sphere; the line x + t d
meets the region in the chord t_lo <= t <= t_hi, whose ends come exactly from the rows of A,

    t_hi = min_{i : a_i^T d > 0} (b_i - a_i^T x) / a_i^T d,
    t_lo = max_{i : a_i^T d < 0} (b_i - a_i^T x) / a_i^T d;

the next point is x + t d with t uniform on [t_lo, t_hi]. The chain's stationary
distribution is the uniform distribution on the region. The chain starts at a strictly
interior point (given, or the Chebyshev centre), discards ``burn_in`` moves and then keeps
every ``thin``-th point (defaults: burn_in = 10 n^2 + 100 and thin = n moves, n the
dimension; hit-and-run mixes in O(n^2 (R / r)^2) moves for a region between balls of radii
r and R, so a long thin region needs more of both). A chord that does not end (no row with
a_i^T d > 0, or none with a_i^T d < 0) is an unbounded region: an error, never a point.
Every returned point is checked to satisfy A x <= b in floating point (a move whose
rounding crosses a row is drawn again on the same chord).
"""

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.interior import chebyshev_centre, unbounded_direction

__all__ = ['UnboundedRegionError', 'chord', 'default_burn_in', 'default_thin', 'hit_and_run']

REDRAWS = 100           # draws of t on one chord before a rounding failure is an error


class UnboundedRegionError(ValueError):
    """The region A x <= b is unbounded: hit-and-run's chord has no end."""


def default_burn_in(n: int) -> int:
    """Return the moves discarded before the first point: 10 n^2 + 100."""
    return 10 * n * n + 100


def default_thin(n: int) -> int:
    """Return the moves between two returned points: n."""
    return max(1, n)


def chord(A: FloatArray, b: FloatArray, x: FloatArray,
          d: FloatArray) -> tuple[float, float]:
    """
    Return (t_lo, t_hi): the chord {x + t d} of A x <= b through x (module docstring).

    Shapes: A (m, n), b (m,), x (n,), d (n,). Rows with a_i^T d == 0 do not bound t.
    Raises UnboundedRegionError when either end is missing.
    """
    ad = A @ d
    slack = np.maximum(b - A @ x, 0.0)      # >= 0 for a point of the region
    up, down = ad > 0.0, ad < 0.0
    if not (np.any(up) and np.any(down)):
        raise UnboundedRegionError(
            f'the region A x <= b is unbounded along the direction {d.tolist()} (no row '
            f'bounds the line through {x.tolist()} on the {"+" if not np.any(up) else "-"} '
            'side): hit-and-run needs a bounded region')
    return float(np.max(slack[down] / ad[down])), float(np.min(slack[up] / ad[up]))


def _checked(A: ArrayLike, b: ArrayLike) -> tuple[FloatArray, FloatArray]:
    A_, b_ = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    if A_.ndim != 2 or b_.shape != (A_.shape[0],) or A_.shape[0] == 0:
        raise ValueError(f'need A (m, n) with m >= 1 and b (m,), got shapes {A_.shape} '
                         f'and {b_.shape}')
    if not (np.all(np.isfinite(A_)) and np.all(np.isfinite(b_))):
        raise ValueError('A and b must be finite')
    return A_, b_


def hit_and_run(A: ArrayLike, b: ArrayLike, points: int, rng: np.random.Generator, *,
                start: ArrayLike | None = None, burn_in: int | None = None,
                thin: int | None = None) -> FloatArray:
    """
    Return `points` points of A x <= b, approximately uniform (module docstring), (points, n).

    ``start`` must be strictly inside (A start < b); default the Chebyshev centre
    (pnac_ros.core.interior). Raises UnboundedRegionError for an unbounded region (checked
    up front by LP, and again on every chord), InfeasibleRegionError (from the centre) for
    an empty or flat one, ValueError for a start not strictly inside.
    """
    A_, b_ = _checked(A, b)
    n = A_.shape[1]
    burn = default_burn_in(n) if burn_in is None else int(burn_in)
    step = default_thin(n) if thin is None else int(thin)
    if points < 0 or burn < 0 or step < 1:
        raise ValueError(f'need points >= 0, burn_in >= 0 and thin >= 1, got {points}, '
                         f'{burn}, {step}')
    ray = unbounded_direction(A_)
    if ray is not None:
        raise UnboundedRegionError(f'the region A x <= b is unbounded: A d <= 0 for d = '
                                   f'{ray.tolist()}; hit-and-run needs a bounded region')
    x = chebyshev_centre(A_, b_) if start is None else np.array(start, dtype=float)
    if x.shape != (n,) or not np.all(A_ @ x < b_):
        raise ValueError(f'the start must be a point of shape ({n},) strictly inside A x < b')
    out = np.empty((points, n))
    for k in range(burn + points * step):
        x = _move(A_, b_, x, rng)
        kept, rest = divmod(k - burn + 1, step)
        if k >= burn and rest == 0:
            out[kept - 1] = x
    return out


def _move(A: FloatArray, b: FloatArray, x: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Return the next point of the chain from x: a uniform point of a random chord."""
    d = rng.standard_normal(x.size)
    d /= np.linalg.norm(d)
    lo, hi = chord(A, b, x, d)
    for _ in range(REDRAWS):
        y: FloatArray = x + rng.uniform(lo, hi) * d
        if np.all(A @ y <= b):
            return y
    raise RuntimeError(f'hit-and-run: {REDRAWS} points of the chord [{lo}, {hi}] through '
                       f'{x.tolist()} all fell outside A x <= b in floating point')
