"""Input checks shared by the core: finite arrays of the right shape, cheaply."""

import math

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray

__all__ = ['all_finite', 'finite_array']


def all_finite(x: FloatArray) -> bool:
    """
    Return True iff every entry of the float array x (any shape) is finite.

    The sum of finite numbers is finite unless it overflows, so one reduction settles the
    common case; only a non-finite sum needs the entry-by-entry check.
    """
    return math.isfinite(x.sum()) or bool(np.isfinite(x).all())


def finite_array(name: str, x: ArrayLike, shape: tuple[int, ...],
                 error: type[Exception] = ValueError) -> FloatArray:
    """Return x as a float array of `shape`, or raise `error` naming `name`."""
    x = np.asarray(x, dtype=float)
    if x.shape != shape:
        raise error(f'{name} must have shape {shape}, got {x.shape}')
    if not all_finite(x):
        raise error(f'{name} must be finite')
    return x
