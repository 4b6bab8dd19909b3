"""
Exploration sigma of a joint task from its joints' model: ``exploration_sigma: auto``.

``pnac joint-region`` writes each joint's model into the region file (top-level ``model``,
beside ``safe_region``): the inertia range M_min..M_max, the largest set-point step e_max
and the URDF velocity limit::

    model:
      joints:
        joint_1: {m_min: 1.35, m_max: 1.39, e_max: 0.54, velocity_limit: 5.0}

With those and the region's initial gains (kp0, kd0), each joint i is the sampled loop of
pnac_ros.config.joint_region at its lightest inertia M = M_min (the joint that moves most
for a given effort) with the policy's Gaussian noise w_k ~ N(0, sigma^2) added to the
effort and held for one period dt (the policy a = K e + sigma eps, Thomas et al. 2013,
sec. 6, i.i.d. per step):

    x_{k+1} = (A - B K) x_k + B w_k,  x = (q - r, qdot),  K = (kp0, kd0).

- The PD effort at the initial gains for the largest step: u_step = kp0 e_max (the effort
  of the step's first sample, from rest).
- The tracking velocity: v_track = max_k |qdot_k| of the noise-free loop's response to the
  step e_max from rest.
- The noise-driven velocity: its stationary standard deviation s_v(sigma) = sigma sqrt(P_vv),
  P = (A - B K) P (A - B K)^T + B B^T the discrete Lyapunov equation (unit noise).

The auto sigma is the smaller of the two bounds

    sigma = min(EFFORT_FRACTION u_step, MOTION_FRACTION v_track / sqrt(P_vv)),

so the noise effort is at most EFFORT_FRACTION of the PD effort of the largest step and
the motion it drives at most MOTION_FRACTION of the tracking motion. A sigma given by
hand dominates a joint when sigma > u_step (the noise effort above the PD effort of the
largest step) or s_v(sigma) > DOMINANT_MOTION v_track: each such joint gets a warning with
the numbers (``sigma_report``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, TYPE_CHECKING
import warnings

import numpy as np
from pnac_ros.config.regions import ConfigError, load_yaml

if TYPE_CHECKING:
    from pnac_ros.config.task_file import JointTask
    from pnac_ros.core.array_types import FloatArray

__all__ = ['DOMINANT_MOTION', 'EFFORT_FRACTION', 'MOTION_FRACTION', 'auto_sigma',
           'joint_loop', 'model_yaml', 'parse_model', 'sigma_report', 'task_sigma']

EFFORT_FRACTION = 0.2       # auto: noise effort <= 20 % of the PD effort of the largest step
MOTION_FRACTION = 0.2       # auto: noise velocity (std) <= 20 % of the tracking velocity peak
DOMINANT_MOTION = 0.5       # by hand: a warning above 50 % of the tracking velocity peak
_MODEL_KEYS = ('m_min', 'm_max', 'e_max', 'velocity_limit')


def joint_loop(kp: float, kd: float, M: float, dt: float, e_max: float,
               steps: int = 2000) -> tuple[float, float, float]:
    """
    Return (u_step, v_track, sqrt(P_vv)) of one joint's sampled loop (module doc).

    v_track is taken over ``steps`` periods of the step response (or until it has decayed
    below 1 % of its peak).
    """
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([dt * dt / (2.0 * M), dt / M])
    Acl = A - np.outer(B, [kp, kd])
    # vec(P) = (I - Acl (x) Acl)^-1 vec(B B^T): the stationary covariance of unit noise
    P = np.linalg.solve(np.eye(4) - np.kron(Acl, Acl), np.outer(B, B).ravel()).reshape(2, 2)
    x, peak = np.array([-e_max, 0.0]), 0.0
    for _ in range(steps):
        x = Acl @ x
        peak = max(peak, abs(float(x[1])))
        if abs(float(x[1])) < 0.01 * peak:
            break
    return kp * e_max, peak, float(np.sqrt(max(P[1, 1], 0.0)))


def auto_sigma(model: Mapping[str, float], kp0: float, kd0: float,
               dt: float) -> tuple[float, str]:
    """Return (sigma N m, the reason) of one joint from its model and initial gains."""
    u_step, v_track, s_unit = joint_loop(kp0, kd0, model['m_min'], dt, model['e_max'])
    by_effort = EFFORT_FRACTION * u_step
    by_motion = MOTION_FRACTION * v_track / s_unit if s_unit > 0 else np.inf
    if by_effort <= by_motion:
        return by_effort, (f'{EFFORT_FRACTION:g} x the PD effort of the largest step '
                           f'(kp0 {kp0:.4g} x e_max {model["e_max"]:.3g} = {u_step:.4g} N m); '
                           f'noise velocity {by_effort * s_unit:.3g} rad/s against tracking '
                           f'{v_track:.3g} rad/s')
    return float(by_motion), (f'noise velocity {MOTION_FRACTION:g} x the tracking velocity '
                              f'{v_track:.3g} rad/s at M_min {model["m_min"]:.4g} (the '
                              f'effort bound {by_effort:.4g} N m is larger)')


def sigma_report(joints: Sequence[str], sigma: FloatArray | None,
                 model: Mapping[str, Mapping[str, float]], initial: Mapping[str, float],
                 dt: float) -> tuple[FloatArray, list[str], list[str]]:
    """
    Return (sigma (n,), one reason per joint, warnings) of a task's joints.

    ``sigma`` None is auto (module doc); given values are kept and checked for dominance.
    ``initial`` maps the region's gain names (kp_<joint> or kp_<joint>_<joint>) to values.
    """
    out, reasons, warnings = np.zeros(len(joints)), [], []
    for i, j in enumerate(joints):
        kp0, kd0 = (_gain(initial, kind, j) for kind in ('kp', 'kd'))
        m = model[j]
        if sigma is None:
            out[i], why = auto_sigma(m, kp0, kd0, dt)
            reasons.append(f'{j}: sigma {out[i]:.4g} N m (auto: {why})')
            continue
        out[i] = s = float(sigma[i])
        u_step, v_track, s_unit = joint_loop(kp0, kd0, m['m_min'], dt, m['e_max'])
        reasons.append(f'{j}: sigma {s:.4g} N m (given; {s / u_step:.2f} x the PD effort of '
                       f'the largest step, noise velocity {s * s_unit:.3g} rad/s against '
                       f'tracking {v_track:.3g} rad/s)')
        if s > u_step:
            warnings.append(f'{j}: exploration_sigma {s:.4g} N m is above the PD effort of the '
                            f'largest step at the initial gains ({u_step:.4g} N m): the noise '
                            'dominates the joint')
        if s * s_unit > DOMINANT_MOTION * v_track:
            warnings.append(f'{j}: exploration_sigma {s:.4g} N m drives a velocity of '
                            f'{s * s_unit:.3g} rad/s (std) against a tracking velocity of '
                            f'{v_track:.3g} rad/s (> {DOMINANT_MOTION:g} x): the noise '
                            'dominates the joint')
    return out, reasons, warnings


def _gain(initial: Mapping[str, float], kind: str, joint: str) -> float:
    for name in (f'{kind}_{joint}', f'{kind}_{joint}_{joint}'):
        if name in initial:
            return float(initial[name])
    raise ConfigError(f'no initial gain {kind}_{joint} in the safe region')


def parse_model(data: object, source: str,
                joints: Sequence[str]) -> dict[str, dict[str, float]]:
    """Return the region file's model section per joint; ConfigError naming file and key."""
    where = f'{source}: model'
    if not isinstance(data, dict) or 'model' not in data:
        raise ConfigError(f"{where}: missing (exploration_sigma: auto needs the joints' model "
                          'that `pnac joint-region TASK --write FILE` writes; or give '
                          'exploration_sigma in the task file)')
    section = data['model']
    if not isinstance(section, dict) or not isinstance(section.get('joints'), dict):
        raise ConfigError(f'{where}.joints: expected a mapping of joint to its model')
    out = {}
    for j in joints:
        row = section['joints'].get(j)
        if not isinstance(row, dict):
            raise ConfigError(f'{where}.joints.{j}: missing (a task joint)')
        values = {}
        for k in _MODEL_KEYS:
            v = row.get(k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or \
                    not np.isfinite(v):
                raise ConfigError(f'{where}.joints.{j}.{k}: expected a positive number, '
                                  f'got {v!r}')
            values[k] = float(v)
        out[j] = values
    return out


def model_yaml(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Return the model section's YAML lines from pnac joint-region's rows of figures."""
    out = ['model:', "  description: each joint's model from pnac joint-region (read by "
           'exploration_sigma auto)', '  joints:']
    for r in rows:
        out.append(f'    {r["joint"]}: {{m_min: {r["m_min"]:.5g}, m_max: {r["m_max"]:.5g}, '
                   f'e_max: {r["e_max"]:.5g}, velocity_limit: {r["velocity_limit"]:.5g}}}')
    return out


def task_sigma(task: JointTask) -> tuple[FloatArray, list[str], list[str]]:
    """
    Return (sigma (n,), reasons, warnings) of a task file's joints (``sigma_report``).

    The model and the initial gains come from the task's region file (``task.region_data``
    when given: a bag's copy), which auto needs; a sigma given by hand is checked when the
    region file has a model, and each warning is also issued (``warnings.warn``).
    """
    where = f'{task.source}: task.exploration_sigma'
    data, source = task.region_data, f'{task.safe_region_file} (its copy)'
    try:
        if data is None:
            path, data = load_yaml(task.safe_region_file)
            source = str(path)
        model = parse_model(data, source, task.joints)
        region = data.get('safe_region') if isinstance(data, dict) else None
        initial = region.get('initial_gains') if isinstance(region, dict) else None
        if not isinstance(initial, dict):
            raise ConfigError(f'{source}: safe_region.initial_gains: expected a mapping of '
                              'gain to value')
    except ConfigError as exc:
        if task.sigma is None:
            raise ConfigError(f"{where}: auto needs the region file's model and initial "
                              f'gains: {exc}') from None
        return task.sigma, [f'given, not checked ({exc})'], []
    sigma, reasons, warns = sigma_report(task.joints, task.sigma, model, initial, task.dt)
    for w in warns:
        warnings.warn(f'{task.source}: {w}', stacklevel=3)
    return sigma, reasons, warns
