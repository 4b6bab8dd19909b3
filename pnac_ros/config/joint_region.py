"""
A safe region for per-joint PD gains of a joint task, from each joint's linearised loop.

Each joint i is taken alone as the inertia M_i (the diagonal of the arm's mass matrix, over
the range it takes at the task's set-points) under u = kp (r - q) - kd qdot, gravity
compensated, sampled at the control period dt with the command held (exact zero-order
hold of the double integrator M qdd = u):

    x = (q - r, qdot),  x' = (A - B K) x,  A = [[1, dt], [0, 1]],
    B = [dt^2 / (2 M), dt / M],  K = [kp, kd].

Per joint, a box and one effort row:
- kp >= M_max w_lo^2 (a bandwidth of at least w_lo at the heaviest inertia: the joint
  follows its set-point) and kp <= kp_max, the smaller of M_min w_hi^2 (at most w_hi at
  the lightest inertia: far below the sampling rate, so the sampled model holds) and the
  largest kp whose lowest allowed kd still meets the effort row;
- kd >= 2 zeta_min sqrt(kp_max M_max) (damping ratio >= zeta_min at every kp of the box and
  every inertia) and kd <= kd_dt_max M_min / dt (the velocity loop's discrete pole
  1 - kd dt / M stays in [0, 1): no sampled oscillation);
- e_max kp + v_d kd <= effort limit, v_d = speed_fraction x the joint's velocity limit
  (the PD output stays inside the limit, unclipped, while |e| <= e_max, the largest
  set-point step, and |qdot| <= v_d).
Every corner of every box is then checked: the sampled poles lie inside |z| < 1 at M_min
and M_max (``certificate``). The joints' coupling through the off-diagonal inertia and
Coriolis terms is not part of this model; the derivation checks it by simulation
(``pnac joint-region``, sims/urdf_region.py).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:       # for the checker only: this module imports numpy alone
    from pnac_ros.core.array_types import FloatArray

__all__ = ['DESIGN', 'certificate', 'closed_loop_radius', 'design_joint_region']

DESIGN = {'omega_low': 4.0, 'omega_high': 30.0, 'zeta_min': 0.4, 'kd_dt_max': 1.0,
          'speed_fraction': 0.5, 'initial': (0.2, 0.5)}


def closed_loop_radius(kp: float, kd: float, M: float, dt: float) -> float:
    """Return the spectral radius of the sampled closed loop of one joint (module doc)."""
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[dt * dt / (2.0 * M)], [dt / M]])
    return float(np.max(np.abs(np.linalg.eigvals(A - B @ np.array([[kp, kd]])))))


def design_joint_region(joints: Sequence[str], m_min: FloatArray, m_max: FloatArray,
                        e_max: FloatArray, v_max: FloatArray, effort: FloatArray, dt: float,
                        design: Mapping[str, Any] | None = None
                        ) -> tuple[list[dict[str, Any]], dict[str, float], list[dict[str, Any]]]:
    """
    Return (constraints, initial gains, rows of figures) for the region YAML (module doc).

    Arrays are per joint (shape (len(joints),)), in the order of ``joints``; constraints are
    the safe-region file's items over the gains kp_<joint>, kd_<joint>. Initial gains lie at
    the fractions ``design['initial']`` of the way from each box's lower to its upper corner
    in kp and kd, pulled inside the effort row.
    """
    d = dict(DESIGN, **(design or {}))
    constraints: list[dict[str, Any]]
    initial: dict[str, float]
    rows: list[dict[str, Any]]
    constraints, initial, rows = [], {}, []
    v_max = d['speed_fraction'] * np.asarray(v_max, dtype=float)
    for i, j in enumerate(joints):
        # e kp + v 2 zeta sqrt(M_max kp) = effort: a quadratic in sqrt(kp)
        c = 2.0 * d['zeta_min'] * v_max[i] * np.sqrt(m_max[i])
        root = (-c + np.sqrt(c * c + 4.0 * e_max[i] * effort[i])) / (2.0 * e_max[i])
        kp_lo = m_max[i] * d['omega_low'] ** 2
        kp_hi = min(m_min[i] * d['omega_high'] ** 2, 0.95 * root * root)
        kd_lo = 2.0 * d['zeta_min'] * np.sqrt(kp_hi * m_max[i])
        kd_hi = d['kd_dt_max'] * m_min[i] / dt
        if not (kp_lo < kp_hi and kd_lo < kd_hi):
            raise ValueError(f'joint {j}: empty box (kp {kp_lo:.4g}..{kp_hi:.4g}, kd '
                             f'{kd_lo:.4g}..{kd_hi:.4g}); lower omega_low or zeta_min')
        if e_max[i] * kp_lo + v_max[i] * kd_lo >= effort[i]:
            raise ValueError(f'joint {j}: the effort row {e_max[i]:.3g} kp + {v_max[i]:.3g} kd '
                             f'<= {effort[i]:.4g} leaves nothing of the box')
        kp, kd = f'kp_{j}', f'kd_{j}'
        constraints += [
            {'bounds': kp, 'lower': _r(kp_lo), 'upper': _r(kp_hi),
             'label': f'{kp}: bandwidth {d["omega_low"]:g}..{d["omega_high"]:g} rad/s'},
            {'bounds': kd, 'lower': _r(kd_lo), 'upper': _r(kd_hi),
             'label': f'{kd}: damping >= {d["zeta_min"]:g}, kd dt / M <= {d["kd_dt_max"]:g}'},
            {'row': {kp: _r(e_max[i]), kd: _r(v_max[i])}, 'upper': _r(effort[i]),
             'label': f'{j}: peak effort <= {effort[i]:g}'}]
        f_kp, f_kd = d['initial']
        p0, d0 = kp_lo + f_kp * (kp_hi - kp_lo), kd_lo + f_kd * (kd_hi - kd_lo)
        peak = e_max[i] * p0 + v_max[i] * d0
        if peak > 0.9 * effort[i]:          # inside the effort row with a margin
            s = (0.9 * effort[i] - e_max[i] * kp_lo - v_max[i] * kd_lo) / (
                peak - e_max[i] * kp_lo - v_max[i] * kd_lo)
            p0, d0 = kp_lo + s * (p0 - kp_lo), kd_lo + s * (d0 - kd_lo)
        initial[kp], initial[kd] = _r(p0), _r(d0)
        rows.append({'joint': j, 'm_min': m_min[i], 'm_max': m_max[i],
                     'kp': (_r(kp_lo), _r(kp_hi)), 'kd': (_r(kd_lo), _r(kd_hi)),
                     'e_max': e_max[i], 'v_max': v_max[i], 'effort': effort[i]})
    return constraints, initial, rows


def certificate(rows: Sequence[Mapping[str, Any]], dt: float) -> float:
    """Return the largest sampled pole radius over every box corner at M_min and M_max."""
    worst = 0.0
    for row in rows:
        for kp in row['kp']:
            for kd in row['kd']:
                for M in (row['m_min'], row['m_max']):
                    worst = max(worst, closed_loop_radius(kp, kd, M, dt))
    return worst


def _r(x: float) -> float:
    """Round to 4 significant digits for the file (the region is what the file says)."""
    return float(f'{float(x):.4g}')
