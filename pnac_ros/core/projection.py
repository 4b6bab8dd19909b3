"""
The G-norm projection Pi_Theta^G onto a polytope {A x <= b} (paper eq. 5 and section 9).

Pi(y) = argmin_{A x <= b} (y - x)^T G (y - x), a quadratic program with P = G, q = -G y,
solved with DAQP or OSQP (pnac_ros.core.qp_solvers). Every answer is checked: accepted as
exact only if it meets the KKT conditions to round-off (DAQP's active-set answer, OSQP's
polished one), else finished by a few active-set iterations here, and finally checked row by
row in floating point; if any row is still violated the point is moved along the segment
toward a strictly interior point until every row holds. The returned point therefore
satisfies A @ x <= b exactly, every time, or the call raises ProjectionError.
"""

from dataclasses import dataclass
import math
from typing import cast, Literal, overload

import numpy as np
from pnac_ros.core.active_set import kkt_holds, refine
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.interior import chebyshev_centre, InfeasibleRegionError
from pnac_ros.core.qp_solvers import (choose, DAQPSolver, OSQPSolver, SolverAnswer,
                                      SolverFailure)
from scipy.linalg.lapack import dpotrf as _potrf

__all__ = ['project', 'Projector', 'ProjectionCertificate', 'ProjectionError',
           'InfeasibleRegionError', 'check_metric']


class ProjectionError(ValueError):
    """The projection could not return a verified point (bad input or solver failure)."""


@dataclass(frozen=True)
class ProjectionCertificate:
    """What happened in one projection: a record for logs, diagnostics and audits."""

    status: str                    # 'inside' (y returned), 'active-set' (y within the
    #                                solver's tolerance: no solver call) or the solver's
    iterations: int                # solver iterations (0 when y was inside)
    refined: bool                  # an exact KKT solve on the active set was accepted
    violation_before_repair: float  # max(A x - b, 0) of the solver's point (after refinement)
    repaired: bool                 # the point was moved toward the interior point
    repair_t: float                # fraction of the way kept from the interior point (1 = none)
    repair_distance: float         # how far the repair moved the point (round-off: ~1e-16)
    min_margin: float              # min(b - A x) of the returned point; >= 0 always
    active_rows: tuple[int, ...]   # rows with zero slack in the returned point's refinement
    solver: str = ''               # the solver that answered ('daqp', 'osqp'; '' if none)


def _finite(name: str, value: ArrayLike) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    # A sum is finite iff every entry is (bar overflow, which the exact check then settles).
    if not math.isfinite(arr.sum()) and not np.isfinite(arr).all():
        raise ProjectionError(f'{name} contains NaN or Inf')
    return arr


def check_metric(G: ArrayLike, n: int) -> FloatArray:
    """
    Return G as a symmetric positive definite (n, n) array or raise ProjectionError.

    A G that differs from its transpose by more than 1e-8 relative is rejected (the
    projection is defined for a metric only); a tiny asymmetry from round-off is removed.
    """
    G = _finite('G', G)
    if G.shape != (n, n):
        raise ProjectionError(f'G has shape {G.shape}, expected ({n}, {n})')
    if not (G == G.T).all():
        if abs(G - G.T).max() > 1e-8 * abs(G).max():
            raise ProjectionError('G is not symmetric')
        G = 0.5 * (G + G.T)
    if _potrf(G, 0, 0)[1] != 0:         # Cholesky (LAPACK, no copy of the result kept)
        raise ProjectionError('G is not positive definite')
    return G


class Projector:
    """
    Pi_Theta^G for one fixed polytope A x <= b, its solver chosen once (qp_solvers).

    ``solver``: 'auto' (DAQP for small dense problems, else OSQP), 'daqp' or 'osqp'. Only
    the objective (P = G, q = -G y) changes from call to call: DAQP needs no setup, OSQP's
    workspace is set up on first use and then updated and warm-started. Whatever answers is
    checked: a claimed-exact answer (DAQP's, OSQP's polished one) is accepted only if it
    meets the KKT conditions to round-off, otherwise active-set iterations here finish the
    job (and, failing those, OSQP to a tight tolerance). When DAQP fails on a problem OSQP
    answers it (counted in ``fallbacks``; the certificate says which solver answered). The
    strictly interior point used for repairs (the Chebyshev centre unless one is given) is
    computed on first need and remembered per region.

    Shapes: A (m, n), b (m,), interior (n,); y and the returned point (n,), G (n, n).
    """

    _solvers: dict[str, DAQPSolver | OSQPSolver]
    fallbacks: int

    def __init__(self, A: ArrayLike, b: ArrayLike, interior: ArrayLike | None = None, *,
                 solver: str = 'auto', eps: float = 1e-4, max_iter: int = 20000,
                 time_limit: float | None = None) -> None:
        self.A = _finite('A', A)
        self.b = _finite('b', b)
        if self.A.ndim != 2 or self.b.shape != (self.A.shape[0],):
            raise ProjectionError(
                f'A {self.A.shape} and b {self.b.shape} do not form a system A x <= b')
        self.n = self.A.shape[1]
        try:
            self.solver = choose(solver, self.n, len(self.b))
        except ValueError as exc:
            raise ProjectionError(str(exc)) from None
        self._interior: FloatArray | None = None
        if interior is not None:
            self._interior = _finite('interior', interior).reshape(self.n)
            if not np.all(self.A @ self._interior < self.b):
                raise ProjectionError('the interior point is not strictly inside A x <= b')
        self._eps, self._osqp_args = eps, (eps, max_iter, time_limit)
        self._solvers, self.fallbacks = {}, 0
        self._room_cache: FloatArray | None = None
        self._At = np.ascontiguousarray(self.A.T)
        self._bscale = 1.0 + float(abs(self.b).max())

    @property
    def interior(self) -> FloatArray:
        """Return a point with A c < b in every row (Chebyshev centre unless given)."""
        if self._interior is None:
            self._interior = _cached_centre(self.A, self.b)
        return self._interior

    def _room(self) -> FloatArray:
        if self._room_cache is None:
            self._room_cache = self.b - self.A @ self.interior
        return self._room_cache

    def _backend(self, name: str) -> DAQPSolver | OSQPSolver:
        solver = self._solvers.get(name)
        if solver is None:
            solver = self._solvers[name] = (DAQPSolver(self.A, self.b) if name == 'daqp' else
                                            OSQPSolver(self.A, self.b, *self._osqp_args))
        return solver

    def _answer(self, y: FloatArray, G: FloatArray, name: str,
                tight: bool = False) -> tuple[SolverAnswer, str]:
        """Return (SolverAnswer, the solver that answered): `name`, or OSQP if it fails."""
        failures = []
        for solver in ((name, 'osqp') if name != 'osqp' else (name,)):
            try:
                ans = self._backend(solver).solve(y, G, tight)
                if ans.x.shape != (self.n,) or not np.isfinite(ans.x).all():
                    raise SolverFailure(f'{solver} answered a non-finite point')
                return ans, solver
            except SolverFailure as exc:
                failures.append(str(exc))
                self.fallbacks += solver != 'osqp'
        raise ProjectionError('; '.join(failures))

    def _repair(self, x: FloatArray) -> tuple[FloatArray, float]:
        """Move x toward the interior point until A x <= b holds exactly in floating point."""
        c = self.interior
        d = x - c
        Ad = self.A @ d
        room = self._room()               # b - A c > 0 in every row
        with np.errstate(divide='ignore', invalid='ignore'):
            limits = np.where(Ad > 0, room / Ad, np.inf)
        t = min(1.0, float(np.min(limits)))
        for i in range(40):
            cand = c + t * d
            if np.all(self.A @ cand <= self.b):
                return cand, t
            t *= max(0.0, 1.0 - 1e-15 * 4.0 ** i)
        return c.copy(), 0.0

    def _accurate(self, y: FloatArray, G: FloatArray,
                  ans: SolverAnswer) -> tuple[FloatArray, tuple[int, ...], bool]:
        """Return (x, active rows, exact): the answer if its KKT check holds, else refine."""
        if ans.polished and kkt_holds(self.A, self._At, self.b, y, G, ans.x, ans.lam,
                                      self._bscale):
            lam = cast(FloatArray, ans.lam)         # kkt_holds is False for lam None
            return ans.x, tuple((lam > 0).nonzero()[0].tolist()), True
        return refine(self.A, self.b, y, G, ans.x)

    @overload
    def __call__(self, y: ArrayLike, G: ArrayLike,
                 certificate: Literal[False] = False) -> FloatArray: ...

    @overload
    def __call__(self, y: ArrayLike, G: ArrayLike,
                 certificate: Literal[True]) -> tuple[FloatArray, ProjectionCertificate]: ...

    @overload
    def __call__(self, y: ArrayLike, G: ArrayLike, certificate: bool
                 ) -> FloatArray | tuple[FloatArray, ProjectionCertificate]: ...

    def __call__(self, y: ArrayLike, G: ArrayLike, certificate: bool = False
                 ) -> FloatArray | tuple[FloatArray, ProjectionCertificate]:
        """Return Pi(y) (and its ProjectionCertificate when certificate is True)."""
        y = _finite('y', y).reshape(-1)
        if y.shape != (self.n,):
            raise ProjectionError(f'y has length {y.size}, expected {self.n}')
        G = check_metric(G, self.n)
        slack = self.b - self.A @ y
        smin = float(slack.min())
        if smin >= 0.0:
            x = y.copy()
            if not certificate:
                return x
            return x, ProjectionCertificate('inside', 0, False, 0.0, False, 1.0, 0.0, smin,
                                            (), '')
        active: tuple[int, ...]
        x, active, refined, status, iterations, used = y, (), False, 'active-set', 0, ''
        if -smin <= 10.0 * self._eps * self._bscale:
            # y within the solver's tolerance of the region: the rows it violates are the
            # active set, and the exact KKT solve needs no solver call.
            x, active, refined = refine(self.A, self.b, y, G, y)
        if not refined:
            ans, used = self._answer(y, G, self.solver)
            x, active, refined = self._accurate(y, G, ans)
            status, iterations = ans.status, ans.iterations
        if not refined:         # rare: OSQP to a tight tolerance (warm-started if set up)
            ans, used = self._answer(y, G, 'osqp', tight=True)
            x, active, refined = self._accurate(y, G, ans)
            status, iterations = ans.status, iterations + ans.iterations
        slack = self.b - self.A @ x
        smin = float(slack.min())
        violation, t, moved = max(-smin, 0.0), 1.0, 0.0
        if violation > 0.0:
            x0 = x
            x, t = self._repair(x)
            moved = float(np.linalg.norm(x - x0))
            smin = float((self.b - self.A @ x).min())
        if not smin >= 0.0:
            raise ProjectionError('no verified point could be produced')
        if not certificate:
            return x
        return x, ProjectionCertificate(status, iterations, refined, violation,
                                        violation > 0.0, float(t), moved, smin, active, used)


_CENTRES: dict[tuple[tuple[int, ...], bytes, bytes], FloatArray] = {}


def _cached_centre(A: FloatArray, b: FloatArray) -> FloatArray:
    """Return the Chebyshev centre of A x <= b, remembered for the last few regions."""
    A = np.ascontiguousarray(A, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    key = (A.shape, A.tobytes(), b.tobytes())
    if key not in _CENTRES:
        if len(_CENTRES) >= 16:
            _CENTRES.pop(next(iter(_CENTRES)))
        _CENTRES[key] = chebyshev_centre(A, b)
    return _CENTRES[key]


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
    call returns (x, ProjectionCertificate). For repeated projections onto one region use
    Projector, which keeps the solver set up.
    """
    return Projector(A, b, interior, solver=solver)(y, G, certificate=certificate)
