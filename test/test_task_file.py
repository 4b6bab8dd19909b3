"""Task files: validation with named errors, the task's functions and its TaskSpec."""

import copy
from pathlib import Path

import numpy as np
from pnac_ros.config.regions import config_path, ConfigError, load_yaml
from pnac_ros.config.task_file import load_task_file, parse_task
import pytest
import yaml

CONFIG = config_path('two_joint_task.yaml').parent

SOURCE = 'my_robot.yaml'


def _base():
    _, data = load_yaml('two_joint_task.yaml')
    return data


def _error(data):
    with pytest.raises(ConfigError) as info:
        parse_task(data, SOURCE)
    return str(info.value)


def _edit(path, value=None, delete=False):
    data = copy.deepcopy(_base())
    node = data['task']
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize('path, value, delete, expected', [
    (('joints',), None, True, 'my_robot.yaml: task.joints: missing'),
    (('joints',), [], False, 'task.joints: expected a non-empty list'),
    (('joints',), ['joint_1', 'joint_1'], False, 'task.joints: a joint is listed twice'),
    (('command', 'joints'), ['joint_1'], False,
     "task.command.joints: the layout must list every joint once (missing ['joint_2']"),
    (('command', 'joints'), ['joint_1', 'joint_3'], False, "not a task joint ['joint_3']"),
    (('command', 'type'), 'sensor_msgs/msg/JointState', False,
     'task.command.type: only std_msgs/msg/Float64MultiArray'),
    (('command', 'topic'), '', False, 'task.command.topic: expected a non-empty string'),
    (('reward', 'cost', 'effort'), -1.0, False,
     'task.reward.cost.effort: a cost weight must be >= 0'),
    (('reward', 'cost'), {'position_error': 0.0}, False,
     'task.reward.cost: at least one weight must be > 0'),
    (('reward', 'cost', 'jerk'), 1.0, False, 'task.reward.cost.jerk: unknown key'),
    (('reward', 'cost', 'velocity'), 'lots', False,
     'task.reward.cost.velocity: expected a finite number'),
    (('reward', 'topic'), '/reward', False, 'task.reward: give cost or topic, not both'),
    (('reward', 'topic'), 7, False, 'task.reward.topic: expected'),
    (('reference',), {'topic': '/pnac/reference'}, False, 'task.reference.initial: missing'),
    (('reference',), {'topic': '/pnac/reference', 'initial': {'joint_1': 0, 'joint_2': 0}},
     False, 'task.reference.max_step: missing'),
    (('reference',), {'topic': '', 'initial': {}, 'max_step': {}}, False,
     'task.reference.topic: expected a non-empty string'),
    (('reference', 'setpoints', 1, 'positions', 'wrist'), 0.1, False,
     'task.reference.setpoints[1].positions.wrist: not a task joint'),
    (('reference', 'setpoints', 0, 'positions', 'joint_2'), None, True,
     "task.reference.setpoints[0].positions: no position for joint 'joint_2'"),
    (('reference', 'setpoints', 0, 'hold'), 0, False,
     'task.reference.setpoints[0].hold: must be > 0'),
    (('effort_limits', 'joint_2'), None, True, "task.effort_limits: no value for joint 'joint_2'"),
    (('exploration_sigma',), -0.5, False, 'task.exploration_sigma: must be > 0'),
    (('gains',), 'diagonal', False, 'task.gains: expected per_joint or full'),
    (('episode', 'duration'), None, True, 'task.episode.duration: missing'),
    (('colour',), 'red', False, 'task.colour: unknown key'),
])
def test_bad_task_files_are_refused_naming_file_and_key(path, value, delete, expected):
    message = _error(_edit(path, value, delete))
    assert message.startswith(SOURCE) and expected in message, message


def test_a_file_without_a_task_mapping_is_refused():
    assert _error({'safe_region': {}}) == f'{SOURCE}: missing top-level mapping task'


def test_functions_of_a_task_follow_its_declaration():
    task = load_task_file('two_joint_task.yaml')
    assert task.joints == ['joint_1', 'joint_2'] and task.steps == 150
    np.testing.assert_array_equal(task.reference(0.2), [0.0, 0.0])
    np.testing.assert_array_equal(task.reference(0.5), [0.5, -0.4])   # switched at 0.5 s
    np.testing.assert_array_equal(task.reference(9.0), [0.5, -0.4])   # held after the end
    obs = task.observation(np.array([0.1, -0.1]), np.array([1.0, -2.0]), 0.75)
    np.testing.assert_allclose(obs, [0.1, -0.1, 1.0, -2.0, 0.5, -0.4, 0.5])
    np.testing.assert_allclose(task.features(obs), [0.4, -0.3, -1.0, 2.0])
    w = task.weights
    expected = -task.dt * (w['position_error'] * (0.16 + 0.09) + w['velocity'] * 5.0
                           + w['effort'] * 25.0)
    assert task.reward(obs, np.array([3.0, 4.0])) == pytest.approx(expected)
    phi = task.baseline_features(obs)
    assert phi.shape == (8,) and phi[0] == 1.0 and phi[1] == pytest.approx(0.5)


def test_the_spec_is_a_per_joint_pd_with_the_declared_sigma_and_command_layout():
    spec = load_task_file('two_joint_task.yaml').spec()
    assert spec.gain_names == ['kp_joint_1', 'kd_joint_1', 'kp_joint_2', 'kd_joint_2']
    policy = spec.make_policy(2.0)
    np.testing.assert_allclose(policy.sigma, [1.0, 1.0])       # 2 x the file's 0.5
    theta = np.array([10.0, 1.0, 20.0, 2.0])
    K = policy.gains(theta)
    np.testing.assert_array_equal(K, [[10, 0, 1, 0], [0, 20, 0, 2]])
    e = np.array([0.1, 0.2, -1.0, -2.0])
    np.testing.assert_allclose(policy.mean(theta, e), [10 * 0.1 - 1.0, 20 * 0.2 - 4.0])
    # The plant's layout is (joint_2, joint_1): data = action reversed, and back.
    assert spec.command_topic == '/effort_controller/commands'
    np.testing.assert_array_equal(spec.command_data([1.0, 2.0]), [2.0, 1.0])
    np.testing.assert_array_equal(spec.action_from_command([2.0, 1.0]), [1.0, 2.0])
    assert spec.action_from_command([1.0, 2.0, 3.0]).shape == (3,)   # wrong stays wrong


def test_full_coupling_has_every_error_feed_every_joint():
    data = _edit(('gains',), 'full')
    data['task']['safe_region'] = 'unused.yaml'
    spec = parse_task(data, SOURCE).spec()
    assert spec.structure is None and len(spec.gain_names) == 8
    assert spec.gain_names[:4] == ['kp_joint_1_joint_1', 'kp_joint_1_joint_2',
                                   'kd_joint_1_joint_1', 'kd_joint_1_joint_2']
    assert spec.make_policy(1.0).n_params == 8


def test_a_reference_topic_starts_at_its_initial_set_point():
    data = _edit(('reference',), {'topic': '/pnac/reference',
                                  'initial': {'joint_1': 0.1, 'joint_2': -0.2},
                                  'max_step': {'joint_1': 0.5, 'joint_2': 0.4}})
    task = parse_task(data, SOURCE)
    assert task.reference_topic == '/pnac/reference'
    np.testing.assert_array_equal(task.reference(0.0), [0.1, -0.2])
    np.testing.assert_array_equal(task.reference(99.0), [0.1, -0.2])
    np.testing.assert_array_equal(task.max_step, [0.5, 0.4])
    assert task.spec().reference_topic == '/pnac/reference'


def test_a_spec_without_a_known_simulator_is_refused_by_name():
    import dataclasses
    from pnac_ros.config.tasks import get_task
    from pnac_ros.sims import make_env
    spec = dataclasses.replace(get_task('ubot'), env_id='my_robot/Unknown-v0')
    with pytest.raises(ValueError, match=r'task ubot: no simulator for env_id '
                                         r"'my_robot/Unknown-v0'"):
        make_env(spec)


def test_the_region_and_urdf_a_task_file_names_are_found_beside_it(tmp_path, monkeypatch):
    """A user's folder, the commands run from elsewhere (docs/own-robot.md)."""
    import shutil
    import pybullet_data
    from pnac_ros.config.params import load_parameters
    from pnac_ros.config.run_config import load_region
    robot = tmp_path / 'my_robot'
    robot.mkdir()
    data = yaml.safe_load((CONFIG / 'two_joint_task.yaml').read_text())
    data['task'].update(safe_region='my_region.yaml')
    data['task']['robot']['urdf'] = 'mine.urdf'
    (robot / 'task.yaml').write_text(yaml.safe_dump(data))
    region = yaml.safe_load((CONFIG / 'two_joint_safe_region.yaml').read_text())
    region['safe_region']['initial_gains'] = {**region['safe_region']['initial_gains'],
                                              'kp_joint_1': 23.0}     # this copy's own
    (robot / 'my_region.yaml').write_text(yaml.safe_dump(region))
    shutil.copy(Path(pybullet_data.getDataPath()) / 'TwoJointRobot_wo_fixedJoints.urdf',
                robot / 'mine.urdf')
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    task = load_task_file(robot / 'task.yaml')
    assert task.safe_region_file == str(robot / 'my_region.yaml')
    assert task.robot['urdf'] == str(robot / 'mine.urdf')
    p = load_parameters(CONFIG / 'joint.yaml', overrides={'task': 'file',
                                                          'task_file': str(robot / 'task.yaml')})
    _, _, theta0 = load_region(p)
    assert theta0[0] == 23.0
    shipped = load_task_file('two_joint_task.yaml')     # a name in config/: found there
    assert Path(shipped.safe_region_file).resolve() == (CONFIG /
                                                        'two_joint_safe_region.yaml').resolve()
