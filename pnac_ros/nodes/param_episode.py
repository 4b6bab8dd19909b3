"""
One tuning episode on a running controller: its trajectory, the states, the task's cost.

The episode's trajectory (pnac_ros.config.trajectory.episode_points) starts ``lead``
seconds after the newest state heard (the states' stamps are the plant's clock, sim time or
the robot's), so it reaches the controller before it starts. The return is the sum of the
task's declared reward (pnac_ros.config.task_file.JointTask.reward) over the states stamped
in the tracking window, each against the trajectory's sample at its stamp, with the
efforts the states report; a window holding fewer states than the task's steps (a state
lost) is an EpisodeError, not a return.

With ``task.reward.topic`` (std_msgs/Float64, the reward of one control step, from the
user's node; read best effort, so any writer matches) the return is instead the mean of
the rewards handled while the window's states are (from the first state stamped in the
window to the first stamped after it: no clock is compared, so a reward node on the
robot's clock or the wall clock both work), times the task's steps: the sum of one reward
per control step, whatever the topic's rate. A reward's latency, or a backlog of rewards
behind the states, shifts its window by that much. ``ready()`` waits for a writer of the
topic; a window with no reward, or with a non-finite one, is an EpisodeError.
"""

import time

import numpy as np
from pnac_ros.config.trajectory import episode_points, sample
from pnac_ros.nodes.runner import STOP_REQUESTED
from pnac_ros.wire import messages, qos
from pnac_ros.wire.trajectories import trajectory_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

__all__ = ['EpisodeError', 'EpisodeRunner']


class EpisodeError(RuntimeError):
    """An episode that gave no return (module docstring)."""


class EpisodeRunner:
    """Send an episode's trajectory and sum its cost from the states (module docstring)."""

    def __init__(self, node, task, tune, executor):
        self.node, self.task, self.tune, self.executor = node, task, tune, executor
        self.points, self.window = episode_points(task.setpoints, task.switch_times,
                                                  task.duration, tune.approach, tune.settle,
                                                  tune.ramp)
        self.trajectories = node.create_publisher(JointTrajectory, tune.trajectory_topic,
                                                  qos.REQUESTS)
        node.create_subscription(JointState, tune.state_topic, self._on_state, qos.STATE)
        self.latest, self.heard = None, 0
        self.collected = []             # (stamp ns, q, qdot, effort) from the window's start
        self.collect_from = self.collect_until = None
        self.rewards, self.rewards_open = [], False     # the rewards heard in the window
        if task.reward_topic:
            node.create_subscription(Float64, task.reward_topic, self._on_reward, qos.REWARDS)

    def _on_reward(self, msg):
        if self.rewards_open:
            self.rewards.append(float(msg.data))

    def _on_state(self, msg):
        names = list(msg.name)
        try:
            idx = [names.index(j) for j in self.task.joints]
        except ValueError:
            return                      # a state of other joints
        stamp = messages.stamp_ns(msg.header.stamp)
        self.latest, self.heard = stamp, self.heard + 1
        if self.collect_from is not None and stamp >= self.collect_from:
            self.rewards_open = stamp < self.collect_until
            effort = np.asarray(msg.effort, dtype=float)
            self.collected.append((stamp, np.asarray(msg.position, dtype=float)[idx],
                                   np.asarray(msg.velocity, dtype=float)[idx],
                                   effort[idx] if effort.size == len(names) else
                                   np.zeros(len(idx))))

    def _spin_until(self, done, seconds, what):
        """Spin until done() (True) or the wall-clock budget ends (EpisodeError)."""
        end = time.monotonic() + seconds
        while not done():
            if STOP_REQUESTED.is_set():
                raise EpisodeError('stop requested')
            left = end - time.monotonic()
            if left <= 0:
                raise EpisodeError(f'{what} within {seconds:.3g} s')
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def ready(self):
        """Wait (bounded) for a state and for the controller's trajectory reader."""
        self._spin_until(lambda: self.latest is not None
                         and self.trajectories.get_subscription_count() > 0,
                         self.tune.timeout, f'no state on {self.tune.state_topic} or no reader '
                         f'of {self.tune.trajectory_topic}')
        topic = self.task.reward_topic
        if topic:
            self._spin_until(lambda: self.node.count_publishers(topic) > 0, self.tune.timeout,
                             f'no writer of the reward topic {topic}')

    def run(self, budget):
        """Run one episode with the gains in force; return (return, states summed)."""
        heard = self.heard
        self._spin_until(lambda: self.heard > heard, self.tune.timeout,
                         f'no new state on {self.tune.state_topic}')
        start = self.latest + int(round(self.tune.lead * 1e9))
        begin = start + int(round(self.window * 1e9))
        end = begin + int(round(self.task.duration * 1e9))
        self.collected, self.collect_from, self.collect_until = [], begin, end
        self.rewards = []           # (the gate is shut between episodes: run's finally)
        self.trajectories.publish(trajectory_message(self.task.joints, start, self.points))
        try:
            self._spin_until(lambda: self.latest >= end, budget,
                             'the episode did not end (states stopped)')
        finally:
            self.collect_from, self.rewards_open = None, False
        states = [s for s in self.collected if s[0] < end]
        if len(states) < self.task.steps:
            raise EpisodeError(f'{len(states)} states in the tracking window, '
                               f'{self.task.steps} expected (states lost)')
        if self.task.reward_topic:
            return self._reward_return(), len(states)
        total = 0.0
        for stamp, q, qd, effort in states:
            t = stamp * 1e-9
            r, _ = sample(start * 1e-9, self.points, t)
            obs = np.concatenate((q, qd, r, ((stamp - begin) * 1e-9 / self.task.duration,)))
            total += self.task.reward(obs, effort)
        return total, len(states)

    def _reward_return(self):
        """Return the mean reward heard in the window times the task's steps (module doc)."""
        topic, rewards = self.task.reward_topic, np.asarray(self.rewards, dtype=float)
        if rewards.size == 0:
            raise EpisodeError(f'no reward on {topic} while the tracking window ran')
        if not np.all(np.isfinite(rewards)):
            raise EpisodeError(f'a non-finite reward on {topic}: '
                               f'{float(rewards[~np.isfinite(rewards)][0])!r}')
        return float(rewards.mean()) * self.task.steps
