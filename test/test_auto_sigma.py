"""exploration_sigma: auto from the region file's model, hand values checked, bad values."""

import copy

import numpy as np
from pnac_ros.config import joint_model
from pnac_ros.config.regions import ConfigError, load_yaml
from pnac_ros.config.task_file import parse_task
import pytest
import yaml

SOURCE = 'my_robot.yaml'


def _task(sigma=None, delete=False, region=None):
    _, data = load_yaml('two_joint_task.yaml')
    data = copy.deepcopy(data)
    if delete:
        del data['task']['exploration_sigma']
    else:
        data['task']['exploration_sigma'] = sigma
    return parse_task(data, SOURCE, region)


def _region():
    return load_yaml('two_joint_safe_region.yaml')[1]


def _loop_by_simulation(kp, kd, M, dt, e, sigma, steps, rng):
    """Return (peak step velocity, noise velocity std) of the sampled loop, by simulation."""
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([dt * dt / (2 * M), dt / M])
    Acl = A - np.outer(B, [kp, kd])
    x, peak = np.array([-e, 0.0]), 0.0
    for _ in range(steps):
        x = Acl @ x
        peak = max(peak, abs(x[1]))
    X, v = np.zeros((2000, 2)), []
    for k in range(steps):              # 2000 independent chains, from rest
        X = X @ Acl.T + np.outer(sigma * rng.standard_normal(2000), B)
        if k > steps // 2:
            v.append(X[:, 1])
    return peak, float(np.std(v))


@pytest.mark.parametrize('how', ['omitted', 'auto'])
def test_auto_sigma_follows_its_formula_on_the_two_joint_model(how):
    task = _task(delete=how == 'omitted', sigma='auto')
    assert task.sigma_auto
    sigma = task.resolve_sigma()
    region = _region()
    rng = np.random.default_rng(7)
    for i, j in enumerate(task.joints):
        m = region['model']['joints'][j]
        kp0, kd0 = (region['safe_region']['initial_gains'][f'{k}_{j}'] for k in ('kp', 'kd'))
        peak, v_std = _loop_by_simulation(kp0, kd0, m['m_min'], task.dt, m['e_max'],
                                          sigma[i], 600, rng)
        by_effort = joint_model.EFFORT_FRACTION * kp0 * m['e_max']
        # the noise-driven velocity the formula allows, by simulation, not by Lyapunov
        by_motion = joint_model.MOTION_FRACTION * peak * sigma[i] / v_std
        assert sigma[i] == pytest.approx(min(by_effort, by_motion), rel=0.05)
        assert j in task.sigma_reasons[i] and 'auto' in task.sigma_reasons[i]
    spec = task.spec()
    np.testing.assert_allclose(spec.make_policy(1.0).sigma, sigma)
    assert 'auto' in spec.notes['exploration_sigma']


def test_a_hand_sigma_that_dominates_a_joint_gets_a_warning_with_the_number():
    with pytest.warns(UserWarning) as record:
        task = _task({'joint_1': 0.5, 'joint_2': 9.0})
        task.resolve_sigma()
    messages = [str(w.message) for w in record]
    assert any('joint_2: exploration_sigma 9 N m is above the PD effort of the largest step'
               in m for m in messages)
    assert any('joint_2: exploration_sigma 9 N m drives a velocity of' in m for m in messages)
    assert len([w for w in task.sigma_warnings if w.startswith('joint_2')]) == 2
    assert not [w for w in task.sigma_warnings if w.startswith('joint_1')]
    np.testing.assert_array_equal(task.sigma, [0.5, 9.0])      # a hand value is kept


def test_the_shipped_two_joint_sigma_raises_no_warning():
    task = _task(0.5)
    task.resolve_sigma()
    assert task.sigma_warnings == [] and 'given' in task.sigma_reasons[0]


@pytest.mark.parametrize('value, expected', [
    ('lots', 'my_robot.yaml: task.exploration_sigma: expected auto, a positive number'),
    ([1.0, 2.0], 'my_robot.yaml: task.exploration_sigma: expected auto'),
    (True, 'my_robot.yaml: task.exploration_sigma: expected auto'),
    (-1.0, 'my_robot.yaml: task.exploration_sigma: must be > 0'),
    ({'joint_1': 1.0}, "my_robot.yaml: task.exploration_sigma: no value for joint 'joint_2'"),
])
def test_a_bad_exploration_sigma_is_refused_naming_file_and_key(value, expected):
    with pytest.raises(ConfigError, match=expected.replace('.', r'\.')):
        _task(value)


def test_auto_without_a_model_in_the_region_file_is_refused_naming_both_files():
    region = _region()
    del region['model']
    task = _task('auto', region=region)
    with pytest.raises(ConfigError, match=r'my_robot\.yaml: task\.exploration_sigma: auto needs '
                                          r'.*model: missing'):
        task.spec()
    region = _region()
    region['model']['joints']['joint_2']['m_min'] = -1
    with pytest.raises(ConfigError, match=r'model\.joints\.joint_2\.m_min: expected a positive'):
        _task('auto', region=region).resolve_sigma()


def test_the_bags_copy_of_the_region_is_used_when_given():
    region = yaml.safe_load(yaml.safe_dump(_region()))
    region['model']['joints']['joint_1']['e_max'] *= 2
    sigma = _task('auto', region=region).resolve_sigma()
    assert sigma[0] != pytest.approx(_task('auto').resolve_sigma()[0])
