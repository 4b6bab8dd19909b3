"""The per-joint region design: boxes, effort rows, the sampled-pole certificate."""

import numpy as np
from pnac_ros.config.joint_region import certificate, closed_loop_radius, design_joint_region
from pnac_ros.config.regions import config_path, load_safe_region, parse_safe_region
import pytest
import yaml

DT = 0.005


def test_the_sampled_loop_matches_the_continuous_one_at_a_small_step():
    # kp = M w^2, kd = 2 M w (critically damped): a double pole at exp(-w dt)
    M, w = 0.5, 10.0
    assert closed_loop_radius(M * w * w, 2 * M * w, M, 1e-4) == pytest.approx(
        np.exp(-w * 1e-4), abs=1e-3)
    assert closed_loop_radius(M * w * w, 2 * M * w, M, DT) < 1.0
    assert closed_loop_radius(10.0, 3.0 * M / DT, M, DT) > 1.0    # kd dt / M = 3: unstable


def test_design_gives_boxes_inside_the_effort_rows_and_a_certified_corner_set():
    joints = ['a', 'b']
    m_min, m_max = np.array([0.4, 0.004]), np.array([0.7, 0.005])
    constraints, initial, rows = design_joint_region(
        joints, m_min, m_max, e_max=np.array([0.7, 0.8]), v_max=np.array([2.0, 2.6]),
        effort=np.array([87.0, 12.0]), dt=DT)
    region, theta0 = parse_safe_region({'safe_region': {
        'gains': ['kp_a', 'kd_a', 'kp_b', 'kd_b'], 'constraints': constraints,
        'initial_gains': initial}}, 'designed')
    assert region.contains(theta0) and len(region.b) == 2 * 4 + 4   # 2 boxes + 4 rows
    assert certificate(rows, DT) < 1.0
    for r in rows:          # the lowest kd keeps damping >= 0.4 at the largest kp and inertia
        zeta = r['kd'][0] / (2 * np.sqrt(r['kp'][1] * r['m_max']))
        assert zeta == pytest.approx(0.4, rel=1e-3)
        assert r['kd'][1] * DT / r['m_min'] == pytest.approx(1.0, rel=1e-3)
        # the effort row lets the box's largest kp in at its lowest kd
        assert r['e_max'] * r['kp'][1] + r['v_max'] * r['kd'][0] <= r['effort']
    for i, j in enumerate(joints):  # the initial gains' step velocity e kp / kd <= 0.6 v_d
        kp, kd = initial[f'kp_{j}'], initial[f'kd_{j}']
        assert rows[i]['e_max'] * kp / kd <= 0.6 * rows[i]['v_max'] * (1 + 1e-3)


def _peak_velocity(kp, kd, M, e, dt=1e-4, T=5.0):
    """Peak |qdot| of M qdd + kd qdot + kp q = kp e from rest (semi-implicit Euler)."""
    q = v = peak = 0.0
    for _ in range(int(T / dt)):
        v += dt * (kp * (e - q) - kd * v) / M
        q += dt * v
        peak = max(peak, abs(v))
    return peak


@pytest.mark.parametrize('zeta', [0.2, 0.4, 1.0, 3.0])
def test_the_velocity_row_bounds_the_step_responses_peak_velocity(zeta):
    # the row e kp - v kd <= 0 rests on: peak velocity < e kp / kd at every damping ratio
    M, w, e = 0.3, 12.0, 0.5
    kp, kd = M * w * w, 2 * zeta * M * w
    peak = _peak_velocity(kp, kd, M, e)
    assert 0.3 * e * kp / kd < peak < e * kp / kd


def test_a_shrunk_region_lies_inside_the_design_and_keeps_its_initial_gains():
    args = (['a', 'b'], np.array([0.4, 0.004]), np.array([0.7, 0.005]), np.array([0.7, 0.8]),
            np.array([2.0, 2.6]), np.array([87.0, 12.0]), DT)
    names = ['kp_a', 'kd_a', 'kp_b', 'kd_b']
    full = design_joint_region(*args)
    small = design_joint_region(*args, shrink=np.array([1.0, 0.3]))
    assert small[1] == full[1]
    region_full, _ = parse_safe_region({'safe_region': {
        'gains': names, 'constraints': full[0], 'initial_gains': full[1]}}, 'full')
    region_small, theta0 = parse_safe_region({'safe_region': {
        'gains': names, 'constraints': small[0], 'initial_gains': small[1]}}, 'small')
    rng = np.random.default_rng(3)
    lo = np.ravel([(r['kp'][0], r['kd'][0]) for r in full[2]])
    hi = np.ravel([(r['kp'][1], r['kd'][1]) for r in full[2]])
    x = rng.uniform(lo, hi, (4000, 4))
    in_small = np.array([region_small.contains(p) for p in x])
    assert in_small.any() and all(region_full.contains(p) for p in x[in_small])
    assert (small[2][0]['kp'] == full[2][0]['kp'] and small[2][1]['kp'][1]
            < 0.5 * full[2][1]['kp'][1])


def test_an_infeasible_design_is_refused_naming_the_joint():
    with pytest.raises(ValueError, match='joint a: empty box'):
        design_joint_region(['a'], np.array([5.0]), np.array([5.0]), np.array([1.0]),
                            np.array([2.0]), np.array([1.0]), DT)


@pytest.mark.parametrize('name', ['panda_safe_region.yaml', 'two_joint_safe_region.yaml'])
def test_shipped_joint_regions_load_and_hold_their_initial_gains(name):
    region, theta0 = load_safe_region(name)
    assert region.contains(theta0) and np.all(theta0 > 0)


@pytest.mark.parametrize('task', ['panda_task.yaml', 'two_joint_task.yaml'])
def test_shipped_joint_tasks_resolve_their_sigma_from_the_regions_model(task):
    from pnac_ros.config.task_file import load_task_file
    t = load_task_file(task)
    sigma = t.resolve_sigma()
    assert sigma.shape == (t.n,) and np.all(sigma > 0) and t.sigma_warnings == []
    assert all('not checked' not in r for r in t.sigma_reasons)   # the model was read


def test_the_printed_region_is_yaml_even_when_pybullet_warns(tmp_path):
    """The C-level b3Warning lines of pybullet (bad inertia tags) go to stderr."""
    import subprocess
    import sys
    data = yaml.safe_load(config_path('two_joint_task.yaml').read_text())
    data['task']['robot']['inertia_from_file'] = True       # tags pybullet warns about
    data['task']['safe_region'] = str(config_path('two_joint_safe_region.yaml'))
    task = tmp_path / 'task.yaml'
    task.write_text(yaml.safe_dump(data))
    done = subprocess.run([sys.executable, '-m', 'pnac_ros.cli', 'joint-region', str(task),
                           '--points', '2', '--seeds', '1'], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert 'b3Warning' in done.stderr and 'b3Warning' not in done.stdout
    assert set(yaml.safe_load(done.stdout)) == {'safe_region', 'model'}
