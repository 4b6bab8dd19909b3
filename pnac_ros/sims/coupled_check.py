"""
The coupled arm's check of a joint region (``pnac joint-region``): what each episode did.

Each point (gains theta) is simulated on the whole arm (pnac_ros.sims.urdf: every joint at
once, pybullet's inertias and coupling, efforts clipped at the limits) for seeded
episodes, with the task's exploration noise (the policy a = K e + sigma eps) or without.
An episode fails a joint when, over its steps:

- velocity: max |qdot_i| > velocity_fraction x the URDF's velocity limit (read from the
  URDF, not pybullet's joint-velocity cap of 100 rad/s, which the simulation can reach);
- saturation: the commanded effort |a_i| is at or above the effort limit in more than
  saturation_share of the steps;
- divergence: within a hold of one set-point, the joint's tracking error |r_i - q_i| or its
  kinetic energy (M_max qdot_i^2 / 2; compared through the RMS velocity) grows: the RMS over
  the hold's last quarter is above GROWTH x the RMS over its first quarter plus a floor
  (FLOOR_ERROR x the joint's e_max, FLOOR_VELOCITY x its velocity limit), or a state is
  not finite;
- limit: the episode ended at the joint's position limit (the task's termination).

The initial gains pass with margin when every figure is within ``margin`` times its bound
(and no divergence and no limit ends).
"""

import numpy as np

__all__ = ['CHECKS', 'episode', 'failures', 'point']

CHECKS = ('velocity', 'saturation', 'divergence', 'limit')
GROWTH, FLOOR_ERROR, FLOOR_VELOCITY = 1.5, 0.1, 0.05


def episode(env, policy, theta, seed, scale, noise=True):
    """
    Return the figures of one seeded episode: per joint (n,) arrays and the return.

    ``scale`` is (e_max, velocity limit) per joint, the divergence test's floors.
    """
    task = env.task
    n, rng = task.n, np.random.default_rng([seed, 11])
    obs, _ = env.reset(seed=int(seed))
    qd, err = [obs[n:2 * n]], [obs[2 * n:3 * n] - obs[:n]]      # index k: time k dt
    sat, total, limit = [], 0.0, np.zeros(n, bool)
    while True:
        e = task.features(obs)
        a = policy.sample(theta, e, rng) if noise else policy.mean(theta, e)
        sat.append(np.abs(a) >= task.effort_limits)
        obs, r, term, trunc, _ = env.step(np.clip(a, -task.effort_limits, task.effort_limits))
        total += r
        qd.append(obs[n:2 * n])
        err.append(obs[2 * n:3 * n] - obs[:n])
        if term:
            q, m = obs[:n], task.limit_margin
            limit = (q <= env.limits[:, 0] + m) | (q >= env.limits[:, 1] - m)
        if term or trunc:
            break
    qd, err = np.array(qd), np.array(err)
    return {'velocity': np.abs(qd).max(axis=0), 'saturation': np.mean(sat, axis=0),
            'divergence': _growing(task, qd, err, *scale), 'limit': limit, 'return': total}


def _growing(task, qd, err, e_max, v_limit):
    """Return (n,) bool: a hold in which the error or the velocity grew (module doc)."""
    n = task.n
    if not (np.all(np.isfinite(qd)) and np.all(np.isfinite(err))):
        return np.ones(n, bool)
    bounds = np.rint(np.append(task.switch_times, np.inf) / task.dt).astype(float)
    out = np.zeros(n, bool)
    for a, b in zip(bounds[:-1], bounds[1:]):
        a, b = int(a), int(min(b, len(qd)))
        k = (b - a) // 4
        if k < 2:
            continue
        for x, floor in ((err, FLOOR_ERROR * e_max), (qd, FLOOR_VELOCITY * v_limit)):
            first = np.sqrt(np.mean(x[a:a + k] ** 2, axis=0))
            last = np.sqrt(np.mean(x[b - k:b] ** 2, axis=0))
            out |= last > GROWTH * first + floor
    return out


def point(env, policy, theta, seeds, scale, noise=True):
    """Return the worst figures over seeded episodes at theta (per joint), and mean return."""
    runs = [episode(env, policy, theta, s, scale, noise) for s in seeds]
    return {'velocity': np.max([r['velocity'] for r in runs], axis=0),
            'saturation': np.max([r['saturation'] for r in runs], axis=0),
            'divergence': np.any([r['divergence'] for r in runs], axis=0),
            'limit': np.sum([r['limit'] for r in runs], axis=0),
            'return': float(np.mean([r['return'] for r in runs]))}


def failures(fig, v_limit, velocity_fraction, saturation_share, margin=1.0):
    """Return [(joint index, check, figure text)] of a point's figures against the bounds."""
    out = []
    v_bound = margin * velocity_fraction * v_limit
    for i in range(len(v_limit)):
        if fig['velocity'][i] > v_bound[i]:
            out.append((i, 'velocity', f'peak {fig["velocity"][i]:.3g} rad/s > '
                                       f'{v_bound[i]:.3g} rad/s'))
        if fig['saturation'][i] > margin * saturation_share:
            out.append((i, 'saturation', f'at the effort limit in {fig["saturation"][i]:.1%} '
                                         f'of the steps > {margin * saturation_share:.1%}'))
        if fig['divergence'][i]:
            out.append((i, 'divergence', 'tracking error or energy grew within a hold'))
        if fig['limit'][i]:
            out.append((i, 'limit', f'{int(fig["limit"][i])} episodes ended at its position '
                                    'limit'))
    return out
