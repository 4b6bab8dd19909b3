"""
The parameter tuner node: safe parameter-space PNAC on a controller that is already running.

``ros2 run pnac_ros param_tuner --ros-args -p task_file:=F`` tunes the gains of the node
that the task file's ``tune:`` section names (pnac_ros.config.tune_target; a
joint_trajectory_controller, or pnac's plant node that behaves like one), without
replacing it and without noise in its commands: every episode runs fixed gains. The
episodes follow pnac_ros.core.param_schedule (parameter-space PNAC, pnac_ros.core.
param_space, with the certified deployment tests), ``episodes`` plant episodes in all. Per
episode: the gain vector is checked against the safe region (a vector outside it is never
sent), set in one atomic call and confirmed by reading it back (pnac_ros.nodes.
param_target), and the episode's trajectory runs (pnac_ros.nodes.param_episode).

Before the first episode the target's gains are read: they are the initial gains (the
baseline the deployment tests compare with) and must be inside the region, else nothing is
set. A setting that is refused, reads back different, or that the controller would skip,
and an episode that gives no return, end the run (exit 1) with the reason. Whenever the
run ends, finished, failed or stopped (SIGINT / SIGTERM), the deployed gains are set back
and confirmed; if the target is gone the tuner waits ``tune.timeout`` for it to return. The
deployed gains and each certificate go out on /pnac/deployment and
/pnac/deployment_certificate; ``summary_file`` gets the run's record.
"""

import json
import time
import traceback

import numpy as np
from pnac_ros.config.atomic_file import write_atomic
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.run_config import load_region
from pnac_ros.config.search_params import make_learner
from pnac_ros.config.seeding import action_rng
from pnac_ros.config.task_file import load_task_file
from pnac_ros.core.param_schedule import ParamSchedule
from pnac_ros.core.random_schedule import RandomSchedule
from pnac_ros.nodes.diagnostics import Reporter
from pnac_ros.nodes.param_episode import EpisodeError, EpisodeRunner
from pnac_ros.nodes.param_target import ParamTarget, TargetError
from pnac_ros.nodes.parameters import declare_parameters
from pnac_ros.nodes.runner import GraphNode, run_node
from pnac_ros.wire import messages, qos
from pnac_ros.wire.certificates import certificate_text, DEPLOYMENT_KIND
from std_msgs.msg import Float64MultiArray, String

__all__ = ['ParamTunerNode', 'main']


class ParamTunerNode(GraphNode):
    """Tune a running controller's gains through its ROS parameters (module docstring)."""

    ROLE = 'param_tuner'

    def __init__(self, **kwargs):
        super().__init__('param_tuner', **kwargs)
        self.p = p = declare_parameters(self, 'param_tuner')
        if not p['task_file']:
            raise ConfigError(f'{self.get_name()}: task_file: the tuner needs a task file')
        self.task = load_task_file(p['task_file'])
        if self.task.tune is None:
            raise ConfigError(f'{self.task.source}: task.tune: missing (the controller to '
                              'tune: node and parameters)')
        self.tune = self.task.tune
        _, self.region, self.region_theta0 = load_region(p)
        self.deployment = self.create_publisher(Float64MultiArray, '/pnac/deployment',
                                                qos.EVENTS)
        self.certificates = self.create_publisher(String, '/pnac/deployment_certificate',
                                                  qos.EVENTS)
        self.schedule, self.deployment_seq = None, 0
        self.record = {'task_file': self.task.source, 'target': self.tune.node,
                       'reward': self.task.reward_topic or 'the declared cost',
                       'parameters': list(self.tune.parameters), 'returns': [], 'gains': [],
                       'kinds': [], 'certificates': [], 'status': 'starting', 'error': ''}
        self.reporter = Reporter(self, self._diagnose, p['diagnostics_period'])

    def _diagnose(self):
        level = 'ERROR' if self.record['error'] else 'OK'
        return level, self.record['error'] or self.record['status'], {
            'episodes': len(self.record['returns']), 'target': self.tune.node}

    def drive(self, executor, stop):
        """Run the tuning episodes, then set the deployed gains back (module docstring)."""
        target = ParamTarget(self, self.tune, executor)
        runner = EpisodeRunner(self, self.task, self.tune, executor)
        log = self.get_logger()
        try:
            target.wait_for_services()
            runner.ready()
            if self.p['wait_for_recorder']:
                target.wait_for_readers(['recorder'], [runner.trajectories])
            initial = target.read()
            target.check_groups(initial)
            theta0 = np.array(target.vector(initial))
            self.record['initial_gains'] = theta0.tolist()
            if not self.region.contains(theta0):
                raise TargetError(f'{self.tune.node}: its gains now {theta0.tolist()} are '
                                  f'outside the safe region {self.region.source}: nothing set')
            if not np.array_equal(theta0, self.region_theta0):
                log.warning(f"the target runs {theta0.tolist()}, not the region file's "
                            'initial gains: its own are the baseline')
            # the gains it holds, set once more: a set that changes nothing proves that
            # sets work before any other is sent (and takes the recorder's first-event race)
            target.apply(theta0, 'initial', 0)
            self._start(theta0)
            self._episodes(target, runner, stop)
            self._evaluate(target, runner, stop, theta0)
            self.record['status'] = 'stopped' if stop() else 'completed'
        except (TargetError, EpisodeError) as exc:
            self._fail(str(exc), stop)
        except Exception:               # noqa: B902 - the episode logic failed: restore
            self._fail(traceback.format_exc(), stop)
        finally:
            self._restore(target)
            self._write_summary()

    def _start(self, theta0):
        p = self.p
        rng = action_rng(p['seed'], p['trial'])
        if p['tuner_search'] == 'random':
            self.schedule = RandomSchedule(self.region.A, self.region.b, theta0,
                                           p['episodes'], rng, delta=p['certify_delta'])
        else:
            self.schedule = ParamSchedule(
                make_learner(p, self.region, theta0), theta0, p['episodes'], rng,
                pairs=p['certify_pairs'], every=p['certify_every'],
                delta=p['certify_delta'], margin=p['certify_margin'],
                shrink=p['certify_shrink'])
        self.record['search'] = p['tuner_search']
        self._publish_deployment(None)
        self.record['status'] = 'running'

    def _budget(self, runner):
        """Return the wall seconds an episode may take: the timeout and 4x its sim time."""
        return self.tune.timeout + 4.0 * (self.tune.lead + runner.window + self.task.duration)

    def _episodes(self, target, runner, stop):
        budget = self._budget(runner)
        while not stop():
            asked = self.schedule.ask()
            if asked is None:
                return
            theta, kind = asked
            if not self.region.contains(theta):     # never sent; a bug of the schedule
                raise RuntimeError(f'gains outside the safe region asked: {theta.tolist()}')
            k = len(self.record['returns'])
            target.apply(theta, kind, k)
            ret, _ = runner.run(budget)
            cert = self.schedule.tell(ret)
            self.record['returns'].append(ret)
            self.record['gains'].append(theta.tolist())
            self.record['kinds'].append(kind)
            self.get_logger().info(f'episode {k + 1}/{self.p["episodes"]} ({kind}): return '
                                   f'{ret:.6g}')
            if cert is not None:
                self.record['certificates'].append(cert)
                self._publish_deployment(cert)

    def _evaluate(self, target, runner, stop, theta0):
        """Run the held-out pairs (initial, deployed gains); their returns to the record."""
        deployed, k = self.schedule.deployed, self.p['evaluate_episodes']
        if k == 0 or stop():
            return
        out = {'initial': [], 'deployed': [], 'pairs': k}
        if np.array_equal(deployed, theta0):
            self.record['evaluation'] = dict(out, improvement=0.0,
                                             note='the deployed gains are the initial gains')
            return
        budget = self._budget(runner)
        for i in range(k):
            for theta, side in ((theta0, 'initial'), (deployed, 'deployed')):
                if stop():
                    return
                target.apply(theta, 'evaluate', len(self.record['returns']) + i)
                out[side].append(runner.run(budget)[0])
        init, dep = float(np.mean(out['initial'])), float(np.mean(out['deployed']))
        if init == 0.0:         # a reward topic's returns can be 0: no relative figure
            self.record['evaluation'] = dict(out, improvement=None, difference=dep - init,
                                             note="the initial gains' mean return is 0")
            return
        self.record['evaluation'] = dict(out, improvement=(dep - init) / abs(init),
                                         difference=dep - init)

    def _publish_deployment(self, cert):
        """Publish the deployed gains (and a test's certificate: pnac_ros.wire.certificates)."""
        s = self.schedule
        self.deployment_seq += 1
        fields = {'tests': s.rule.tests}
        if cert is not None:
            fields.update(test=cert['test'], deployed=int(cert['deployed']),
                          episode=s.episodes)
        self.deployment.publish(messages.array_message(s.deployed, messages.tag(
            DEPLOYMENT_KIND, **fields, seq=self.deployment_seq)))
        if cert is not None:
            self.certificates.publish(String(data=certificate_text(dict(
                cert, deployed_gains=s.deployed.tolist(), seq=self.deployment_seq,
                noise=False))))

    def _fail(self, reason, stop):
        if stop() and reason.endswith('stop requested'):
            self.record['status'] = 'stopped'
            return
        self.record.update(status='failed', error=reason)
        self.get_logger().error(f'tuning stopped: {reason}')
        self.reporter.report()
        self.finish(1)

    def _restore(self, target):
        """Set the deployed gains back (the initial ones until a test deployed others)."""
        if self.schedule is not None:
            deployed = self.schedule.deployed
        elif target.seq > 0:            # the initial gains' set was sent, and failed
            deployed = np.array(self.record['initial_gains'])
        else:
            return                      # nothing was set
        self.record['deployed_gains'] = deployed.tolist()
        end = time.monotonic() + self.tune.timeout
        while True:
            try:
                target.apply(deployed, 'restore', len(self.record['returns']))
                self.record['restored'] = True
                self.get_logger().info(f'deployed gains set back: {deployed.tolist()}')
                return
            except TargetError as exc:
                if time.monotonic() >= end:
                    self.record['restored'] = False
                    self.record['error'] = self.record['error'] or str(exc)
                    self.get_logger().error(f'the deployed gains could not be set back: {exc}')
                    self.finish(1)
                    return
                target.client.wait_for_services(timeout_sec=1.0)

    def _write_summary(self):
        if self.p['summary_file']:
            if self.schedule is not None:
                self.record['search_statuses'] = self.schedule.statuses
            text = json.dumps(self.record, indent=1).encode()
            write_atomic(self.p['summary_file'], lambda f: f.write(text))


def main(args=None):
    """Run the parameter tuner (``ros2 run pnac_ros param_tuner``)."""
    return run_node(ParamTunerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
