"""
Derive and check a joint task's safe region on its URDF (``pnac joint-region TASK_FILE``).

The inertia range of each joint comes from pybullet's mass matrix M(q) of the body the
simulator loads (the same inertias: the URDF's tags, or pybullet's from the collision
shapes with ``inertia_from_file: false``; ``inertia_notes`` says where the tags were
replaced) at the task's set-points and at points along the straight lines between
consecutive ones: M_max the largest M_ii, M_min the smallest 1 / (M^-1)_ii. The set-point
step e_max of each joint is the largest change between consecutive set-points (plus twice
the initial noise); the velocity limit is the URDF's. pnac_ros.config.joint_region turns
them into boxes and rows, pnac_ros.config.joint_model gives the exploration sigma (auto, or
the task file's checked), and this module then simulates the coupled arm
(sims/coupled_check.py) at the initial gains, at every corner of the region's per-joint
polygons (all joints at their k-th corner at once) and at random interior points, with
the exploration noise. A joint failing a check at some point shrinks its polygon towards
the initial gains (x ``factor`` per round, at most ``rounds`` rounds); a region still
failing, or initial gains that do not pass with margin, is refused (ValueError naming the
joint and the check).
"""

import xml.etree.ElementTree as ElementTree

import numpy as np
from pnac_ros.config.joint_model import sigma_report
from pnac_ros.config.joint_region import certificate, DESIGN, design_joint_region
from pnac_ros.config.regions import ConfigError, parse_safe_region
from pnac_ros.config.task_file import load_task_file
from pnac_ros.sims.coupled_check import failures, point
from pnac_ros.sims.urdf import URDFJointEnv
import pybullet as p

__all__ = ['derive', 'inertia_notes', 'inertia_range']


def inertia_range(env, per_segment=4):
    """Return (M_min, M_max) per task joint: min 1 / (M^-1)_ii, max M_ii along the set-points."""
    task, body, c = env.task, env._body, env._client
    qs = [task.setpoints[0]]
    for a, b in zip(task.setpoints[:-1], task.setpoints[1:]):
        qs += [a + (b - a) * s for s in np.linspace(0, 1, per_segment + 1)[1:]]
    idx = [env._movable.index(j) for j in env.joint_ids]
    low, high = [], []
    for q in qs:
        full = dict(zip(env.joint_ids, q))
        q_all = [full.get(j, 0.0) for j in env._movable]
        M = np.array(p.calculateMassMatrix(body, q_all, physicsClientId=c))
        high.append(np.diag(M)[idx])
        low.append(1.0 / np.diag(np.linalg.inv(M))[idx])
    return np.min(low, axis=0), np.max(high, axis=0)


def inertia_notes(env):
    """Return where pybullet's link inertias differ from the URDF's tags (list of text)."""
    links = {}
    for link in ElementTree.parse(env.path).getroot().iter('link'):
        tag = link.find('inertial/inertia')
        if tag is not None:
            inertia = np.array([[float(tag.get(f'i{a}{b}' if a <= b else f'i{b}{a}', 0.0))
                                 for b in 'xyz'] for a in 'xyz'])
            links[link.get('name')] = np.sort(np.linalg.eigvalsh(inertia))
    c, out = env._client, []
    names = {-1: p.getBodyInfo(env._body, physicsClientId=c)[0].decode()}
    for j in range(p.getNumJoints(env._body, physicsClientId=c)):
        names[j] = p.getJointInfo(env._body, j, physicsClientId=c)[12].decode()
    for j, name in names.items():
        used = np.sort(p.getDynamicsInfo(env._body, j, physicsClientId=c)[2])
        tag = links.get(name)
        if tag is None or np.allclose(tag, used, rtol=1e-3, atol=1e-9):
            continue
        out.append(f'{name} ({" ".join(f"{x:.3g}" for x in tag)} -> '
                   f'{" ".join(f"{x:.3g}" for x in used)} kg m^2)')
    return out


def _vertices(row):
    """Return the corners of one joint's polygon: box, effort row, velocity row (2D)."""
    e, v = row['e_max'], row['v_max']
    lines = [((1, 0), row['kp'][0]), ((1, 0), row['kp'][1]), ((0, 1), row['kd'][0]),
             ((0, 1), row['kd'][1]), ((e, v), row['effort_rhs']),
             ((e, -v), row['velocity_rhs'])]
    A = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [-e, -v], [-e, v]], float)
    b = np.array([row['kp'][0], -row['kp'][1], row['kd'][0], -row['kd'][1],
                  -row['effort_rhs'], -row['velocity_rhs']])
    pts = []
    for i in range(len(lines)):
        for k in range(i + 1, len(lines)):
            M = np.array([lines[i][0], lines[k][0]], float)
            if abs(np.linalg.det(M)) < 1e-12:
                continue
            x = np.linalg.solve(M, [lines[i][1], lines[k][1]])
            if np.all(A @ x >= b - 1e-9 * (1 + np.abs(b))):
                pts.append(x)
    pts = np.unique(np.round(pts, 12), axis=0)
    centre = pts.mean(axis=0)
    order = np.argsort(np.arctan2(*(pts - centre).T[::-1]))
    return centre + 0.99 * (pts[order] - centre)       # nudged inside (rounded rows)


def _points(rows, region, n, rng):
    """Return (corner points, interior points): all joints at their k-th corner, uniform."""
    verts = [_vertices(r) for r in rows]
    corners = [np.ravel([v[k % len(v)] for v in verts]) for k in range(max(map(len, verts)))]
    lo = np.ravel([(r['kp'][0], r['kd'][0]) for r in rows])
    hi = np.ravel([(r['kp'][1], r['kd'][1]) for r in rows])
    inside = []
    while len(inside) < n:
        x = rng.uniform(lo, hi)
        if region.contains(x):
            inside.append(x)
    return [c for c in corners if region.contains(c)], inside


def _inputs(task, env):
    if task.max_step is not None:       # a reference topic states its largest step
        e_max = task.max_step
    else:
        e_max = np.abs(np.diff(task.setpoints, axis=0)).max(axis=0) if len(
            task.setpoints) > 1 else np.zeros(task.n)
    v_limit = np.array([p.getJointInfo(env._body, j, physicsClientId=env._client)[11]
                        for j in env.joint_ids])
    for j, v in zip(task.joints, v_limit):
        if not v > 0:
            raise ConfigError(f'{task.source}: joint {j}: the URDF {env.path} states no velocity '
                              'limit (the coupled check needs one)')
    return e_max + 2 * task.initial_noise, v_limit


def _damping(env, m_min):
    """Return notes on URDF joint damping that pybullet's physics step cannot hold stably."""
    out, dt = [], env.task.dt / env.substeps
    for j, i, m in zip(env.task.joints, env.joint_ids, m_min):
        d = p.getJointInfo(env._body, i, physicsClientId=env._client)[6]
        if d * dt / m > 1.0:
            out.append(f"{j}: the URDF's joint damping {d:g} N m s/rad x the physics step "
                       f"{dt:g} s / M_min {m:.3g} = {d * dt / m:.3g} > 1: pybullet's damping "
                       'of this light joint may itself be unstable')
    return out


def derive(task_file, points=8, seeds=3, design=None, velocity_fraction=1.0,
           saturation_share=0.1, margin=0.5, rounds=4, factor=0.6):
    """Return the derivation's figures (rows, constraints, initial gains, checks, shrinks)."""
    task = load_task_file(task_file)
    env = URDFJointEnv(task)
    try:
        m_min, m_max = inertia_range(env)
        e_max, v_limit = _inputs(task, env)
        bound = {'v_limit': v_limit, 'velocity_fraction': velocity_fraction,
                 'saturation_share': saturation_share}
        scale, shrink, history = (e_max, v_limit), np.ones(task.n), []
        names = task.gain_layout()[0]
        for k in range(rounds + 1):
            constraints, initial, rows = design_joint_region(
                task.joints, m_min, m_max, e_max, v_limit, task.effort_limits, task.dt,
                design, shrink)
            if k == 0:
                model = {r['joint']: {'m_min': r['m_min'], 'e_max': r['e_max']} for r in rows}
                task.sigma, task.sigma_reasons, task.sigma_warnings = sigma_report(
                    task.joints, task.sigma, model, initial, task.dt)
                policy = task.spec().make_policy(1.0)
            region, theta0 = parse_safe_region({'safe_region': {
                'gains': list(names), 'constraints': constraints, 'initial_gains': initial}},
                task.source)
            fig0 = point(env, policy, theta0, range(seeds), scale)
            bad = failures(fig0, margin=margin, **bound)
            if bad:             # every failing joint (the first in order may not be worst)
                joints = {task.joints[i] for i, _, _ in bad}
                why = [w for w in task.sigma_warnings if w.split(':')[0] in joints]
                why += _damping(env, m_min)
                raise ValueError(f'{task.source}: ' + '; '.join(
                    f'joint {task.joints[i]}: the initial gains fail the {check} check with '
                    f'a margin of {margin:g} ({what})' for i, check, what in bad)
                    + '; nothing written' + ''.join(f'; {w}' for w in why))
            corners, inside = _points(rows, region, points, np.random.default_rng(0))
            figs = [point(env, policy, x, range(seeds), scale) for x in corners + inside]
            bad = {}
            for f in figs:
                for i, check, what in failures(f, **bound):
                    bad.setdefault(i, (check, what))
            if not bad:
                break
            if k == rounds:
                raise ValueError(f'{task.source}: ' + '; '.join(
                    f'joint {task.joints[i]}: the region fails the {check} check after '
                    f'{rounds} shrinking rounds ({what})' for i, (check, what) in bad.items())
                    + '; nothing written')
            for i, (check, what) in bad.items():
                shrink[i] *= factor
                history.append(f'round {k + 1}: {task.joints[i]} shrunk to x {shrink[i]:.3g} of '
                               f'its polygon ({check}: {what})')
        inertia = inertia_notes(env)
    finally:
        env.close()
    for r, v in zip(rows, v_limit):
        r['velocity_limit'] = v
    n_c = len(corners)
    worst = {'corner': figs[:n_c], 'interior': figs[n_c:]}
    return {'task_file': str(task_file), 'rows': rows, 'constraints': constraints,
            'initial_gains': initial, 'radius': certificate(rows, task.dt), 'seeds': seeds,
            'corners': n_c, 'points': len(figs), 'initial': fig0, 'history': history,
            'worst': {key: {c: np.max([f[c] for f in fs], axis=0) for c in
                            ('velocity', 'saturation')} for key, fs in worst.items() if fs},
            'best_point_return': max(f['return'] for f in figs), 'inertia': inertia,
            'inertia_from_file': task.robot.get('inertia_from_file', True),
            'sigma': task.sigma, 'sigma_auto': task.sigma_auto,
            'sigma_reasons': task.sigma_reasons, 'sigma_warnings': task.sigma_warnings,
            'bounds': {'velocity_fraction': velocity_fraction, 'margin': margin,
                       'saturation_share': saturation_share,
                       'speed_fraction': dict(DESIGN, **(design or {}))['speed_fraction']}}
