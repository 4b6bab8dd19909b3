"""
The learner node: projected natural actor-critic (NACAgent) driven by the /pnac/step stream alone.

The stream becomes agent calls in pnac_ros.wire.transitions.TransitionLearner (exactly the
calls of pnac_ros.experiment.trial, in the same order; `pnac relearn` repeats them from a
bag). The gains go out on /pnac/gains (tag ``episode=k``: after k episodes) at startup and
after every episode; with pnac and pnac-e only gains inside the safe region are ever
published (pnac_ros.wire.transitions.publishable). With pnac-ps the node explores in
parameter space instead (pnac_ros.nodes.param_learning): every plant episode runs fixed,
noise-free gains of its schedule, all inside the region. The
exploration sigma is the run's: the ``sigma`` parameter, which the controller reads too
(the /** section of a parameter file); only when it is not given, and authentication is
off, is it read from the controller's parameter service at startup (``controller_node``,
unauthenticated, a warning says so). While bringup holds the run
(``/pnac/hold``: a respawned recorder is joining) new gains wait and go out on release.
The deployed gains, their tests and /pnac/deployment: pnac_ros.nodes.deployment (test
episodes are not fed to the TransitionLearner; the checkpoint keeps theta_D).
"""

from collections import deque
import sys
import time

import numpy as np
from pnac_ros.config.params import agent_config
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.run_config import load_region
from pnac_ros.config.start_epoch import next_epoch
from pnac_ros.core import as_schedule, NACAgent
from pnac_ros.nodes import learner_checkpoint
from pnac_ros.nodes.at_stop import at_stop
from pnac_ros.nodes.deployment import GraphDeployment
from pnac_ros.nodes.diagnostics import Reporter
from pnac_ros.nodes.first_gains import FirstGains
from pnac_ros.nodes.gains_writer import GainsWriter
from pnac_ros.nodes.gate import node_key
from pnac_ros.nodes.learner_sigma import SigmaSource
from pnac_ros.nodes.learner_status import diagnose
from pnac_ros.nodes.loop_guard import LoopGuard
from pnac_ros.nodes.operator_commands import Operator
from pnac_ros.nodes.param_learning import SearchStream
from pnac_ros.nodes.parameters import declare_parameters, use_sim_time_by_default
from pnac_ros.nodes.runner import GraphNode, run_node, STOP_REQUESTED
from pnac_ros.wire import messages, qos
from pnac_ros.wire.serialized import SerializedStepDecoder
from pnac_ros.wire.transitions import publishable, TransitionLearner
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['LearnerNode', 'main']

_STEP_SIZES = ('actor_alpha', 'actor_alpha_tau', 'critic_alpha', 'critic_alpha_tau')


class LearnerNode(GraphNode):
    """Learn the PD gains with PNAC from /pnac/step; publish them on /pnac/gains."""

    ROLE = 'learner'

    def __init__(self, **kwargs):
        super().__init__('learner', **kwargs)
        self.p = p = declare_parameters(self, self.ROLE, self._on_parameter)
        if p['update_every'] != 0:
            self.get_logger().warning(
                f'update_every {p["update_every"]}: gains from an update in the middle of an '
                'episode reach the controller a few steps late (lock-step equals the '
                "in-process loop only when every update falls on an episode's last step)")
        use_sim_time_by_default(self)
        self.spec, self.region, self.theta0 = load_region(p)
        self.agent = self.stream = self.search = self.sigma = self.last_key = None
        self.decoder = SerializedStepDecoder(self.spec.n_actions, p['fast_cdr'])
        self.steps = self.refused = self.dropped = self.rejected = self.repeated = 0
        self.reported_rejections, self.numerics_level = 0, 'OK'
        self.key = node_key(self, 'the gains go out without a code, any state is learned',
                            self.spec, self.region)
        self.guard = LoopGuard(self, self.key)
        self.aborted, self.last_problem, self.resumed = 0, '', False   # resumed: _start
        self.step_sizes_changed, self.message = False, 'waiting for the controller'
        epoch = next_epoch(p['checkpoint_file']) if p['checkpoint_file'] else None
        self.writer = GainsWriter(self, self.key, self._problem,     # epoch: config.start_epoch
                                  stopping=STOP_REQUESTED.is_set, epoch=epoch,
                                  guard=self.guard, recorder='recorder' in p['gains_readers'])
        self.gains_pub = self.writer.pub
        self.operator = Operator(self)
        budget = p['episodes'] if 'episodes' in (getattr(self, '_parameter_overrides', {})
                                                 or {}) else None
        self.deployment = GraphDeployment(self, self.theta0, budget)
        planned, text = self.deployment.plan_text()
        (self.get_logger().info if planned else self.get_logger().warning)(text)
        self.create_subscription(Float64MultiArray, 'pnac/hold', self._on_hold, qos.LATCHED)
        self.step_sub = self.create_subscription(JointState, 'pnac/step', self._on_step,
                                                 qos.STEP, raw=True)    # its bytes: below
        self.deadline = time.monotonic() + p['start_timeout']
        self.first, self.pending = FirstGains(self), deque(maxlen=qos.DEEP)
        self.sigma_source = SigmaSource(self, self._start, self._fail)
        self.reporter = Reporter(self, self._diagnose, p['diagnostics_period'], p['task'])

    # -- startup: the sigma (SigmaSource), then the agent and the initial gains -------
    def _start(self, sigma, source):
        """Build the agent for exploration `sigma`, resume or publish the first gains."""
        self.sigma = sigma
        try:
            if self.p['algorithm'] == 'pnac-ps':     # parameter space: nodes.param_learning
                self.search = SearchStream(self, self.theta0)
                self.agent, self.stream = self.search.learner, self.search
            else:
                policy = self.spec.make_policy(self.sigma)
                self.agent = NACAgent(policy, self.theta0, self.spec.n_baseline,
                                      agent_config(self.p), self.region.A, self.region.b)
                self.stream = TransitionLearner(self.agent, self.spec, self._begin_episode)
        except (ValueError, ConfigError) as exc:
            return self._fail(f'cannot build the agent: {exc}')
        self.message = 'learning'
        self.get_logger().info(f'{self.p["algorithm"]} on {self.p["task"]}, sigma '
                               f'{self.sigma:g} (from {source})')
        try:
            episode = learner_checkpoint.resume(self)
        except (ConfigError, ValueError) as exc:
            return self._fail(str(exc))
        resumed = episode is not None
        label = messages.tag('gains', episode=episode, resumed=1) if resumed else \
            messages.tag('gains', episode=0)
        # The first gains wait for the gains readers and, after a resume, for a state
        # (pnac_ros.nodes.first_gains).
        self.resumed = resumed
        self.first.start(label, resumed, self._publish_first)

    def _publish_first(self, label):
        if self.search is None:
            self.publish_gains(label)
        else:                               # the schedule's gains for that episode
            theta, label = self.search.gains(**messages.parse_label(label)[1])
            self.publish_gains(label, theta)
            self.search.started_before(self.pending)
        self.deployment.publish()
        while self.pending:                 # the states heard before, in order
            self._take(self.pending.popleft())

    def _fail(self, message):
        self.get_logger().error(message)
        self.message = message
        self.finish(1)
        self.reporter.report()

    def _on_parameter(self, name, value):
        if name == 'diagnostics_period':
            self.reporter.set_period(value)
        elif name in _STEP_SIZES:
            self.step_sizes_changed = True      # applied when the next episode begins

    def _begin_episode(self):
        """Apply step sizes changed while the last episode ran (runtime parameters)."""
        if not self.step_sizes_changed:
            return
        config = agent_config(self.p)
        actor, critic = (as_schedule(config.actor_alpha, 'alpha'),
                         as_schedule(config.critic_alpha, 'alpha'))
        self.agent.set_step_sizes(actor, critic)
        self.step_sizes_changed = False
        self.get_logger().info(f'step sizes now actor {actor}, critic {critic}')

    # -- the transition stream -------------------------------------------------------------
    def _on_step(self, msg):
        if self.exit_code is not None:
            self.dropped += 1
            return
        try:
            rec = self.decoder.decode(msg)
        except ValueError as exc:           # not a step record (another publisher?): ignore
            self.rejected += 1
            self._problem(f'rejected a /pnac/step message: {exc}')
            return
        if not self.guard.state(self.decoder.frame_id, self.decoder.values, rec.episode,
                                rec.step):
            return                          # foreign: never learned from (counted)
        if (rec.episode, rec.step) == self.last_key:
            self.repeated += 1              # published again (a lost sample, a new reader)
            return
        self.last_key, self.first.heard = (rec.episode, rec.step), True
        if self.first.out:
            return self._take(rec)
        self.dropped += len(self.pending) == self.pending.maxlen
        self.pending.append(rec)            # learned once the first gains are out
        self.first.try_now()

    def _take(self, rec):
        """Learn from, or account, the authenticated state `rec` (after the first gains)."""
        if self.operator.frozen:            # no learning; every episode end is answered
            self.deployment.abandon('learning frozen')
            if rec.final:       # pnac-ps: the gains in effect, not the search's mean
                self.publish_gains(messages.tag('gains', episode=rec.episode + 1, frozen=1),
                                   None if self.search is None else self.writer.last)
            return
        if self.deployment.owns(rec):       # a test episode: its return, no learning
            decided = self.deployment.observe(rec)
            if (decided or rec.final) and self.p['checkpoint_file']:
                self.save(rec.episode + 1)
            if rec.final:
                self._answer(rec.episode + 1, messages.tag('gains', episode=rec.episode + 1))
            return
        self.steps += 1
        try:
            if self.search is not None:
                self.search.take(rec)
            else:
                self._learn(rec)
        except (ValueError, RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
            # A broken stream or a numerical fault: drop the episode, keep the last gains.
            self.stream.abort()
            self.aborted += 1
            self._problem(f'episode {rec.episode} dropped at step {rec.step}: {exc}; '
                          'the published gains stay')

    def _problem(self, message):
        self.last_problem = message
        self.log_throttled('error', message, 5.0)
        self.reporter.report()

    def _learn(self, rec):
        numerics = self.agent.numerics
        before = numerics.rejected_transitions + numerics.rejected_updates
        label = self.stream.feed(rec)
        if numerics.rejected_transitions + numerics.rejected_updates > before:
            self.log_throttled('warning', 'rejected by the learner numerics: '
                               f'{numerics.last_reason}', 5.0)
            if numerics.level != self.numerics_level:   # reported at once: WARN, ERROR
                self.numerics_level = numerics.level
                self.reporter.report()
        if label is None:
            return
        if rec.final and self.stream.skipping:
            self.get_logger().info(f'episode {rec.episode} (joined mid-episode): not '
                                   f'learned from; gains {self.agent.theta.tolist()}')
        elif rec.final:
            update = self.stream.last_update
            self.get_logger().info(
                f'episode {rec.episode}: return {self.agent.returns[-1]:.4f}, '
                f'{update.status if update is not None else "no update"}, gains '
                f'{self.agent.theta.tolist()}')
            if self.p['checkpoint_file']:       # saved before the gains go out
                self.save(rec.episode + 1)
        if rec.final:
            self._answer(rec.episode + 1, label)
        else:
            self.publish_gains(label)

    def save(self, next_episode):
        """Write the checkpoint: the next gains are for plant episode next_episode."""
        learner_checkpoint.save(self, next_episode)

    def _answer(self, episode, label):
        """Publish the gains of plant episode `episode`: a test's, else the learner's."""
        theta, label = self.deployment.gains_for(episode, self.agent.theta, label)
        self.publish_gains(label, theta)

    def _on_hold(self, msg):
        held = self.guard.hold(msg)
        if held is not None:
            self.writer.hold(held)

    def publish_gains(self, label, theta=None):
        theta = self.agent.theta if theta is None else theta
        if self.search is not None and 'noise=' not in label:
            label += ' noise=0'             # pnac-ps: the commands never carry noise
        if not publishable(self.region, self.p['algorithm'], theta):
            self.refused += 1
            self.message = f'refused to publish gains outside the safe region: {theta}'
            self.get_logger().error(self.message)
            self.reporter.report()
            if self.search is not None:
                self.search.unsent()
            return
        if not self.region.contains(theta):
            self.get_logger().warning(f'nac: gains outside the safe region {theta.tolist()}')
        self.writer.publish(theta, label)

    def _diagnose(self):
        return diagnose(self)

    # Within bringup's 10 s between SIGINT and SIGTERM: a recorder taking a flood of foreign
    # gains on a loaded machine was seconds behind and lost the last gains after 1 s.
    FLUSH_SECONDS = 8.0

    def destroy_node(self):
        """Let every reader have the last gains (bounded), then destroy the node."""
        def flush():
            self.deployment.flush(2.0)
            if not self.writer.flush(self.FLUSH_SECONDS):
                self.get_logger().error('the last gains were not acknowledged by every '
                                        f'reader of /pnac/gains within {self.FLUSH_SECONDS:g} s')
        at_stop(self, 'flushing the last gains', flush)
        super().destroy_node()


def main(args=None):
    """Run the learner node (console script `learner`)."""
    return run_node(LearnerNode, args)


if __name__ == '__main__':
    sys.exit(main())
