"""The simulated joint_trajectory_controller: gains validation, PID, trajectories, the plant."""

import math

import numpy as np
from pnac_ros.config.jtc_gains import DEFAULTS, group_error
from pnac_ros.config.task_file import load_task_file
from pnac_ros.config.trajectory import episode_points, sample
from pnac_ros.sims.jtc_pid import JointPids
import pytest


@pytest.mark.parametrize('group, words', [
    ({'u_clamp_min': 5.0, 'u_clamp_max': 1.0}, 'u_clamp_min (5.0) must be less'),
    ({'u_clamp_min': 1.0, 'u_clamp_max': 1.0}, 'must be less'),
    ({'u_clamp_max': math.nan}, 'must be less'),
    ({'i_clamp_min': 0.5}, 'i_clamp_min (0.5) must be <= 0'),
    ({'i_clamp_max': -0.5}, 'i_clamp_max (-0.5) must be >= 0'),
    ({'antiwindup_strategy': 'clamp'}, 'is not one of'),
    ({'antiwindup_strategy': 'back_calculation', 'tracking_time_constant': -1.0},
     'tracking_time_constant >= 0'),
])
def test_control_toolbox_skips_these_groups(group, words):
    assert words in group_error(group)


def test_p_i_d_are_not_checked_by_the_controller():
    # control_toolbox applies negative or non-finite p, i, d: only the region guards them
    assert group_error({'p': -5.0, 'i': math.nan, 'd': -math.inf}) == ''
    assert group_error(DEFAULTS) == ''


def test_a_skipped_group_keeps_the_gains_in_force():
    pids = JointPids(2)
    assert pids.set_gains(0, {'p': 10.0, 'd': 1.0}) == ''
    reason = pids.set_gains(0, {'p': 99.0, 'u_clamp_min': 3.0, 'u_clamp_max': 2.0})
    assert 'must be less' in reason and pids.groups[0]['p'] == 10.0
    assert pids.skipped == [(0, reason)]
    u = pids.effort(np.array([0.1, 0.1]), np.array([-1.0, 0.0]), np.zeros(2), 0.001)
    assert u[0] == pytest.approx(10.0 * 0.1 + 1.0 * -1.0) and u[1] == 0.0


def test_pid_clamps_and_anti_windup_as_control_toolbox():
    dt = 0.01
    none = JointPids(1)
    none.set_gains(0, {'p': 1.0, 'i': 10.0, 'u_clamp_max': 0.5, 'u_clamp_min': -0.5,
                       'i_clamp_max': 2.0, 'i_clamp_min': -2.0})
    cond = JointPids(1)
    cond.set_gains(0, dict(none.groups[0], antiwindup_strategy='conditional_integration'))
    back = JointPids(1)
    back.set_gains(0, dict(none.groups[0], antiwindup_strategy='back_calculation'))
    assert back.groups[0]['tracking_time_constant'] == pytest.approx(1.0 / 10.0)  # p / i
    e = np.array([1.0])
    for _ in range(100):
        outs = [pid.effort(e, np.zeros(1), np.zeros(1), dt)[0] for pid in (none, cond, back)]
        assert all(abs(u) <= 0.5 for u in outs)
    assert none.i_term[0] == pytest.approx(2.0)      # wound up to its clamp
    assert cond.i_term[0] == 0.0                    # saturated and pushing: no integration
    assert 0.0 < back.i_term[0] < 2.0               # pulled back toward u - u_unsat
    ff = JointPids(1)
    ff.set_gains(0, {'ff_velocity_scale': 2.0})
    assert ff.effort(np.zeros(1), np.zeros(1), np.array([0.3]), dt)[0] == pytest.approx(0.6)


def test_trajectory_sampling_follows_the_controller():
    p0, p1 = np.array([0.0, 1.0]), np.array([1.0, -1.0])
    linear = [(1.0, p0, None), (3.0, p1, None)]
    pos, vel = sample(10.0, linear, 12.0)
    assert np.allclose(pos, 0.5 * (p0 + p1)) and np.allclose(vel, (p1 - p0) / 2.0)
    # before the first point: from the state held on arrival (time 10.5) to the first point
    pos, _ = sample(10.0, linear, 10.75, before=(10.5, np.array([2.0, 2.0]), np.zeros(2)))
    assert np.allclose(pos, [1.0, 1.5])
    with pytest.raises(ValueError, match='state before'):
        sample(10.0, linear, 10.75)
    pos, vel = sample(10.0, linear, 20.0)            # after the last point: hold it
    assert np.allclose(pos, p1) and np.allclose(vel, 0.0)
    zero = np.zeros(2)
    cubic = [(1.0, p0, zero), (3.0, p1, zero)]
    for t, want in ((11.0, p0), (13.0 - 1e-12, p1), (12.0, 0.5 * (p0 + p1))):
        assert np.allclose(sample(10.0, cubic, t)[0], want, atol=1e-9)
    assert np.allclose(sample(10.0, cubic, 11.0)[1], 0.0)     # zero velocity at the points
    assert np.allclose(sample(10.0, cubic, 12.0)[1], 1.5 * (p1 - p0) / 2.0)


def test_an_episode_trajectory_holds_the_task_set_points_in_its_window():
    task = load_task_file('two_joint_task.yaml')
    points, w = episode_points(task.setpoints, task.switch_times, task.duration, 1.0, 0.5,
                               0.05)
    assert w == 1.5 and points[0][0] == 1.0 and points[-1][0] == pytest.approx(w + 1.5)
    assert all(b[0] > a[0] for a, b in zip(points, points[1:]))
    for t, k in ((0.0, 0), (0.49, 0), (0.5 + 0.05, 1), (1.49, 1)):
        assert np.allclose(sample(0.0, points, w + t)[0], task.setpoints[k])


def test_the_plant_tracks_a_trajectory_and_skips_invalid_gains():
    pytest.importorskip('pybullet')
    from pnac_ros.sims.jtc_plant import JTCPlant
    task = load_task_file('two_joint_task.yaml')
    plant = JTCPlant(task, seed=0)
    try:
        plant.set_gains({0: {'p': 100.0, 'd': 10.0}, 1: {'p': 40.0, 'd': 4.0}})
        points, w = episode_points(task.setpoints, task.switch_times, task.duration, 0.5,
                                   0.3, 0.05)
        plant.follow(plant.now_ns + 100_000_000, points)
        end = plant.now_ns + int((0.1 + w + task.duration) * 1e9)
        while plant.now_ns < end:
            t, q, qd, effort = plant.control_period()
            assert np.all(np.abs(effort) <= task.effort_limits)
        assert np.allclose(q, task.setpoints[-1], atol=0.05), q
        assert plant.dt_ns * plant.substeps == int(round(task.dt * 1e9))
        plant.set_gains({1: {'p': 1.0, 'u_clamp_min': 1.0, 'u_clamp_max': -1.0}})
        plant.control_period()
        assert plant.pids.groups[1]['p'] == 40.0 and len(plant.pids.skipped) == 1
    finally:
        plant.close()
