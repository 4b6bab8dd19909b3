"""The URDF simulator: joints by name, efforts applied as given, gravity compensation, limits."""

import copy

import numpy as np
from pnac_ros.config.regions import ConfigError, load_yaml
from pnac_ros.config.task_file import parse_task
import pybullet as p
import pytest


def _task(name, edit=None):
    path, data = load_yaml(name)
    data = copy.deepcopy(data)
    if edit:
        edit(data['task'])
    return parse_task(data, path)


def _env(name, edit=None):
    from pnac_ros.sims.urdf import URDFJointEnv
    return URDFJointEnv(_task(name, edit))


def _reverse_joints(t):
    t['joints'] = t['joints'][::-1]


def test_joints_are_found_by_name_in_the_task_order():
    env = _env('panda_task.yaml', _reverse_joints)
    try:
        names = [p.getJointInfo(env._body, j, physicsClientId=env._client)[1].decode()
                 for j in env.joint_ids]
        assert names == env.task.joints and names[0] == 'panda_joint7'
        obs, _ = env.reset(seed=0)
        for k, j in enumerate(env.joint_ids):
            q = p.getJointState(env._body, j, physicsClientId=env._client)[0]
            assert obs[k] == q
            assert abs(q - env.task.setpoints[0][k]) <= env.task.initial_noise
        assert obs.shape == (env.task.n_obs,) and obs[-1] == 0.0
    finally:
        env.close()


def test_an_effort_accelerates_the_joints_by_the_inverse_mass_matrix():
    env = _env('two_joint_task.yaml', lambda t: t['episode'].update(initial_noise=0.0))
    try:
        obs, _ = env.reset(seed=0)
        q0 = obs[:2]
        M = np.array(p.calculateMassMatrix(env._body, list(q0), physicsClientId=env._client))
        tau = np.array([2.0, -0.5])
        obs, *_ = env.step(tau)
        np.testing.assert_allclose(obs[2:4], np.linalg.solve(M, tau) * env.task.dt,
                                   rtol=0.02)
        obs, _, _, _, info = env.step(np.array([1e6, -1e6]))     # clipped to the limits
        np.testing.assert_array_equal(info['effort'], [50.0, -20.0])
        with pytest.raises(ValueError, match='2 finite efforts'):
            env.step(np.array([np.nan, 0.0]))
    finally:
        env.close()


def test_no_velocity_motor_holds_the_joints():
    env = _env('two_joint_task.yaml')
    try:
        env.reset(seed=0)
        for j in env.joint_ids:             # a joint set moving keeps moving without effort
            p.resetJointState(env._body, j, 0.0, 1.0, physicsClientId=env._client)
        obs, *_ = env.step(np.zeros(2))
        assert np.all(np.abs(obs[2:4]) > 0.5), obs[2:4]
    finally:
        env.close()


@pytest.mark.parametrize('compensated', [True, False])
def test_gravity_compensation_holds_the_panda_at_zero_effort(compensated):
    env = _env('panda_task.yaml', lambda t: t['robot'].update(
        gravity_compensation=compensated))
    try:
        obs, _ = env.reset(seed=0)
        q0 = obs[:7].copy()
        for _ in range(40):                 # 0.2 s
            obs, *_ = env.step(np.zeros(7))
        drift = np.max(np.abs(obs[:7] - q0))
        assert (drift < 1e-3) if compensated else (drift > 0.01), drift
    finally:
        env.close()


def test_a_joint_limit_ends_the_episode_with_the_penalty():
    env = _env('two_joint_task.yaml', lambda t: t['reward']['termination'].update(
        margin=2.9))                        # limits +-3.14: ends beyond +-0.24 rad
    try:
        env.reset(seed=0)
        for _ in range(200):
            obs, r, terminated, truncated, info = env.step(np.array([50.0, 0.0]))
            if terminated or truncated:
                break
        assert terminated and not truncated and info['fell']
        assert r < -env.task.penalty + 1e-9
        assert np.max(np.abs(obs[:2])) > 3.14 - 2.9      # one joint went past the margin
    finally:
        env.close()


def test_a_joint_that_the_urdf_lacks_is_named():
    def rename(t):
        t['joints'][1] = 'elbow'
        t['command']['joints'] = ['elbow', 'joint_1']
        for sp in t['reference']['setpoints']:
            sp['positions']['elbow'] = sp['positions'].pop('joint_2')
        for key in ('effort_limits',):
            t[key]['elbow'] = t[key].pop('joint_2')
    with pytest.raises(ConfigError, match=r"two_joint_task.yaml: task.joints: joint 'elbow' is "
                                          r'not in .*TwoJointRobot_wo_fixedJoints.urdf'):
        _env('two_joint_task.yaml', rename)
    with pytest.raises(ConfigError, match='task.robot.urdf: no such URDF'):
        _env('two_joint_task.yaml', lambda t: t['robot'].update(urdf='nowhere.urdf'))


def test_set_reference_replaces_the_set_point_across_episodes():
    env = _env('two_joint_task.yaml')
    try:
        env.reset(seed=0)
        env.set_reference([0.3, -0.1])
        obs, *_ = env.step(np.zeros(2))
        np.testing.assert_array_equal(obs[4:6], [0.3, -0.1])
        obs, _ = env.reset(seed=1)
        np.testing.assert_array_equal(obs[4:6], [0.3, -0.1])
        with pytest.raises(ValueError, match='2 finite positions'):
            env.set_reference([0.3])
    finally:
        env.close()
