"""
The QP solvers behind Pi_Theta^G (paper eq. 5): DAQP (dense dual active set) and OSQP (ADMM).

Each solves min_x 0.5 x^T G x - (G y)^T x subject to A x <= b, the projection QP of the
paper's section 9, and returns a SolverAnswer: the point, the multipliers (one per row,
>= 0, or None), the solver's status and its iteration count. Neither answer is trusted as
it is: the Projector checks it (KKT conditions to round-off, else active-set refinement,
then exact feasibility row by row, then the repair toward an interior point).

``solver``: ``daqp`` for small dense problems (no setup, an active-set answer exact to
round-off; solved against b backed off by ~1e-13 relative, ``back_off``, so that its
round-off lands inside the region instead of just above a row), ``osqp`` (the workspace
set up once per region and warm-started; sparse and large problems), ``auto`` = DAQP up
to AUTO_DAQP_MAX_N gains and AUTO_DAQP_MAX_ROWS rows, else OSQP; when DAQP fails on a
problem, the Projector asks OSQP (the fallback).
"""

from typing import Any, NamedTuple

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.interior import InfeasibleRegionError

__all__ = ['AUTO_DAQP_MAX_N', 'AUTO_DAQP_MAX_ROWS', 'back_off', 'BACK_OFF', 'DAQPSolver',
           'OSQPSolver', 'SOLVERS', 'SolverAnswer', 'SolverFailure', 'choose']

SOLVERS = ('auto', 'daqp', 'osqp')
AUTO_DAQP_MAX_N = 64
AUTO_DAQP_MAX_ROWS = 512
_OSQP_SOLVED = ('solved', 'solved inaccurate')
# DAQP's exit flags (https://darnstrom.github.io/daqp/parameters): 1 optimal, -1 infeasible.
_DAQP_FLAGS = {2: 'soft optimal', -1: 'infeasible', -2: 'cycling', -3: 'unbounded',
               -4: 'iteration limit', -5: 'nonconvex', -6: 'overdetermined initial active set'}


class SolverFailure(RuntimeError):
    """A solver gave no usable answer (the Projector then falls back or raises)."""


class SolverAnswer(NamedTuple):
    """One solver's answer to the projection QP: x (n,), lam (m,) or None."""

    x: FloatArray
    lam: FloatArray | None
    status: str
    iterations: int
    polished: bool          # the solver claims an exact active-set answer


def choose(solver: str, n: int, m: int) -> str:
    """Return 'daqp' or 'osqp' for a problem of n gains and m rows (`solver` in SOLVERS)."""
    if solver not in SOLVERS:
        raise ValueError(f'solver must be one of {SOLVERS}, got {solver!r}')
    if solver == 'auto':
        return 'daqp' if n <= AUTO_DAQP_MAX_N and m <= AUTO_DAQP_MAX_ROWS else 'osqp'
    return solver


# DAQP's back-off, relative. Its answers hold their rows to round-off, up to 3e-13 of
# |A_i| |x| + |b_i| on the benchmark's problems (bench/bench_projection.py, both families,
# n = 2, 12, 24), and without a back-off 30 % to 98 % of them had a row above b by that
# much (each then needed the repair). Needing a repair, of 1,800 such answers: 374 with
# 1e-16, 53 with 1e-15, 10 with 3e-14, none with 1e-13. The answer moves inward by about
# BACK_OFF S; 1e-12 moved the paper's toy fixed points by 3e-12 to 6e-12 (their tests
# hold them to 1e-12), so 1e-13: the few answers it leaves above b are repaired.
BACK_OFF = 1e-13


def back_off(A: FloatArray, b: FloatArray) -> FloatArray:
    """
    Return delta (m,) > 0: DAQP solves against b - delta so its round-off stays inside b.

    delta_i = BACK_OFF (|b_i| + |a_i|_1 S) with S = 1 + max_i |b_i| / |a_i|_2, the scale of
    the points of a region around the origin. The Projector still checks the answer's KKT
    conditions and every row against b itself, and repairs what the back-off did not
    absorb. Measured against exactly enumerated projections (test_projection, n = 2-5):
    within 3.3e-12 of them relative to 1 + max |b|, where the answers without back-off
    were within 1.2e-10 (a repair toward the interior point moves a point further).
    """
    norms = np.sqrt(np.einsum('ij,ij->i', A, A))
    rows = norms > 0.0
    scale = 1.0 + (float((np.abs(b[rows]) / norms[rows]).max()) if rows.any() else 0.0)
    delta: FloatArray = BACK_OFF * (np.abs(b) + np.abs(A).sum(axis=1) * scale)
    return delta


class DAQPSolver:
    """DAQP on the dense problem: nothing to set up, one call per projection (b backed off)."""

    name = 'daqp'

    def __init__(self, A: ArrayLike, b: ArrayLike) -> None:
        import daqp
        self._solve = daqp.solve
        self.A = np.ascontiguousarray(A, dtype=float)
        self.b = np.ascontiguousarray(b, dtype=float)
        self.b_solve = self.b - back_off(self.A, self.b)
        self.lower = np.full(len(self.b), -np.inf)

    def solve(self, y: FloatArray, G: FloatArray, tight: bool = False) -> SolverAnswer:
        """
        Return the SolverAnswer of DAQP (its tolerances are tight already).

        Shapes: y (n,), G (n, n); A (m, n) and b (m,) as given to the constructor.
        """
        x, _, flag, info = self._solve(G, -(G @ y), self.A, self.b_solve, self.lower)
        # Not even DAQP's "infeasible" (-1) is taken as proof: at a badly conditioned G it
        # can say so of a region that is not empty; OSQP then answers (or proves it). The
        # point's shape and finiteness are checked by the Projector, for every solver.
        if flag != 1:
            raise SolverFailure(f'DAQP did not solve the projection (exit flag {flag}: '
                                f'{_DAQP_FLAGS.get(flag, "unknown")})')
        return SolverAnswer(x, info['lam'], 'solved', info['iterations'], True)


class OSQPSolver:
    """OSQP with its workspace set up once (P's dense upper triangle), then warm-started."""

    name = 'osqp'
    _solver: Any            # the osqp.OSQP workspace, or None before setup

    def __init__(self, A: FloatArray, b: FloatArray, eps: float = 1e-4, max_iter: int = 20000,
                 time_limit: float | None = None) -> None:
        self.A, self.b, self.n = A, b, A.shape[1]
        self.eps = eps
        self._settings: dict[str, Any] = {'verbose': False, 'eps_abs': eps, 'eps_rel': eps,
                                          'max_iter': max_iter, 'polishing': True,
                                          'warm_starting': True}
        if time_limit is not None:
            self._settings['time_limit'] = float(time_limit)
        self._solver = None
        n = self.n
        cols = np.repeat(np.arange(n), np.arange(1, n + 1))
        rows = np.concatenate([np.arange(j + 1) for j in range(n)])
        self._rows, self._flat = rows, rows * n + cols
        self._indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])

    def _run(self, y: FloatArray, G: FloatArray, eps: float) -> Any:
        import osqp
        import scipy.sparse as sp
        Px, q = G.ravel().take(self._flat), -G @ y
        if self._solver is None:
            P = sp.csc_matrix((Px, self._rows, self._indptr), shape=(self.n, self.n))
            self._solver = osqp.OSQP()
            self._solver.setup(P, q, sp.csc_matrix(self.A), np.full(len(self.b), -np.inf),
                               self.b, **dict(self._settings, eps_abs=eps, eps_rel=eps))
        else:
            self._solver.update(Px=Px, q=q)
            self._solver.update_settings(eps_abs=eps, eps_rel=eps)
        return self._solver.solve(raise_error=False)

    def solve(self, y: FloatArray, G: FloatArray, tight: bool = False) -> SolverAnswer:
        """Return OSQP's SolverAnswer (`tight`: to 1e-10 instead of eps, warm-started)."""
        try:
            res = self._run(y, G, 1e-10 if tight else self.eps)
        except Exception as exc:    # OSQP raises its own exception types on setup errors
            self._solver = None
            raise SolverFailure(f'OSQP failed: {type(exc).__name__}: {exc}') from exc
        status = str(res.info.status)
        if status == 'primal infeasible':
            self._solver = None
            raise InfeasibleRegionError('the region A x <= b is empty (OSQP: primal infeasible)')
        if status not in _OSQP_SOLVED or res.x is None or not np.isfinite(res.x).all():
            self._solver = None     # never reuse a workspace in an unknown state
            raise SolverFailure(f'OSQP did not solve the projection (status: {status})')
        lam = None if res.y is None else np.asarray(res.y, dtype=float)
        return SolverAnswer(np.array(res.x, dtype=float), lam, status, int(res.info.iter),
                            res.info.status_polish == 1)
