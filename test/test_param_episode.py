"""The tuner's episode (pnac_ros.nodes.param_episode) on a scripted stand-in node, no ROS."""

from types import SimpleNamespace

import numpy as np
from pnac_ros.config.regions import config_path
from pnac_ros.config.task_file import load_task_file
from pnac_ros.nodes.param_episode import EpisodeError, EpisodeRunner
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

DT = 10_000_000         # ns: the task's control period, one state per step


def _task(tmp_path):
    text = config_path('two_joint_jtc_task.yaml').read_text()
    cost = '  reward:\n    cost: {position_error: 1.0, velocity: 0.01, effort: 0.0001}\n'
    assert cost in text
    path = tmp_path / 'reward_task.yaml'
    path.write_text(text.replace(cost, '  reward: {topic: /test/reward}\n').replace(
        'safe_region: two_joint_safe_region.yaml',
        f'safe_region: {config_path("two_joint_safe_region.yaml")}'))
    return load_task_file(path)


class _Plant:
    """
    The node and executor the runner uses: each spin hands it one message, in order.

    A state every control period, each followed by its reward (``reward(stamp)``), with
    ``lag`` rewards still on their way: the reward of state k is handled after state k +
    lag (None: no reward node at all). The episode's trajectory is taken and ignored.
    """

    def __init__(self, reward, lag=0):
        self.subs, self.sent, self.reward, self.lag = {}, [], reward, lag
        self.t, self.queue, self.backlog = 0, [], []

    def create_publisher(self, msg_type, topic, qos):
        return SimpleNamespace(publish=self.sent.append, get_subscription_count=lambda: 1)

    def create_subscription(self, msg_type, topic, callback, qos):
        self.subs[topic] = callback

    def count_publishers(self, topic):
        return int(topic in self.subs and self.lag is not None)     # the reward node is up

    def spin_once(self, timeout_sec=None):
        if not self.queue:
            self.t += DT
            state = JointState(name=['joint_1', 'joint_2'], position=[0.0, 0.0],
                               velocity=[0.0, 0.0], effort=[0.0, 0.0])
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(self.t, 10 ** 9)
            self.backlog.append(Float64(data=self.reward(self.t)))
            self.queue.append(('/joint_states', state))
            if self.lag is not None and len(self.backlog) > self.lag:
                self.queue.append(('/test/reward', self.backlog.pop(0)))
        topic, msg = self.queue.pop(0)
        self.subs[topic](msg)


def _run(tmp_path, reward, lag=0):
    task = _task(tmp_path)
    plant = _Plant(reward, lag)
    runner = EpisodeRunner(plant, task, task.tune, plant)
    # the window is known once the trajectory went out (None before)
    plant.reward = lambda stamp: reward(stamp, runner.collect_from, runner.collect_until)
    runner.ready()
    ret, states = runner.run(budget=60.0)
    return task, ret, states


def _inside(stamp, begin, end):
    if begin is None:
        return -5.0             # before the trajectory went out
    return -1.0 if begin <= stamp < end else (-5.0 if stamp < begin else -9.0)


def test_the_return_is_the_mean_reward_of_the_window_times_its_steps(tmp_path):
    task, ret, states = _run(tmp_path, _inside)
    assert states == task.steps == 150
    assert ret == -1.0 * task.steps     # not one reward from before (-5) or after (-9)


def test_a_lagging_reward_stream_shifts_the_window_by_its_lag(tmp_path):
    # each reward handled two states late: the window takes the two before it (-5 each),
    # and misses its own last two
    task, ret, _ = _run(tmp_path, _inside, lag=2)
    assert ret == pytest.approx((2 * -5.0 + (task.steps - 2) * -1.0) / task.steps
                                * task.steps)


def test_a_window_without_a_reward_or_with_a_non_finite_one_gives_no_return(tmp_path):
    with pytest.raises(EpisodeError, match='no reward on /test/reward while the tracking'):
        _run(tmp_path, _inside, lag=10 ** 6)      # every reward still on its way
    nan = lambda stamp, begin, end: (float('nan') if begin is not None      # noqa: E731
                                     and stamp == begin + 3 * DT else -1.0)
    with pytest.raises(EpisodeError, match='a non-finite reward on /test/reward: nan'):
        _run(tmp_path, nan)
    assert np.isnan(nan(3 * DT, 0, 10 ** 12))


def test_without_a_writer_of_the_reward_topic_the_runner_is_not_ready(tmp_path):
    task = _task(tmp_path)
    plant = _Plant(lambda stamp: -1.0, lag=None)
    runner = EpisodeRunner(plant, task, task.tune, plant)
    with pytest.raises(EpisodeError, match='no writer of the reward topic /test/reward'):
        runner.ready()
