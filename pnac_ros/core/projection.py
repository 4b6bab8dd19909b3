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
from typing import Literal, overload

import numpy as np
from pnac_ros.core.active_set import kkt_holds, refine
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.checks import smallest
from pnac_ros.core.interior import chebyshev_centre, InfeasibleRegionError
from pnac_ros.core.qp_solvers import (choose, DAQPSolver, OSQPSolver, SolverAnswer,
                                      SolverFailure)
from scipy.linalg.lapack import dpotrf as _potrf

__all__ = ['Projector', 'ProjectionCertificate', 'ProjectionError', 'InfeasibleRegionError',
           'check_metric']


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
    G = np.asarray(G, dtype=float)
    if G.shape == (n, n) and math.isfinite(np.vdot(G, G)):
        # The common case in a few operations: sum(G * G) is finite iff every entry is
        # (bar an overflow, left to the checks below), and G - G^T is zero iff G is
        # exactly symmetric.
        d = G - G.T
        if np.vdot(d, d) == 0.0 and _potrf(G, 0, 0)[1] == 0:
            return G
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

    def _answer(self, y: FloatArray, G: FloatArray, name: str, tight: bool = False
                ) -> tuple[SolverAnswer, str, FloatArray, float]:
        """
        Return (answer, the solver that answered, b - A x, its min): `name`, or OSQP.

        Every row of A x sums over every entry of x, so the slack is finite in every row iff
        x is (an overflow is refused too): one reduction checks the point.
        """
        failures = []
        for solver in ((name, 'osqp') if name != 'osqp' else (name,)):
            try:
                ans = self._backend(solver).solve(y, G, tight)
                if ans.x.shape != (self.n,):
                    raise SolverFailure(f'{solver} answered a point of shape {ans.x.shape}')
                slack = self.b - self.A @ ans.x
                smin = smallest(slack)
                if not math.isfinite(smin):
                    raise SolverFailure(f'{solver} answered a non-finite point')
                return ans, solver, slack, smin
            except SolverFailure as exc:
                failures.append(str(exc))
                self.fallbacks += solver != 'osqp'
        raise ProjectionError('; '.join(failures))

    def _repair(self, x: FloatArray, slack: FloatArray) -> tuple[FloatArray, float, float]:
        """
        Move x toward the interior point c until A x <= b holds exactly in floating point.

        With room = b - A c > 0 and slack = b - A x, A (x - c) = room - slack: row i of
        c + t (x - c) holds for t <= room_i / (room_i - slack_i) where slack_i < 0 (a row x
        satisfies holds on the whole segment). The candidate is then checked row by row and
        t shrunk until every row holds. Returns (point, t, min(b - A point) >= 0).
        """
        c = self.interior
        d = x - c
        room = self._room()               # b - A c > 0 in every row
        t = min(1.0, float((room / (room - np.minimum(slack, 0.0))).min()))
        for i in range(40):
            cand = c + t * d
            smin = smallest(self.b - self.A @ cand)
            if smin >= 0.0:
                return cand, t, smin
            t *= max(0.0, 1.0 - 1e-15 * 4.0 ** i)
        return c.copy(), 0.0, float(room.min())

    def _accurate(self, y: FloatArray, G: FloatArray, ans: SolverAnswer, slack: FloatArray,
                  smin: float) -> tuple[FloatArray, FloatArray | None, tuple[int, ...], bool]:
        """
        Return (x, multipliers, active rows, exact): the answer if it meets KKT, else refine.

        The multipliers are the solver's checked ones (None after refine, which returns the
        active rows instead; the certificate derives them from the multipliers otherwise).
        """
        if ans.polished and kkt_holds(self.A, self.b, y, G, ans.x, ans.lam, slack, smin,
                                      self._bscale):
            return ans.x, ans.lam, (), True
        x, active, refined = refine(self.A, self.b, y, G, ans.x)
        return x, None, active, refined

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
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n,):
            y = y.reshape(-1)
            if y.shape != (self.n,):
                raise ProjectionError(f'y has length {y.size}, expected {self.n}')
        if not math.isfinite(y @ y):    # NaN or Inf in y (or an overflow: the full check)
            y = _finite('y', y)
        G = check_metric(G, self.n)
        slack = self.b - self.A @ y
        smin = smallest(slack)
        if smin >= 0.0:
            x = y.copy()
            if not certificate:
                return x
            return x, ProjectionCertificate('inside', 0, False, 0.0, False, 1.0, 0.0, smin,
                                            (), '')
        active: tuple[int, ...]
        lam: FloatArray | None
        x, lam, active, refined = y, None, (), False
        status, iterations, used = 'active-set', 0, ''
        if -smin <= 10.0 * self._eps * self._bscale:
            # y within the solver's tolerance of the region: the rows it violates are the
            # active set, and the exact KKT solve needs no solver call.
            x, active, refined = refine(self.A, self.b, y, G, y)
        if not refined:
            ans, used, slack, smin = self._answer(y, G, self.solver)
            x, lam, active, refined = self._accurate(y, G, ans, slack, smin)
            status, iterations = ans.status, ans.iterations
        if not refined:         # rare: OSQP to a tight tolerance (warm-started if set up)
            ans, used, slack, smin = self._answer(y, G, 'osqp', tight=True)
            x, lam, active, refined = self._accurate(y, G, ans, slack, smin)
            status, iterations = ans.status, iterations + ans.iterations
        if lam is None:         # not the solver's point as it was checked: its own slack
            slack = self.b - self.A @ x
            smin = smallest(slack)
        violation, t, moved = max(-smin, 0.0), 1.0, 0.0
        if violation > 0.0:
            x0 = x
            x, t, smin = self._repair(x, slack)
            dx = x - x0
            moved = math.sqrt(float(dx @ dx))
        if not smin >= 0.0:
            raise ProjectionError('no verified point could be produced')
        if not certificate:
            return x
        if lam is not None:
            active = tuple((lam > 0).nonzero()[0].tolist())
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
