"""
A safe region for per-joint PD gains of a joint task, from each joint's linearised loop.

Each joint i is taken alone as the inertia M_i under u = kp (r - q) - kd qdot, gravity
compensated, sampled at the control period dt with the command held (exact zero-order
hold of the double integrator M qdd = u):

    x = (q - r, qdot),  x' = (A - B K) x,  A = [[1, dt], [0, 1]],
    B = [dt^2 / (2 M), dt / M],  K = [kp, kd].

M ranges over [M_min, M_max] at the task's set-points (sims/urdf_region.py): M_max the
largest diagonal entry M_ii of the arm's mass matrix, M_min the smallest effective inertia
1 / (M^-1)_ii (what joint i accelerates against when the other joints give way, <= M_ii).
Per joint, a box and two rows:
- kp >= M_max w_lo^2 (a bandwidth of at least w_lo at the heaviest inertia: the joint
  follows its set-point) and kp <= kp_max, the smaller of M_min w_hi^2 (at most w_hi at
  the lightest inertia: far below the sampling rate, so the sampled model holds) and the
  largest kp whose lowest allowed kd still meets the effort row;
- kd >= 2 zeta_min sqrt(kp_max M_max) (damping ratio >= zeta_min at every kp of the box and
  every inertia) and kd <= kd_dt_max M_min / dt (the velocity loop's discrete pole
  1 - kd dt / M stays in [0, 1): no sampled oscillation);
- e_max kp + v_d kd <= effort limit, v_d = speed_fraction x the joint's velocity limit
  (the PD output stays inside the limit, unclipped, while |e| <= e_max, the largest
  set-point step, and |qdot| <= v_d);
- e_max kp - v_d kd <= 0: the step response's peak velocity stays below v_d. For
  M qdd + kd qdot + kp q = kp e (a step e from rest) the peak velocity is below e kp / kd at
  every damping ratio (e wn exp(-zeta phi / sqrt(1 - zeta^2)), phi = arccos(zeta), against
  e wn / (2 zeta); the first-order limit e kp / kd as zeta grows), so the row bounds it.
Every corner of every box is then checked: the sampled poles lie inside |z| < 1 at M_min
and M_max (``certificate``). The joints' coupling through the off-diagonal inertia and
Coriolis terms is not part of this model; the derivation checks it by simulation and
shrinks the region where the coupled arm fails (``pnac joint-region``,
sims/coupled_check.py): ``shrink`` s_i in (0, 1] scales joint i's box and the slack of its
rows at the initial gains by s_i, so every shrunk region lies inside the unshrunk one and
holds the same initial gains.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:       # for the checker only: this module imports numpy alone
    from pnac_ros.core.array_types import FloatArray

__all__ = ['DESIGN', 'certificate', 'closed_loop_radius', 'design_at_speed',
           'design_joint_region']

DESIGN: dict[str, Any] = {
    'omega_low': 4.0, 'omega_high': 30.0, 'zeta_min': 0.4, 'kd_dt_max': 1.0,
    'speed_fraction': 0.5, 'initial': (0.2, 0.5), 'initial_speed': 0.6}
_MARGIN = 0.9           # the initial gains use at most 90 % of the effort row


def design_at_speed(speed_fraction: float) -> dict[str, float]:
    """
    Return the design entries for step-velocity rows at v_d = speed_fraction x the limit.

    The initial gains keep at most the default design's step velocity (initial_speed x
    speed_fraction = 0.3 of the limit) and at most initial_speed of the new v_d, so a faster
    region does not start its user at faster gains.
    """
    if not 0.0 < speed_fraction <= 1.0:
        raise ValueError(f'the speed fraction must be in (0, 1], got {speed_fraction!r}')
    initial_speed, default = DESIGN['initial_speed'], DESIGN['speed_fraction']
    return {'speed_fraction': float(speed_fraction),
            'initial_speed': min(initial_speed, initial_speed * default / speed_fraction)}


def closed_loop_radius(kp: float, kd: float, M: float, dt: float) -> float:
    """Return the spectral radius of the sampled closed loop of one joint (module doc)."""
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[dt * dt / (2.0 * M)], [dt / M]])
    return float(np.max(np.abs(np.linalg.eigvals(A - B @ np.array([[kp, kd]])))))


def _initial(j: str, box: tuple[float, float, float, float], e: float, v: float,
             effort: float, fractions: tuple[float, float],
             speed: float) -> tuple[float, float]:
    """Return (kp0, kd0) at the box fractions, inside both rows with their margins."""
    kp_lo, kp_hi, kd_lo, kd_hi = box
    p0, d0 = kp_lo + fractions[0] * (kp_hi - kp_lo), kd_lo + fractions[1] * (kd_hi - kd_lo)
    # both rows grow with kp: lower kp first (to kp_lo at most), then move kd
    p0 = max(kp_lo, min(p0, (_MARGIN * effort - v * d0) / e, speed * v * d0 / e))
    d_low = max(kd_lo, e * p0 / (speed * v))
    d_high = min(kd_hi, (_MARGIN * effort - e * p0) / v)
    if d_low > d_high:
        raise ValueError(f'joint {j}: no initial gains inside the effort row and the velocity '
                         f'row with their margins (kp {p0:.4g}, kd '
                         f'{d_low:.4g}..{d_high:.4g}); lower omega_low or the set-point steps')
    return p0, min(max(d0, d_low), d_high)


def design_joint_region(joints: Sequence[str], m_min: FloatArray, m_max: FloatArray,
                        e_max: FloatArray, v_max: FloatArray, effort: FloatArray, dt: float,
                        design: Mapping[str, Any] | None = None,
                        shrink: FloatArray | None = None
                        ) -> tuple[list[dict[str, Any]], dict[str, float], list[dict[str, Any]]]:
    """
    Return (constraints, initial gains, rows of figures) for the region YAML (module doc).

    Arrays are per joint (shape (len(joints),)), in the order of ``joints``; constraints are
    the safe-region file's items over the gains kp_<joint>, kd_<joint>. Initial gains lie at
    the fractions ``design['initial']`` of the way from each box's lower to its upper corner
    in kp and kd, pulled inside the effort row with a 10 % margin and to a step velocity of
    ``design['initial_speed']`` x v_d (a sluggish start); ``shrink`` (n,) scales each
    joint's box and row slack towards them (1: the design itself).
    """
    d = dict(DESIGN, **(design or {}))
    s = np.ones(len(joints)) if shrink is None else np.asarray(shrink, dtype=float)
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
        p0, d0 = _initial(j, (kp_lo, kp_hi, kd_lo, kd_hi), e_max[i], v_max[i], effort[i],
                          d['initial'], d['initial_speed'])
        p0, d0 = _r(p0), _r(d0)
        si = float(s[i])
        kp_lo, kp_hi = p0 - si * (p0 - kp_lo), p0 + si * (kp_hi - p0)
        kd_lo, kd_hi = d0 - si * (d0 - kd_lo), d0 + si * (kd_hi - d0)
        at0 = e_max[i] * p0 + v_max[i] * d0
        effort_rhs = at0 + si * (effort[i] - at0)
        vel0 = e_max[i] * p0 - v_max[i] * d0
        velocity_rhs = vel0 - si * vel0            # vel0 < 0: the slack is -vel0
        kp, kd = f'kp_{j}', f'kd_{j}'
        shrunk = '' if si == 1.0 else f' (shrunk x {si:.3g})'
        constraints += [
            {'bounds': kp, 'lower': _r(kp_lo), 'upper': _r(kp_hi),
             'label': f'{kp}: bandwidth {d["omega_low"]:g}..{d["omega_high"]:g} rad/s{shrunk}'},
            {'bounds': kd, 'lower': _r(kd_lo), 'upper': _r(kd_hi),
             'label': f'{kd}: damping >= {d["zeta_min"]:g}, kd dt / M <= {d["kd_dt_max"]:g}'
                      f'{shrunk}'},
            {'row': {kp: _r(e_max[i]), kd: _r(v_max[i])}, 'upper': _r(effort_rhs),
             'label': f'{j}: peak effort <= {effort_rhs:.4g}{shrunk}'},
            {'row': {kp: _r(e_max[i]), kd: -_r(v_max[i])}, 'upper': _r(velocity_rhs),
             'label': f'{j}: step velocity e_max kp / kd <= {v_max[i]:.4g} rad/s{shrunk}'}]
        initial[kp], initial[kd] = p0, d0
        rows.append({'joint': j, 'm_min': m_min[i], 'm_max': m_max[i],
                     'kp': (_r(kp_lo), _r(kp_hi)), 'kd': (_r(kd_lo), _r(kd_hi)),
                     'e_max': e_max[i], 'v_max': v_max[i], 'effort': effort[i],
                     'effort_rhs': _r(effort_rhs), 'velocity_rhs': _r(velocity_rhs),
                     'shrink': si})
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
