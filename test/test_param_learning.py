"""The learner node's pnac-ps side (pnac_ros.nodes.param_learning) on a stand-in node, no ROS."""

from types import SimpleNamespace

import numpy as np
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import config_path
from pnac_ros.config.run_config import load_region
from pnac_ros.nodes.param_learning import SearchStream
from pnac_ros.wire.messages import StepRecord
import pytest


class _Node:
    """What SearchStream uses of the learner node; it records saves, gains and verdicts."""

    def __init__(self, budget=24, **learner):
        overrides = dict({'task': 'two_joint', 'algorithm': 'pnac-ps', 'checkpoint_file':
                          'ckpt.npz'}, **learner)
        self.p = load_parameters(config_path('joint.yaml'), overrides=overrides)
        self.spec, self.region, self.theta0 = load_region(self.p)
        self.calls = []
        self.deployment = SimpleNamespace(
            budget=budget, rule=None,
            announce=lambda record: self.calls.append(('announce', record)))
        log = lambda text: self.calls.append(('log', text))     # noqa: E731
        self.logger = SimpleNamespace(info=log, warning=log)

    def get_name(self):
        return 'learner'

    def get_logger(self):
        return self.logger

    def save(self, next_episode):
        self.calls.append(('save', next_episode))

    def publish_gains(self, label, theta):
        assert self.region.contains(theta)
        self.calls.append(('gains', label, np.array(theta)))

    def gains(self):
        return [c for c in self.calls if c[0] == 'gains']


def _episode(stream, e, steps=3, reward=-1.0, start=0, final=True, action=None, skip=()):
    """Feed states start..steps of episode e: at rest on the set-point, so K e = 0."""
    for t in range(start, steps + 1):
        if t not in skip:
            a = np.zeros(2) if action is None or t != action[0] else np.array(action[1])
            stream.take(StepRecord(e, t, reward, final and t == steps, False, False, t > 0,
                                   a, np.zeros(7)))


def test_each_episode_is_told_and_answered_with_the_schedules_next_gains():
    node = _Node()
    stream = SearchStream(node, node.theta0)
    theta, label = stream.gains(0)
    assert label == 'gains episode=0 noise=0'
    _episode(stream, 0, reward=-2.0)
    assert stream.told == 1 and stream.last_return == -6.0
    (_, label1, theta1), = node.gains()
    assert label1 == 'gains episode=1 noise=0'
    assert np.allclose((theta + theta1) / 2, stream.theta)     # the pair's other end
    assert [c[0] for c in node.calls][-2:] == ['save', 'gains']     # saved before it goes out
    _episode(stream, 0, steps=3, start=3)       # its final state sent again: not answered
    assert len(node.gains()) == 1 and stream.untold == 0


def test_an_episode_not_heard_whole_or_begun_before_its_gains_is_not_told():
    node = _Node()
    stream = SearchStream(node, node.theta0)
    stream.gains(0)
    _episode(stream, 0, start=2)                # joined in its middle
    assert stream.told == 0 and stream.untold == 1
    again = node.gains()[-1]
    assert again[1] == 'gains episode=1 noise=0'
    stream.started_before([StepRecord(1, 0, 0.0, False, False, False, False, np.zeros(2),
                                      np.zeros(7))])     # (a resume: episode 1 began first)
    _episode(stream, 1)
    assert stream.told == 0 and stream.untold == 2
    assert np.array_equal(node.gains()[-1][2], again[2])      # the same gains, asked again
    stream.unsent()                             # those gains were refused on publication
    _episode(stream, 2)
    assert stream.told == 0 and stream.untold == 3
    _episode(stream, 3)
    assert stream.told == 1


def test_a_verdict_is_saved_before_it_goes_out_and_tests_are_tagged():
    node = _Node(budget=12, certify_pairs=2, certify_every=4, certify_delta=0.5)
    stream = SearchStream(node, node.theta0)
    stream.gains(0)
    for e in range(12):
        _episode(stream, e, reward=-1.0 - 0.01 * e)
    calls = [c[0] for c in node.calls if c[0] != 'log']
    announced = [i for i, c in enumerate(calls) if c == 'announce']
    assert announced and all(calls[i - 1] == 'save' for i in announced)
    labels = [c[1] for c in node.gains()]
    assert any('certify=1 test=0 pair=0 candidate=1 noise=0' in x for x in labels)
    record = [c[1] for c in node.calls if c[0] == 'announce'][0]
    assert record['training_episodes'] == stream.schedule.plan.count('train') == 8
    assert node.deployment.rule is stream.schedule.rule


def test_pnac_ps_needs_its_budget():
    node = _Node(budget=None)
    with pytest.raises(ValueError, match='pnac-ps needs the episodes parameter'):
        SearchStream(node, node.theta0)


def test_an_episode_whose_steps_ran_other_gains_or_lost_a_state_is_not_told():
    node = _Node()
    stream = SearchStream(node, node.theta0)
    theta, _ = stream.gains(0)
    # the state before step 2 was at rest on the set-point: clamp(K e) = 0, not 0.5
    _episode(stream, 0, action=(2, [0.5, 0.0]))
    assert stream.told == 0 and stream.untold == 1
    assert any('step 2 ran an action other than clamp(K e) of its gains' in c[1]
               for c in node.calls if c[0] == 'log')
    again = node.gains()[-1]
    assert np.array_equal(again[2], theta)      # the same gains asked again
    _episode(stream, 1, skip=(2,))              # a state lost: its reward is not in the sum
    assert stream.told == 0 and stream.untold == 2
    assert any('the state before step 3 was not heard' in c[1] for c in node.calls
               if c[0] == 'log')
    _episode(stream, 2, action=(1, [1e-12, 0.0]))   # within rounding of K e: told
    assert stream.told == 1 and stream.untold == 2
    # a state published again is checked once, not as a lost one
    for t in (0, 1, 1, 2, 3):
        stream.take(StepRecord(3, t, -1.0, t == 3, False, False, t > 0, np.zeros(2),
                               np.zeros(7)))
    assert stream.told == 2 and stream.untold == 2
