"""
The simulator node: the task's plant, sim time and the transition record.

Lock-step (default): publish state t (/clock, /joint_states, /pnac/step), step when the
command tagged with this episode and step arrives on /pnac/command, publish state t + 1.
After a final state it waits until /pnac/applied_gains answers the learner's gains after
that episode (tag ``episode=k+1``), then resets with episode_seed(seed, trial, k + 1). It
starts once the ``wait_for_nodes`` subscribe to /pnac/step, every /clock and /joint_states
reader the graph knows of is matched, the readers of the waited-for nodes have matched every
writer of those topics and of /pnac/command (pnac_ros.nodes.matches: a recorder misses none
of their first messages), the controller's command publisher is matched and the controller
has applied the learner's initial gains (``episode=0``); every wait is bounded
(start_timeout, step_timeout); a state whose command is state_repeat seconds late is
published again (a lost sample; the controller answers it with the same command). When no
answer to an episode comes within step_timeout (the learner is down) the next episode
starts with the gains the controller applies (a warning); gains of a restarted learner
(tag ``resumed=1``) end the wait at once; a /pnac/step reader that matches during the
wait gets the final state again (a respawned learner's proof of the match). While bringup
holds the run (``/pnac/hold``, [1] while a respawned recorder joins, tagged ``hold
seq=S``) no new episode starts. Real time (``real_time: true``): a wall-clock timer at
1 / dt steps with the latest command held.
"""

import sys
import time

import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.seeding import episode_seed
from pnac_ros.config.tasks import task_spec
from pnac_ros.nodes.at_stop import at_stop
from pnac_ros.nodes.delivery import wait_delivered
from pnac_ros.nodes.diagnostics import Reporter
from pnac_ros.nodes.gate import node_key
from pnac_ros.nodes.loop_guard import LoopGuard
from pnac_ros.nodes.parameters import declare_parameters
from pnac_ros.nodes.reward_input import RewardInput
from pnac_ros.nodes.runner import GraphNode, run_node
from pnac_ros.nodes.simulator_inputs import SimulatorInputs
from pnac_ros.nodes.simulator_status import SimulatorStatus
from pnac_ros.nodes.tick_schedule import TickSchedule
from pnac_ros.sims import make_env
from pnac_ros.wire import messages, qos
from pnac_ros.wire.loop_auth import sign_step, StateOrder
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['SimulatorNode', 'main']


class SimulatorNode(SimulatorInputs, SimulatorStatus, GraphNode):
    """Simulate the task; publish /clock, /joint_states and /pnac/step; apply commands."""

    ROLE = 'simulator'
    # clock_period -1 in lock-step: a /clock per control step would cost every node with
    # use_sim_time a message and a callback per step (bench/profile_lockstep.py).
    LOCKSTEP_CLOCK_PERIOD = 0.1

    def __init__(self, **kwargs):
        super().__init__('simulator', **kwargs)
        self.p = p = declare_parameters(self, self.ROLE, self._on_parameter)
        self.matches.wanted = set(p['wait_for_nodes'])     # the only reports it reads
        self.apply_scheduling(p)
        self.clock_ns = self._clock_ns(p)     # checked before the simulator starts
        self.spec = task_spec(p)
        self.env = make_env(self.spec)
        self.dt_ns = int(round(self.env.params.dt * 1e9))
        n_obs = self.env.observation_space.shape[0]
        self.steps = messages.StepEncoder(messages.step_names(self.spec.n_actions, n_obs),
                                          p['task'])
        self.key = node_key(self, 'any node on the domain can command the plant')
        self.guard, self.command_order = LoopGuard(self, self.key), StateOrder()
        self.joints = messages.JointStateEncoder(p['task'], self.spec.joint_names)
        self.clock_msg = ClockMsg()
        self.next_clock = 0
        self.phase, self.episode, self.t, self.sim_steps = 'starting', 0, 0, 0
        self.applied_episode, self.stray, self.learner_timeouts = -1, 0, 0
        self.command_writers = self.step_readers = self.repeated = 0
        self.repeat_for = None      # the state published again, until its command comes
        self.reader_joined = False  # a /pnac/step reader matched since the last tick
        self.sent_at = None         # when the state whose command is due went out (lock-step)
        self.ep_return, self.returns, self.falls = 0.0, [], 0
        self.hold = np.zeros(self.spec.n_actions)
        self.need_reset, self.message = False, 'waiting for the other nodes'
        self.deadline = time.monotonic() + p['start_timeout']
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', qos.STATE)
        self.step_pub = self.create_publisher(JointState, 'pnac/step', qos.STEP,
                                              event_callbacks=PublisherEventCallbacks(
                                                  matched=self._on_step_reader))
        self.command_sub = self.create_subscription(Float64MultiArray, self.spec.command_topic,
                                                    self._on_command, qos.COMMAND, raw=True)
        # Every answer is handled: a burst of answers (to a flood of gains with authentication
        # off) must not replace the one to the learner's gains in a one-sample queue.
        self.create_subscription(Float64MultiArray, 'pnac/applied_gains', self._on_applied,
                                 qos.LATCHED_LOG)
        if self.spec.reference_topic:       # a joint task's set-points from a topic
            self.create_subscription(JointState, self.spec.reference_topic,
                                     self._on_reference, qos.LATCHED_LOG)
        self.held = False
        self.create_subscription(Float64MultiArray, 'pnac/hold', self._on_hold, qos.LATCHED)
        self.rewards = (RewardInput(self, self.spec.reward_topic) if self.spec.reward_topic
                        else None)      # a joint task's rewards from the user's node
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=steady)
        self.schedule = TickSchedule(self.env.params.dt)     # real time: its late ticks
        self.tick_timer = (self.create_timer(self.env.params.dt, self._tick, clock=steady)
                           if p['real_time'] else None)
        self.reporter = Reporter(self, self._diagnose, p['diagnostics_period'], p['task'])
        self._wall0 = self._wall1 = None
        mode = 'real time' if p['real_time'] else 'lock-step'
        self.get_logger().info(f'{self.spec.name}: {p["episodes"]} episodes, {mode}, seed '
                               f'{p["seed"]}, trial {p["trial"]}')

    # -- startup and timeouts (what it waits for: SimulatorStatus) ----------------------
    def _watchdog(self):
        self._repeat_for_a_new_reader()
        if self.phase == 'starting':
            self.command_writers = self.command_sub.get_publisher_count()
            self.step_readers = self.step_pub.get_subscription_count()
            missing = self._missing()
            if not missing:
                self._wall0 = time.monotonic()
                if self.p['real_time']:         # the first state on a tick, like the rest:
                    self.phase, self.need_reset = 'running', True   # one period before 1
                else:
                    self._begin()
            elif time.monotonic() > self.deadline:
                self._fail(f'timed out after {self.p["start_timeout"]:g} s waiting for: '
                           + '; '.join(missing))
        elif self.phase == 'gains' and time.monotonic() > self.deadline and not (
                self.held and self.applied_episode >= self.episode):
            # The learner is down or slow: go on with the gains the controller applies now.
            self.learner_timeouts += 1
            self.get_logger().warning(f'{self.message} within {self.p["step_timeout"]:g} s: '
                                      'going on with the gains the controller applies now')
            self.applied_episode = max(self.applied_episode, self.episode)
            self._maybe_continue()
        elif self.phase == 'running' and not self.p['real_time']:
            self._repeat_for_a_new_controller()
            self._repeat_unanswered()
            if time.monotonic() > self.deadline:
                self._fail(f'timed out after {self.p["step_timeout"]:g} s: {self.message}')

    def _clock_ns(self, p):
        """Return the sim nanoseconds between /clock messages (clock_period; -1: by mode)."""
        period = p['clock_period']
        if -1.0 < period < 0.0:
            raise ConfigError(f'simulator: clock_period: {period} (give -1 for the default '
                              'of the mode, 0 for every control step, or a period in seconds)')
        if period < 0:
            period = 0.0 if p['real_time'] else self.LOCKSTEP_CLOCK_PERIOD
        return int(round(period * 1e9))

    def _fail(self, message):
        self.get_logger().error(message)
        self.phase, self.message = 'failed', message
        self.finish(1)
        self.reporter.report()

    def _on_parameter(self, name, value):
        if name == 'diagnostics_period':
            self.reporter.set_period(value)

    # -- the episode loop ------------------------------------------------------------------
    def _begin(self):
        obs, _ = self.env.reset(seed=episode_seed(self.p['seed'], self.p['trial'],
                                                  self.episode))
        self.t, self.ep_return, self.phase, self.need_reset = 0, 0.0, 'running', False
        self.hold = np.zeros(self.spec.n_actions)
        if self.rewards is not None:
            self._publish_joints(obs, first=True)
        self._publish(obs, 0.0, (False, False, False, False), self.hold)

    def _publish(self, obs, reward, flags, action):
        now = self.sim_steps * self.dt_ns
        stamp = messages.time_msg(now)
        # The record first: the controller works on it while /clock and /joint_states go out.
        self.step_pub.publish(sign_step(self.key, self.steps.encode(
            stamp, self.episode, self.t, reward, flags, action, obs)))
        if now >= self.next_clock:
            self.clock_msg.clock = stamp
            self.clock_pub.publish(self.clock_msg)
            self.next_clock = now + self.clock_ns
        if self.rewards is None and self.joint_pub.get_subscription_count():
            self._publish_joints(obs)                   # nobody listening: skip the work
        self.message = f'no /pnac/command for episode {self.episode} step {self.t}'
        self.sent_at = time.monotonic()
        self.deadline = self.sent_at + self.p['step_timeout']

    def _publish_joints(self, obs, first=False):
        """Publish /joint_states; with a reward topic, return its index for the reward."""
        self.joint_pub.publish(self.joints.encode(messages.time_msg(
            self.sim_steps * self.dt_ns), obs))
        return None if self.rewards is None else self.rewards.state_sent(first)

    def _tick(self):
        self.schedule.tick(count=self.phase == 'running')
        if self.phase != 'running':
            return
        if self.need_reset:         # an episode's first state: its next one a period later
            self._begin()
            self.tick_timer.reset()
            self.schedule.restart()
        else:
            self._advance(self.hold)

    def _advance(self, a):
        self.repeat_for = self.sent_at = None
        obs, r, terminated, truncated, info = self.env.step(a)
        self.t += 1
        self.sim_steps += 1
        flags = (terminated, truncated, bool(terminated and info.get('fell', False)), True)
        if self.rewards is None:
            return self._complete(obs, r, flags, a)
        index = self._publish_joints(obs)
        if self.p['real_time']:
            return self._complete(obs, r + self.rewards.latest, flags, a)
        self.message = (f'no reward on {self.rewards.topic} for episode {self.episode} step '
                        f'{self.t}')
        self.deadline = time.monotonic() + self.p['step_timeout']
        self.rewards.when_in(index, lambda reward: self._complete(obs, r + reward, flags, a))

    def _complete(self, obs, r, flags, a):
        """Publish state t with the reward r of the step that led to it; end an episode."""
        self.ep_return += r
        self._publish(obs, r, flags, a)
        terminated, truncated, fell, _ = flags
        if terminated or truncated:
            self.returns.append(self.ep_return)
            self.falls += fell
            self.get_logger().info(f'episode {self.episode}: return {self.ep_return:.4f}, '
                                   f'{self.t} steps{", fell" if fell else ""}')
            self.episode += 1
            if self.p['real_time'] and self.episode < self.p['episodes']:
                self.need_reset = True
                return
            self.phase = 'gains'
            self.message = (f'no /pnac/applied_gains with episode={self.episode} (the '
                            "controller's answer to the learner's gains after the episode)")
            self._maybe_continue()

    def _maybe_continue(self):
        if self.phase != 'gains' or self.applied_episode < self.episode:
            return
        if self.held and self.episode < self.p['episodes']:
            self.deadline = time.monotonic() + self.p['step_timeout']
            self.message = 'held by bringup (a recorder restarts)'
            return
        if self.episode >= self.p['episodes']:
            self.phase, self._wall1 = 'done', time.monotonic()
            self.finish(0)
            self.get_logger().info(f'done: {self.episode} episodes, {self.sim_steps} steps, '
                                   f'{self.falls} falls')
            self.reporter.report()
        else:
            self._begin()

    FINAL_ACK_SECONDS = 5.0     # the last states' delivery at the stop (bounded)

    def destroy_node(self):
        """Let every reader have the last states (bounded), close the simulator, destroy."""
        at_stop(self, 'delivering the last states',    # a lagging recorder: from its queue
                lambda: wait_delivered([self.step_pub, self.joint_pub, self.clock_pub],
                                       self.FINAL_ACK_SECONDS, self.get_logger()))
        if getattr(self, 'env', None) is not None:
            self.env.close()
        return super().destroy_node()


def main(args=None):
    """Run the simulator node (console script `simulator`)."""
    return run_node(SimulatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
