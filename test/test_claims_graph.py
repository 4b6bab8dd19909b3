"""
README claims that had no test, through ROS nodes and processes.

The simulator's step_timeout and a resumed learner's gains; a learner joining mid-episode;
a refused checkpoint at the learner's start-up; `pnac bringup --respawn` of the
controller (real time and clock_period: test_realtime_graph.py; `pnac relearn`:
test_claims_relearn.py).
"""


import json
import os
from pathlib import Path
import signal
import time

from graph_helpers import CONFIG, GraphContext, learner_bench, plant_bench, Probe, Spinner
import numpy as np
from pnac_ros.cli import main
from pnac_ros.config import checkpoint
from pnac_ros.config.params import agent_config, load_parameters
from pnac_ros.config.regions import load_safe_region
from pnac_ros.config.tasks import get_task
from pnac_ros.core import NACAgent
from pnac_ros.nodes.controller import ControllerNode
from pnac_ros.nodes.learner import LearnerNode
from pnac_ros.nodes.simulator import SimulatorNode
from pnac_ros.sims import make_env
from pnac_ros.wire import messages, qos
from processes import Bringup
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from test_claims_core import _foreign_run, _train


WAITING = "a /pnac/step message (the simulator's writer has matched this reader)"


class SetupError(RuntimeError):
    """A precondition of a test did not hold (not the claim under test: never an xfail)."""


def _fields(items, **want):
    """Return the values of tagged messages whose tag fields include `want`."""
    return [v for f, v in items if all(f.get(k) == x for k, x in want.items())]


class StepLog(Node):
    """Record every /pnac/step state (decoded, in arrival order) and every /clock stamp."""

    def __init__(self, name, n_actions, **kwargs):
        super().__init__(name, **kwargs)
        self.decoder = messages.StepDecoder(n_actions)
        self.records, self.clocks = [], []
        self.create_subscription(JointState, 'pnac/step', self._on_step, qos.STEP)
        self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)

    def _on_step(self, msg):
        self.records.append(self.decoder.decode(msg))

    def _on_clock(self, msg):
        self.clocks.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    def latest(self):
        """Return (episode, step) of the latest state, (-1, -1) before any."""
        return (self.records[-1].episode, self.records[-1].step) if self.records else (-1, -1)


class TimedSimulator(SimulatorNode):
    """The simulator node, noting (monotonic) when each episode begins and ends."""

    def __init__(self, **kwargs):
        self.begins, self.finals, self.finished_at = [], [], None
        super().__init__(**kwargs)

    def _begin(self):
        self.begins.append(time.monotonic())
        super()._begin()

    def _publish(self, obs, reward, flags, action):
        if flags[0] or flags[1]:                # before the wait's deadline is set
            self.finals.append(time.monotonic())
        super()._publish(obs, reward, flags, action)

    def finish(self, code):
        """Note the time, then finish."""
        if self.finished_at is None:
            self.finished_at = time.monotonic()
        super().finish(code)


# -- the simulator's step_timeout and a resumed learner's gains ----------------------------

@pytest.mark.timeout(120)
def test_step_timeout_goes_on_with_the_applied_gains_and_resumed_gains_end_the_wait(
        ros_domain):
    region, theta0 = load_safe_region('arm_safe_region.yaml')
    theta_a, theta_b = region.interior_point(), 0.5 * (theta0 + region.interior_point())
    assert region.contains(theta_a) and region.contains(theta_b)
    assert not np.array_equal(theta_a, theta_b) and not np.array_equal(theta_a, theta0)
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        bench = plant_bench(context, TimedSimulator, episodes=3, step_timeout=30.0,
                            diagnostics_period=0.1)
        controller, sim, probe, gains, spinner = (bench.controller, bench.sim, bench.probe,
                                                  bench.gains, bench.spinner)
        try:
            gains.publish(messages.array_message(theta_a, 'gains episode=0'))
            spinner.wait_for(lambda: sim.phase == 'gains' and sim.episode == 1, 30,
                             'the end of episode 0 (30 s step_timeout)')
            # a learner restarted from an older checkpoint: gains of episode 0, resumed=1
            assert sim.set_parameters([Parameter('step_timeout', value=2.0)])[0].successful
            gains.publish(messages.array_message(theta_b, 'gains episode=0 resumed=1'))
            spinner.wait_for(lambda: len(sim.begins) == 2, 15, 'episode 1 to begin')
            assert sim.learner_timeouts == 0        # the resumed gains ended the wait at once
            # then no learner at all: each later episode starts after step_timeout (2 s)
            spinner.wait_for(lambda: sim.exit_code is not None, 30, 'the run to end')
            spinner.wait_for(lambda: any(
                n == 'pnac_ros/simulator' and v.get('episodes started without new gains') == '2'
                for n, _, _, v in probe.diagnostics), 10, "the simulator's diagnostics")
        finally:
            spinner.close()
    assert sim.exit_code == 0 and sim.episode == 3 and len(sim.begins) == 3
    assert sim.learner_timeouts == 2 and len(sim.finals) == 3
    assert sim.begins[2] - sim.finals[1] >= 2.0       # waited the whole step_timeout
    assert sim.finished_at - sim.finals[2] >= 2.0
    assert controller.theta.tolist() == theta_b.tolist()    # episode 2 ran on these gains
    fields, values = probe.applied[-1]                      # and none was applied after
    assert values == theta_b.tolist() and fields.get('resumed') == 1


# -- a learner that joins in the middle of an episode --------------------------------------

def _synthetic_episode(rng, episode, steps, n_actions, n_obs, start=0):
    """Return the /pnac/step records (as tuples) of one truncated episode, from `start`."""
    out = []
    for t in range(steps + 1):
        action = rng.normal(size=n_actions) if t else np.zeros(n_actions)
        obs = 0.1 * rng.normal(size=n_obs)
        out.append((episode, t, -float(obs @ obs) if t else 0.0,
                    (False, t == steps, False, t > 0), action, obs))
    return out[start:]


def _learn_explicitly(agent, spec, records):
    """One whole episode as pnac_ros.experiment.trial makes the calls (not transitions.py)."""
    agent.begin_episode()
    for t in range(len(records) - 1):
        obs, nxt = records[t][5], records[t + 1]
        a, r, obs2 = nxt[4], nxt[2], nxt[5]
        args = (spec.baseline_features(obs), spec.features(obs), a, r,
                spec.baseline_features(obs2), spec.features(obs2))
        if t + 2 == len(records):           # truncated: no action for the last state
            agent.observe(*args, None, done=False)
        else:
            agent.observe(*args, records[t + 2][4], done=False)
    agent.end_episode()


@pytest.mark.timeout(90)
def test_a_learner_joining_mid_episode_learns_from_the_next_episode(ros_domain, tmp_path):
    p = load_parameters('ubot.yaml')
    spec = get_task('ubot')
    env = make_env(spec)
    n_obs = env.observation_space.shape[0]
    env.close()
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    reference = NACAgent(spec.make_policy(p['sigma']),
                         theta0, spec.n_baseline, agent_config(p), region.A, region.b)
    rng = np.random.default_rng(11)
    _learn_explicitly(reference, spec, _synthetic_episode(rng, 0, 40, spec.n_actions, n_obs))
    saved = reference.theta
    assert saved.tolist() != theta0.tolist()            # the checkpoint holds learned gains
    path = tmp_path / 'learner_checkpoint.npz'
    checkpoint.save(path, reference, p, region, next_episode=1)
    before = path.read_bytes()
    joined = _synthetic_episode(rng, 1, 40, spec.n_actions, n_obs, start=8)   # steps 8..40
    full = _synthetic_episode(rng, 2, 40, spec.n_actions, n_obs)
    _learn_explicitly(reference, spec, full)            # what learning from episode 2 gives
    assert reference.theta.tolist() != saved.tolist()
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bench = learner_bench(context, spec.n_actions, n_obs, checkpoint_file=str(path))
        learner, probe, player, spinner = bench.learner, bench.probe, bench.player, bench.spinner
        steps = player.pub

        learner.first.RESUME_WAIT = 120.0       # its first gains wait for the first state
        try:
            spinner.wait_for(lambda: steps.get_subscription_count() >= 3
                             and learner.agent is not None and learner.first.waiting_for(
                                 time.monotonic()) == [WAITING], 20,
                             'the learner, controller and probe to read /pnac/step')
            player.play(joined)
            spinner.wait_for(lambda: _fields(probe.gains, episode=1, resumed=1), 20,
                             'the resumed gains')
            spinner.wait_for(lambda: _fields(probe.gains, episode=2), 15,
                             'the answer to the final state of episode 1')
            assert learner.stream.skipped_steps == len(joined)
            assert learner.agent.episode == 1 and learner.agent.steps == 40
            assert _fields(probe.gains, episode=2) == [saved.tolist()]   # nothing learned
            assert path.read_bytes() == before          # and no checkpoint of it
            player.play(full)
            spinner.wait_for(lambda: _fields(probe.gains, episode=3), 15,
                             'the gains after episode 2')
        finally:
            spinner.close()
    assert _fields(probe.gains, episode=1, resumed=1) == [saved.tolist()]
    assert _fields(probe.gains, episode=3) == [reference.theta.tolist()]     # exactly
    assert learner.agent.episode == 2 and learner.aborted == 0
    with np.load(path) as data:
        assert int(data['next_episode']) == 3 and int(data['episode']) == 2


# -- a checkpoint refused at the learner's start-up ----------------------------------------

@pytest.mark.timeout(60)
@pytest.mark.parametrize('kind, field', [('task', 'meta.task'), ('trial', 'meta.trial'),
                                         ('A', 'meta.A'), ('b', 'meta.b')])
def test_the_learner_node_fails_at_start_up_on_a_foreign_checkpoint(ros_domain, tmp_path,
                                                                    kind, field):
    p, region, agent = _foreign_run(kind, tmp_path)
    _train(agent, p, 2, seed=5)
    path = tmp_path / 'learner_checkpoint.npz'
    checkpoint.save(path, agent, p, region, next_episode=2)
    before = path.read_bytes()
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        controller = ControllerNode(context=context)
        learner = LearnerNode(context=context, parameter_overrides=[
            Parameter('checkpoint_file', value=str(path))])
        probe = Probe(context=context)
        spinner = Spinner(context, [controller, learner, probe])
        try:
            spinner.wait_for(lambda: learner.exit_code is not None, 30, 'the learner to stop')
        finally:
            spinner.close()
    assert learner.exit_code == 1
    assert learner.message.startswith(f'{path}: {field} is ') and 'another run' in \
        learner.message, learner.message
    assert learner.writer.published == 0 and probe.gains == []
    assert path.read_bytes() == before


@pytest.mark.timeout(90)
def test_the_learner_process_exits_non_zero_naming_the_refused_field(
        ros_domain, ros_env, tmp_path):
    p, region, agent = _foreign_run('trial', tmp_path)
    _train(agent, p, 2, seed=5)
    path = tmp_path / 'learner_checkpoint.npz'
    checkpoint.save(path, agent, p, region, next_episode=2)
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        controller = ControllerNode(context=context)
        spinner = Spinner(context, [controller])
        learner = Bringup(['--ros-args', '--params-file', str(CONFIG / 'ubot.yaml'), '-p',
                           f'checkpoint_file:={path}'], ros_env, module='pnac_ros.nodes.learner')
        try:
            code = learner.wait(60)
        finally:
            if learner.process.poll() is None:
                learner.process.kill()
            spinner.close()
    assert code == 1, '\n'.join(learner.lines)
    assert any(f'{path}: meta.trial is ' in x and "this run has '0'" in x
               for x in learner.lines), '\n'.join(learner.lines)


# -- pnac bringup --respawn of the controller ----------------------------------------------

def _started(run):
    """Return [(role, pid)] of every node bringup reported starting (respawns too)."""
    import re
    return [(m.group(1), int(m.group(2))) for m in (
        re.search(r'started (\w+) \(pid (\d+)\)', x) for x in list(run.lines)) if m]


def _end_nodes(run, env):
    """
    SIGKILL the node processes bringup reported starting that still run.

    Only while the pid still is such a node of this test's ROS domain (its command line
    and environment say so): a pid that ended and was reused is left alone.
    """
    domain = f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}'.encode()
    for role, pid in _started(run):
        try:
            cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
            environ = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
        except OSError:
            continue                                # gone
        if f'pnac_ros.nodes.{role}'.encode() in cmdline and domain in environ:
            try:
                os.kill(pid, signal.SIGKILL)        # a process this test started
            except ProcessLookupError:
                pass


def _wait(run, pattern, timeout):
    try:
        return run.wait_for(pattern, timeout)
    except AssertionError as exc:
        raise SetupError(str(exc)) from None


@pytest.mark.timeout(150)
def test_bringup_respawns_a_controller_killed_mid_episode_and_the_run_completes(
        ros_env, ros_context, tmp_path):
    out = tmp_path / 'run'
    watch = StepLog('watch', 1, context=ros_context)
    spinner = Spinner(ros_context, [watch])
    run = Bringup(['--task', 'ubot', '--episodes', '3', '--respawn', '1', '--out', str(out)],
                  ros_env)
    try:
        try:                # a 20 s uBot episode is 2000 states: step 200 is mid-episode
            spinner.wait_for(lambda: watch.records and watch.records[-1].step >= 200 and
                             not watch.records[-1].final, 45, 'a state past step 200')
        except AssertionError as exc:
            raise SetupError(f'{exc}:\n' + '\n'.join(run.lines)) from None
        first = dict(_started(run))['controller']
        os.kill(first, signal.SIGKILL)              # a process this test started
        _wait(run, r'respawned controller', 20)
        _wait(run, r'started controller \(pid (?!%d\))' % first, 5)
        code = run.wait(40)                         # step_timeout is 10 s
    finally:
        spinner.close()
        if run.process.poll() is None:
            run.process.kill()
        _end_nodes(run, ros_env)
    assert code == 0, '\n'.join(x for x in run.lines if x.startswith(
        ('bringup', 'controller', 'simulator')))
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'completed' and summary['episodes'] == 3
    assert summary['all_applied_inside_region'] and summary['all_published_inside_region']
    assert main(['audit', str(out / 'run.mcap')]) == 0
    # The simulator repeated the state whose command the killed controller owed.
    assert any('a new /pnac/command publisher' in x and 'published again' in x
               for x in run.lines if x.startswith('simulator'))
    assert summary['record_check']['passed']
    # The respawned controller restored the gains its predecessor applied (state_file) and
    # took the learner's latched gains again without counting them foreign.
    restored = [x for x in run.lines if x.startswith('controller') and
                'restored the gains applied before the restart' in x]
    assert len(restored) == 1, '\n'.join(run.lines)
    assert summary['foreign_gain_messages'] == 0
    saved = json.loads((out / 'controller_state.json').read_text())
    assert saved['gains'] == summary['applied_gains'][-1]
