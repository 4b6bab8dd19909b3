"""
The score of a Gaussian action clipped to its limits (Clipped Action Policy Gradient).

Fujita and Maeda (2018), "Clipped Action Policy Gradient", ICML, eqs. 5-7: when the plant
(or the controller) clips a ~ N(mu, s^2) to [l, h], an action observed at a limit stands for
the whole tail beyond it, so its likelihood is the tail's probability, not the density:
    log pi(a) = log Q((h - mu) / s)          for a >= h,
              = log Phi((l - mu) / s)        for a <= l,
              = log N(a; mu, s^2)            otherwise,
and d/dmu log pi(a) = M((h - mu) / s) / s, -M((mu - l) / s) / s, (a - mu) / s^2 with
M(z) = phi(z) / Q(z) the inverse Mills ratio.  The resulting policy gradient is unbiased and
has no more variance than the one of the unclipped draw (their theorem 1), and it needs only
the clipped action: what a clamping controller publishes and a plant reports.
"""

import math

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from scipy.special import log_ndtr

__all__ = ['log_tail', 'mills', 'tail_dlogpi']

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def log_tail(z: ArrayLike) -> FloatArray:
    """Return log Q(z) = log(1 - Phi(z)), accurate far into the tail (scipy's log_ndtr)."""
    out: FloatArray = log_ndtr(-np.asarray(z, dtype=float))
    return out


def mills(z: ArrayLike) -> FloatArray:
    """Return the inverse Mills ratio M(z) = phi(z) / (1 - Phi(z)), entry by entry."""
    z = np.asarray(z, dtype=float)
    out: FloatArray = np.exp(-0.5 * z * z - _HALF_LOG_2PI - log_tail(z))
    return out


def tail_dlogpi(u: FloatArray, a: FloatArray, mu: FloatArray, sigma: FloatArray,
                low: FloatArray, high: FloatArray) -> FloatArray:
    """
    Return d log pi / d mu for clipped actions a (any shape broadcasting with the limits).

    ``u`` is the unclipped (a - mu) / sigma^2; the entries with a >= high or a <= low are
    replaced by their tail's derivative (Fujita and Maeda 2018, eq. 7), in a new array;
    with no action at a limit, ``u`` itself is returned.
    """
    hi, lo = a >= high, a <= low
    if not (hi.any() or lo.any()):
        return u
    out = np.array(u, dtype=float)
    if hi.any():
        s = np.broadcast_to(sigma, a.shape)[hi]
        out[hi] = mills((np.broadcast_to(high, a.shape)[hi] - mu[hi]) / s) / s
    if lo.any():
        s = np.broadcast_to(sigma, a.shape)[lo]
        out[lo] = -mills((mu[lo] - np.broadcast_to(low, a.shape)[lo]) / s) / s
    return out
