"""The per-joint region design: boxes, effort rows, the sampled-pole certificate."""

import numpy as np
from pnac_ros.config.joint_region import certificate, closed_loop_radius, design_joint_region
from pnac_ros.config.regions import load_safe_region, parse_safe_region
import pytest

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
    assert region.contains(theta0) and len(region.b) == 2 * 4 + 2   # 2 boxes + 2 rows
    assert certificate(rows, DT) < 1.0
    for r in rows:          # the lowest kd keeps damping >= 0.4 at the largest kp and inertia
        zeta = r['kd'][0] / (2 * np.sqrt(r['kp'][1] * r['m_max']))
        assert zeta == pytest.approx(0.4, rel=1e-3)
        assert r['kd'][1] * DT / r['m_min'] == pytest.approx(1.0, rel=1e-3)
        # the effort row lets the box's largest kp in at its lowest kd
        assert r['e_max'] * r['kp'][1] + r['v_max'] * r['kd'][0] <= r['effort']


def test_an_infeasible_design_is_refused_naming_the_joint():
    with pytest.raises(ValueError, match='joint a: empty box'):
        design_joint_region(['a'], np.array([5.0]), np.array([5.0]), np.array([1.0]),
                            np.array([2.0]), np.array([1.0]), DT)


@pytest.mark.parametrize('name', ['panda_safe_region.yaml', 'two_joint_safe_region.yaml'])
def test_shipped_joint_regions_load_and_hold_their_initial_gains(name):
    region, theta0 = load_safe_region(name)
    assert region.contains(theta0) and np.all(theta0 > 0)
