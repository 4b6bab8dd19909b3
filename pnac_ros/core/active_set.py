"""
Exact KKT pieces of the projection QP min (y-x)^T G (y-x) s.t. A x <= b (paper eq. 5).

Used after OSQP (to check its polished point, or to finish from its active-set guess) and
on their own when y is within the solver's tolerance of the region, where the violated
rows are the active set.
"""

import math

import numpy as np
from pnac_ros.core.array_types import FloatArray
from pnac_ros.core.checks import largest, smallest

__all__ = ['equality_projection', 'kkt_holds', 'refine']


def equality_projection(A: FloatArray, b: FloatArray, y: FloatArray, G: FloatArray,
                        work: list[int]) -> tuple[FloatArray, FloatArray]:
    """
    Return the minimiser of (y-x)^T G (y-x) s.t. A_work x = b_work, and its multipliers.

    Shapes: A (m, n), b (m,), y (n,), G (n, n); x (n,) and lam (len(work),).
    Range-space form with G = L L^T: with M = L^-1 A_w^T, (M^T M) lam = A_w y - b_w and
    x = y - L^-T M lam (multipliers of the objective's half, as the KKT system
    [[G, A_w^T], [A_w, 0]] [x; lam] = [G y; b_w] gives them). Unlike a least-squares solve
    of that block system, it keeps the constraint rows exact when G is ill-conditioned
    (condition numbers up to the Fisher floor's 1e10).
    """
    Aw, bw = A[work], b[work]
    try:
        L = np.linalg.cholesky(G)
    except np.linalg.LinAlgError:
        k = len(work)
        kkt = np.block([[G, Aw.T], [Aw, np.zeros((k, k))]])
        sol = np.linalg.lstsq(kkt, np.concatenate([G @ y, bw]), rcond=None)[0]
        return sol[:len(y)], sol[len(y):]
    M = np.linalg.solve(L, Aw.T)
    S = M.T @ M
    rhs = Aw @ y - bw
    try:
        lam = np.linalg.solve(S, rhs)
    except np.linalg.LinAlgError:        # dependent active rows: any consistent multipliers
        lam = np.linalg.lstsq(S, rhs, rcond=None)[0]
    x = y - np.linalg.solve(L.T, M @ lam)
    return x, lam


def refine(A: FloatArray, b: FloatArray, y: FloatArray, G: FloatArray, x: FloatArray,
           start_tol: float = 1e-6) -> tuple[FloatArray, tuple[int, ...], bool]:
    """
    Run primal active-set iterations from the rows that are (nearly) tight or violated at x.

    Shapes: A (m, n), b (m,), y (n,), G (n, n), x (n,). Returns (x, active rows, accepted).
    Accepted means the KKT conditions hold to round-off: multipliers >= 0 and every other
    row satisfied. Otherwise x comes back unchanged.
    """
    slack = b - A @ x
    work = [int(i) for i in np.flatnonzero(slack <= start_tol * (1.0 + np.abs(b)))]
    feas_tol = 1e-10 * (1.0 + np.abs(b))
    for _ in range(2 * len(b) + 10):
        if work:
            xr, lam = equality_projection(A, b, y, G, work)
            if np.max(np.abs(A[work] @ xr - b[work]) - 1e3 * feas_tol[work]) > 0:
                return x, tuple(sorted(work)), False    # not on its own active rows
        else:
            xr, lam = y.copy(), np.zeros(0)
        lam_tol = 1e-10 * (1.0 + (np.max(np.abs(lam)) if lam.size else 0.0))
        if lam.size and np.min(lam) < -lam_tol:
            work.pop(int(np.argmin(lam)))
            continue
        viol = A @ xr - b - feas_tol
        viol[work] = -np.inf
        if np.max(viol) > 0:
            work.append(int(np.argmax(viol)))
            continue
        return xr, tuple(sorted(work)), True
    return x, tuple(sorted(work)), False


def kkt_holds(A: FloatArray, b: FloatArray, y: FloatArray, G: FloatArray, x: FloatArray,
              lam: FloatArray | None, slack: FloatArray, smin: float, bscale: float) -> bool:
    """
    Check a candidate (x, lam): stationarity, lam >= 0, feasibility, complementarity.

    Shapes: A (m, n), b (m,), y (n,), G (n, n), x (n,), lam (m,); slack = b - A x (m,) and
    smin = min(slack), which the caller has computed already. Stationarity
    G (x - y) + A^T lam = 0 is measured in the 2-norm and complementarity as
    sum |lam_i| |slack_i|: both bound the largest entry, so the check is at least as
    strict as one entry by entry, in a few vector operations.
    """
    if lam is None or lam.shape != b.shape:
        return False
    ll = float(lam @ lam)
    if not math.isfinite(ll):               # a NaN or an infinite multiplier
        return False
    grad = G @ (x - y)
    r = grad + lam @ A
    tol = 1e-8 * (2.0 + math.sqrt(float(grad @ grad)) + math.sqrt(ll))
    # Written so that a NaN anywhere (an overflow) fails the check.
    if not (math.isfinite(tol) and float(r @ r) <= tol * tol and smallest(lam) >= -tol
            and smin >= -1e-9 * bscale):
        return False
    return bool(float(np.abs(lam) @ np.abs(slack))
                <= tol * (1.0 + max(largest(slack), -smin)))
