"""
project(): Pi_Theta^G as one call, with the projectors of recent regions kept per thread.

A call with the same A and b arrays as an earlier one (in the same thread) reuses that
region's Projector: its checked copies of A and b, its interior point and any solver
workspace. The arrays are found by identity and accepted only if their contents still equal
the copies, so a region changed in place is treated as new. Each thread keeps its own
projectors (an OSQP workspace is not shared between threads), the 16 used most recently.
"""

import threading
from typing import Any, Literal, NamedTuple, overload

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.projection import ProjectionCertificate, Projector

__all__ = ['project', 'projector_for']

_KEEP = 16
_LOCAL = threading.local()


class _Known(NamedTuple):
    """A region's Projector and the arrays' bytes and dtype it was made from."""

    projector: Projector
    A: bytes
    b: bytes
    dtypes: tuple[np.dtype[Any], np.dtype[Any]]


def projector_for(A: ArrayLike, b: ArrayLike, solver: str = 'auto') -> Projector:
    """Return a Projector for A x <= b: a recent one if A and b are unchanged, else new."""
    if type(A) is not np.ndarray or type(b) is not np.ndarray:
        return Projector(A, b, solver=solver)
    cache: dict[tuple[int, int, str], _Known] | None = getattr(_LOCAL, 'projectors', None)
    if cache is None:
        cache = _LOCAL.projectors = {}
    key = (id(A), id(b), solver)
    known = cache.get(key)
    # Unchanged: the same dtype, shape and bytes as when the Projector was made (bytes are
    # stricter than ==, e.g. -0.0 against 0.0: such a region is only made anew).
    if (known is not None and (A.dtype, b.dtype) == known.dtypes
            and A.shape == known.projector.A.shape and b.shape == known.projector.b.shape
            and A.tobytes() == known.A and b.tobytes() == known.b):
        cache[key] = cache.pop(key)         # the most recently used comes last
        return known.projector
    projector = Projector(A.copy(), b.copy(), solver=solver)   # copies: see the docstring
    cache.pop(key, None)
    if len(cache) >= _KEEP:
        cache.pop(next(iter(cache)))
    cache[key] = _Known(projector, A.tobytes(), b.tobytes(), (A.dtype, b.dtype))
    return projector


@overload
def project(y: ArrayLike, G: ArrayLike, A: ArrayLike, b: ArrayLike, *,
            certificate: Literal[False] = False, interior: ArrayLike | None = None,
            solver: str = 'auto') -> FloatArray: ...


@overload
def project(y: ArrayLike, G: ArrayLike, A: ArrayLike, b: ArrayLike, *,
            certificate: Literal[True], interior: ArrayLike | None = None,
            solver: str = 'auto') -> tuple[FloatArray, ProjectionCertificate]: ...


@overload
def project(y: ArrayLike, G: ArrayLike, A: ArrayLike, b: ArrayLike, *, certificate: bool,
            interior: ArrayLike | None = None, solver: str = 'auto'
            ) -> FloatArray | tuple[FloatArray, ProjectionCertificate]: ...


def project(y: ArrayLike, G: ArrayLike, A: ArrayLike, b: ArrayLike, *,
            certificate: bool = False, interior: ArrayLike | None = None,
            solver: str = 'auto') -> FloatArray | tuple[FloatArray, ProjectionCertificate]:
    """
    Pi_Theta^G(y) = argmin_{A x <= b} (y - x)^T G (y - x) (paper eq. 5; QP of section 9).

    Shapes: y (n,), G (n, n), A (m, n), b (m,), interior (n,); the point x (n,).
    G = I gives the Euclidean projection; `solver` as for Projector ('auto', 'daqp',
    'osqp'). The result satisfies A @ x <= b exactly in
    floating point; y already inside is returned unchanged. With certificate=True the
    call returns (x, ProjectionCertificate). Without an interior point, the Projector of
    a region already seen (the same, unchanged arrays) is reused: see the module docstring.
    """
    if interior is not None:
        return Projector(A, b, interior, solver=solver)(y, G, certificate=certificate)
    return projector_for(A, b, solver)(y, G, certificate=certificate)
