"""
Derive and check a joint task's safe region on its URDF (``pnac joint-region TASK_FILE``).

The inertia range of each joint is the diagonal of pybullet's mass matrix at the task's
set-points and at points along the straight lines between consecutive ones; the set-point
step e_max of each joint is the largest change between consecutive set-points (plus twice
the initial noise); v_max is the URDF's velocity limit. pnac_ros.config.joint_region turns them
into boxes and effort rows; this module then simulates the coupled arm (all joints at once,
with the task's exploration noise) at every box corner that the effort rows allow and at
random points inside, and counts the episodes that end at a joint limit.
"""

import numpy as np
from pnac_ros.config.joint_region import certificate, design_joint_region
from pnac_ros.config.task_file import load_task_file
from pnac_ros.sims import make_env
import pybullet as p

__all__ = ['derive', 'inertia_range', 'simulate', 'yaml_text']


def inertia_range(env, per_segment=4):
    """Return (M_min, M_max) of each task joint's diagonal inertia along the set-points."""
    task, body, c = env.task, env._body, env._client
    qs = [task.setpoints[0]]
    for a, b in zip(task.setpoints[:-1], task.setpoints[1:]):
        qs += [a + (b - a) * s for s in np.linspace(0, 1, per_segment + 1)[1:]]
    diag = []
    for q in qs:
        full = dict(zip(env.joint_ids, q))
        q_all = [full.get(j, 0.0) for j in env._movable]
        M = np.array(p.calculateMassMatrix(body, q_all, physicsClientId=c))
        diag.append([M[env._movable.index(j), env._movable.index(j)] for j in env.joint_ids])
    diag = np.array(diag)
    return diag.min(axis=0), diag.max(axis=0)


def _velocity_limits(env):
    return np.array([p.getJointInfo(env._body, j, physicsClientId=env._client)[11]
                     for j in env.joint_ids])


def simulate(env, theta, seeds, noise=True):
    """Return (returns, limit terminations) of seeded episodes at gains theta."""
    spec = env.task.spec()
    policy = spec.make_policy(1.0)
    returns, ends = [], 0
    for seed in seeds:
        rng = np.random.default_rng([seed, 11])
        obs, _ = env.reset(seed=int(seed))
        total = 0.0
        while True:
            e = spec.features(obs)
            a = policy.sample(theta, e, rng) if noise else policy.mean(theta, e)
            obs, r, term, trunc, _ = env.step(a)
            total += r
            if term or trunc:
                ends += int(term)
                break
        returns.append(total)
    return np.array(returns), ends


def _sample(rows, region, n, rng):
    """Return box corners inside the region (nudged in) and n random interior points."""
    lo = np.ravel([(r['kp'][0], r['kd'][0]) for r in rows])
    hi = np.ravel([(r['kp'][1], r['kd'][1]) for r in rows])
    pts = []
    for choice in ((0, 0), (0, 1), (1, 0), (1, 1)):    # every joint at the same corner
        x = np.where(np.tile(choice, len(rows)) == 1, hi, lo)
        x = lo + (x - lo) * 0.999 + (hi - lo) * 0.0005
        while not region.contains(x):                  # pulled in towards the lower corner
            x = lo + 0.95 * (x - lo) + (hi - lo) * 0.0005
        pts.append(x)
    while len(pts) < 4 + n:
        x = rng.uniform(lo, hi)
        if region.contains(x):
            pts.append(x)
    return np.array(pts)


def derive(task_file, points=8, seeds=3, design=None):
    """Return the derivation's figures: rows, constraints, initial gains and the checks."""
    from pnac_ros.config.regions import parse_safe_region
    task = load_task_file(task_file)
    env = make_env(task.spec())
    try:
        m_min, m_max = inertia_range(env)
        if task.max_step is not None:       # a reference topic states its largest step
            e_max = task.max_step
        else:
            e_max = np.abs(np.diff(task.setpoints, axis=0)).max(axis=0) if len(
                task.setpoints) > 1 else np.zeros(task.n)
        e_max = e_max + 2 * task.initial_noise
        v_max = _velocity_limits(env)
        constraints, initial, rows = design_joint_region(task.joints, m_min, m_max, e_max,
                                                         v_max, task.effort_limits, task.dt,
                                                         design)
        names = task.spec().gain_names
        region, theta0 = parse_safe_region({'safe_region': {
            'gains': list(names), 'constraints': constraints, 'initial_gains': initial}},
            task.source)
        pts = _sample(rows, region, points, np.random.default_rng(0))
        checks = []
        for x in np.vstack([theta0[None, :], pts]):
            ret, ends = simulate(env, x, range(seeds))
            checks.append({'mean_return': float(ret.mean()), 'limit_ends': ends})
    finally:
        env.close()
    return {'task_file': str(task_file), 'rows': rows, 'constraints': constraints,
            'initial_gains': initial, 'radius': certificate(rows, task.dt),
            'seeds': seeds, 'points': len(pts), 'checks': checks,
            'limit_ends': sum(c['limit_ends'] for c in checks[1:]),
            'initial_mean_return': checks[0]['mean_return'],
            'best_point_return': max(c['mean_return'] for c in checks[1:])}


def yaml_text(d, command):
    """Return the region as safe-region YAML with the derivation's figures in comments."""
    head = [f'Per-joint PD gains of {d["task_file"]}, kp N m/rad and kd N m s/rad.',
            f'Produced by `{command}`',
            '(pnac_ros/config/joint_region.py, pnac_ros/sims/urdf_region.py).',
            f'largest sampled pole radius over every box corner at M_min and M_max: '
            f'{d["radius"]:.4f} (< 1: each joint alone is stable)',
            f'simulation of the coupled arm, {d["seeds"]} seeded episodes with exploration '
            f'noise per point: {d["points"]} points (box corners and random interior points), '
            f'{d["limit_ends"]} episodes ended at a joint limit',
            f'initial gains: mean return {d["initial_mean_return"]:.4f}; best sampled point '
            f'{d["best_point_return"]:.4f}',
            'joint        M_min    M_max   e_max  v_d    effort  (v_d = speed_fraction x the '
            'velocity limit)']
    head += [f'  {r["joint"]:12s} {r["m_min"]:.4f} {r["m_max"]:.4f} {r["e_max"]:.3f} '
             f'{r["v_max"]:.3f} {r["effort"]:g}' for r in d['rows']]
    out = [f'# {x}' for x in head] + ['safe_region:', '  description: >-',
                                      "    Per-joint boxes from each joint's sampled "
                                      'linearised loop, and one peak-effort row per joint.',
                                      f'  gains: [{", ".join(n for n in d["initial_gains"])}]',
                                      '  constraints:']
    for c in d['constraints']:
        if 'bounds' in c:
            out.append(f"    - {{bounds: {c['bounds']}, lower: {c['lower']:g}, upper: "
                       f"{c['upper']:g}, label: '{c['label']}'}}")
        else:
            terms = ', '.join(f'{g}: {v:g}' for g, v in c['row'].items())
            out.append(f"    - {{row: {{{terms}}}, upper: {c['upper']:g}, label: "
                       f"'{c['label']}'}}")
    out.append('  initial_gains: {' + ', '.join(f'{g}: {v:g}' for g, v in
                                                d['initial_gains'].items()) + '}')
    return '\n'.join(out) + '\n'
