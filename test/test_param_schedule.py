"""The tuner's schedule (pnac_ros.core.param_schedule) and the task files' tune: section."""

import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.task_file import parse_task
from pnac_ros.core.deployment import deployment_plan
from pnac_ros.core.param_schedule import ParamSchedule
from pnac_ros.core.param_space import ParameterSpacePNAC
import pytest
import yaml

BOX_A = np.vstack([np.eye(2), -np.eye(2)])
BOX_B = np.array([2.0, 2.0, 0.0, 0.0])          # 0 <= theta <= 2


def _schedule(budget=40, pairs=2, every=10, seed=0):
    learner = ParameterSpacePNAC([0.5, 0.5], BOX_A, BOX_B, [0.2, 0.2], kl=0.5, pairs=2)
    return ParamSchedule(learner, [0.5, 0.5], budget, np.random.default_rng(seed),
                         pairs=pairs, every=every, delta=0.2)


def test_the_schedule_spends_the_budget_inside_the_region_and_certifies():
    target = np.array([1.5, 1.2])
    ret = lambda th: -float((th - target) @ (th - target))     # noqa: E731
    s = _schedule()
    asked, kinds = [], []
    while (item := s.ask()) is not None:
        theta, kind = item
        assert np.all(BOX_A @ theta <= BOX_B)
        assert s.ask() is item                  # asked again until told
        asked.append(theta)
        kinds.append(kind)
        s.tell(ret(theta))
    plan = deployment_plan(40, 2, 10)
    assert len(asked) <= 40 and kinds.count('train') == plan.count('train')
    assert s.certificates and all(c['episodes'] == 2 for c in s.certificates)
    assert ret(s.deployed) > ret(np.array([0.5, 0.5]))      # a certified improvement
    with pytest.raises(RuntimeError, match='without an episode'):
        s.tell(0.0)


def test_a_test_runs_candidate_and_deployed_gains_in_turn():
    s = _schedule(budget=12, pairs=2, every=4)
    seen = []
    while (item := s.ask()) is not None:
        theta, kind = item
        seen.append((kind, theta.copy()))
        s.tell(-abs(theta[0] - 1.0))
    tests = [theta for kind, theta in seen if kind == 'test']
    assert tests, seen
    first = s.certificates[0]
    assert np.allclose(tests[0], first['candidate'])
    assert np.allclose(tests[1], first['incumbent'])


def _task(tune, **task):
    data = yaml.safe_load(open('config/two_joint_task.yaml'))
    data['task'].update(task)
    data['task']['tune'] = tune
    return parse_task(data, 'tuned.yaml')


def test_a_tune_section_defaults_to_joint_trajectory_controller_names():
    tune = _task({'node': 'joint_trajectory_controller'}).tune
    assert tune.node == '/joint_trajectory_controller'
    assert tune.parameters == ('gains.joint_1.p', 'gains.joint_1.d', 'gains.joint_2.p',
                               'gains.joint_2.d')
    assert tune.trajectory_topic == '/joint_trajectory_controller/joint_trajectory'
    assert tune.groups() == {'joint_1': 'gains.joint_1', 'joint_2': 'gains.joint_2'}
    assert _task(None).tune is None


@pytest.mark.parametrize('tune, task, words', [
    ({'node': '/c', 'parameters': {'kp_joint_1': 'a'}}, {}, "no parameter for gain 'kd_"),
    ({'node': '/c', 'parameters': {'kp_x': 'a'}}, {}, 'kp_x: not a gain of the task'),
    ({'node': '/c', 'parameters': dict.fromkeys(
        ['kp_joint_1', 'kd_joint_1', 'kp_joint_2', 'kd_joint_2'], 'same')}, {},
     'two gains map to one parameter'),
    ({'node': '/c', 'ramp': 2.0}, {}, 'ramp: 2.0 s must be shorter'),
    ({'node': '/c', 'lead': -1}, {}, 'lead: must be > 0'),
    ({'node': '/c', 'speed': 1}, {}, 'tune.speed: unknown key'),
    ({'node': '/c'}, {'gains': 'full'}, 'only per_joint gains'),
    ({}, {}, 'tune.node: missing'),
])
def test_bad_tune_sections_are_named(tune, task, words):
    with pytest.raises(ConfigError, match=words.replace('(', r'\(')) as err:
        _task(tune, **task)
    assert 'tuned.yaml: task.tune' in str(err.value)


def test_the_random_search_judges_points_then_certifies_the_best():
    from pnac_ros.core.random_schedule import RandomSchedule, split
    assert split(40) == (32, 4) and split(12) == (8, 2)
    with pytest.raises(ValueError, match='cannot hold'):
        split(4)
    target = np.array([1.5, 1.2])
    ret = lambda th: -float((th - target) @ (th - target))     # noqa: E731
    s = RandomSchedule(BOX_A, BOX_B, [0.5, 0.5], 40, np.random.default_rng(0), delta=0.2)
    kinds = []
    while (item := s.ask()) is not None:
        theta, kind = item
        assert np.all(BOX_A @ theta <= BOX_B)
        kinds.append(kind)
        s.tell(ret(theta))
    assert kinds == ['train'] * 32 + ['test'] * 8
    best = s.points[int(np.argmax(s.returns))]
    assert s.certificates[0]['deployed'] and np.array_equal(s.deployed, best)
    assert s.certificates[0]['at_episode'] == 40


def _run(s, ret, stop=None):
    """Ask and tell until done (or `stop` episodes told); return the (theta, kind) asked."""
    seen = []
    while (stop is None or len(seen) < stop) and (item := s.ask()) is not None:
        seen.append((item[0].tolist(), item[1]))
        s.tell(ret(item[0]))
    return seen


@pytest.mark.parametrize('cut', [3, 6, 7, 8, 13])  # mid-pair, at, in (7, 8) and after a test
def test_a_schedule_restored_from_its_state_goes_on_exactly_as_one_never_stopped(cut):
    import json
    ret = lambda th: -float(abs(th[0] - 1.4) + abs(th[1] - 0.9))     # noqa: E731
    full = _schedule(budget=30, pairs=2, every=6)
    whole = _run(full, ret)
    first = _schedule(budget=30, pairs=2, every=6)
    before = _run(first, ret, stop=cut)
    first.ask()                             # the episode asked (published), not yet told
    state = json.loads(json.dumps(first.state_dict()))     # through the checkpoint's JSON
    second = _schedule(budget=30, pairs=2, every=6, seed=99)   # another generator: restored
    second.rule.load_state_dict(first.rule.state_dict())      # (the deployment's entries)
    second.load_state_dict(state)
    assert before + _run(second, ret) == whole
    assert second.certificates == full.certificates and full.certificates


def test_test_position_names_each_test_episode_and_abort_drops_the_pair_and_the_test():
    s = _schedule(budget=12, pairs=2, every=4)
    positions = []
    while (item := s.ask()) is not None:
        positions.append(s.test_position())
        s.tell(-abs(item[0][0] - 1.0))
    tests = [p for p in positions if p is not None]
    assert tests[:4] == [(0, 0, True), (0, 0, False), (0, 1, True), (0, 1, False)]
    s = _schedule(budget=12, pairs=2, every=4)
    theta, _ = s.ask()
    s.tell(-1.0)                            # half a pair told
    s.abort()
    fresh, kind = s.ask()
    assert kind == 'train' and not np.allclose(fresh, 2 * s.learner.theta - theta)
    while s.test_position() is None:        # into the first test
        s.tell(-abs(s.ask()[0][0] - 1.0))
        s.ask()
    slot = s.slot
    s.abort()
    assert s.slot == slot + 1 and s.test_position() is None
    with pytest.raises(ValueError, match='beyond the plan'):
        s.load_state_dict(dict(s.state_dict(), slot=99))
