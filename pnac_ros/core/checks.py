"""Input checks shared by the core (finite arrays of a shape) and small reductions, cheaply."""

import math

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray

__all__ = ['all_finite', 'finite_array', 'largest', 'smallest', 'SMALL']

# Up to this many entries a reduction of the entries as Python floats (x.tolist()) costs
# less than one numpy reduction (0.3-1 us against ~2 us per call on the 2-core machines).
SMALL = 64


def all_finite(x: FloatArray) -> bool:
    """
    Return True iff every entry of the float array x (any shape) is finite.

    The sum of finite numbers is finite unless it overflows, so one sum settles the common
    case (in Python for a small vector, else one numpy reduction); only a non-finite sum
    needs the entry-by-entry check.
    """
    if x.ndim == 1 and x.size <= SMALL:
        if math.isfinite(sum(x.tolist())):
            return True
    elif math.isfinite(x.sum()):
        return True
    return bool(np.isfinite(x).all())


def finite_array(name: str, x: ArrayLike, shape: tuple[int, ...],
                 error: type[Exception] = ValueError) -> FloatArray:
    """Return x as a float array of `shape`, or raise `error` naming `name`."""
    x = np.asarray(x, dtype=float)
    if x.shape != shape:
        raise error(f'{name} must have shape {shape}, got {x.shape}')
    if not all_finite(x):
        raise error(f'{name} must be finite')
    return x


def _finite_floats(x: FloatArray) -> list[float] | None:
    """Return the entries of a small non-empty 1-d x as floats if all are finite, else None."""
    if x.ndim == 1 and 0 < x.size <= SMALL:
        v: list[float] = x.tolist()
        if math.isfinite(sum(v)):   # a finite sum: no NaN, no Inf (an overflow: numpy's)
            return v
    return None


def smallest(x: FloatArray) -> float:
    """
    Return min(x) of a non-empty 1-d float array as a float, NaN if any entry is NaN.

    As float(x.min()), cheaper for a small x of finite entries (Python's min is exact
    there); otherwise numpy decides.
    """
    v = _finite_floats(x)
    return min(v) if v is not None else float(x.min())


def largest(x: FloatArray) -> float:
    """Return max(x) of a non-empty 1-d float array as a float (as smallest, for the max)."""
    v = _finite_floats(x)
    return max(v) if v is not None else float(x.max())
