"""The safety promise under faults: a killed learner, a silent plant, hostile publishers."""

import json
import os
import re
import signal
import time

from graph_helpers import CONFIG, graph_nodes, GraphContext, Probe, Spinner
import numpy as np
from pnac_ros.bags.reader import decode, read_bag
from pnac_ros.cli import main
from pnac_ros.config.regions import load_safe_region
from pnac_ros.config.run_config import load_region
from pnac_ros.config.tasks import get_task
from pnac_ros.nodes.controller import ControllerNode
from pnac_ros.sims import make_env
from pnac_ros.wire import messages, qos
from pnac_ros.wire.tags import seq_of
from processes import Bringup, Deadline, gone
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


def _arm_parameters_with(tmp_path, section):
    """Write config/arm.yaml plus `section` (YAML text) to a file of the test; return it."""
    path = tmp_path / 'arm.yaml'
    path.write_text((CONFIG / 'arm.yaml').read_text() + section)
    return path


def _uninterrupted_gains(bag, params, lost):
    """
    Return {k: gains after episodes 0..k-1} of one learner that never stopped.

    It reads the recorded /pnac/step stream (every transition the graph made) through the
    learner's own stream code, without the episodes in `lost`: what the killed and the
    resumed learner together should have computed, if the checkpoint kept everything.
    """
    from pnac_ros.core import NACAgent
    from pnac_ros.config.params import agent_config
    from pnac_ros.wire.transitions import TransitionLearner
    spec, region, theta0 = load_region(params)
    agent = NACAgent(spec.make_policy(params['sigma']), theta0, spec.n_baseline,
                     agent_config(params), region.A, region.b)
    stream, decoder = TransitionLearner(agent, spec), messages.StepDecoder(spec.n_actions)
    after = {0: agent.theta.tolist()}
    for m in bag.messages:
        if m.topic == '/pnac/step':
            rec = decoder.decode(decode(m))
            if rec.episode in lost:
                after[rec.episode + 1] = agent.theta.tolist()
            elif stream.feed(rec) is not None:
                after[rec.episode + 1] = agent.theta.tolist()
    return after


@pytest.mark.timeout(300)
def test_a_learner_killed_with_sigkill_resumes_from_its_checkpoint(ros_env, tmp_path, capsys):
    from pnac_ros.experiment.trial import run_trial
    from pnac_ros.config.params import load_parameters
    out = tmp_path / 'run'
    # The simulator waits for the resumed gains as long as the respawn takes (under load
    # longer than the default step_timeout of 10 s, then it would go on without them).
    # The learner's own resume, every episode learned (no deployment tests: their resume
    # is test_deployment_graph.py's).
    params_file = _arm_parameters_with(
        tmp_path, 'simulator:\n  ros__parameters:\n    step_timeout: 200.0\n')
    section = 'learner:\n  ros__parameters:\n'
    params_file.write_text(params_file.read_text().replace(
        section, section + '    certify_pairs: 0\n'))
    params = load_parameters(params_file)
    assert params['update_episodes'] == 5 and params['update_every'] == 0
    budget = Deadline(240)
    with Bringup(['--task', 'arm', '--episodes', '30', '--respawn', '1', '--params',
                  str(params_file), '--out', str(out)], ros_env) as run:
        # after the first actor step (episode 4) and inside the next block of five
        run.wait_for(r'episode 7/30', budget.left())
        first = run.pids()['learner']
        os.kill(first, signal.SIGKILL)              # a process this test started
        run.wait_for(r'respawned learner', budget.left())
        resumed = run.wait_for(r'resumed from .*: (\d+) episodes learned, gains (\[[^]]*\]), '
                               r'next episode (\d+)', budget.left())
        assert run.wait(budget.left()) == 0, '\n'.join(run.lines)
        nodes = run.started()
        assert [r for r, _ in nodes].count('learner') == 2 and len(nodes) == 5
        assert all(gone(pid) for _, pid in nodes)       # all ended with bringup
    # its first gains waited for a state of the simulator (proof that it gets the next
    # episode from its first state), not for the bound of a simulator that has not begun
    assert not [x for x in run.lines if 'it has not begun' in x], '\n'.join(run.lines)
    learned, next_episode = int(resumed.group(1)), int(resumed.group(3))
    resumed_gains = json.loads(resumed.group(2))
    assert learned == next_episode >= 6          # the checkpoint holds the first update
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'completed' and summary['episodes'] == 30
    assert len(summary['learner_deaths']) == 1      # when bringup saw the kill (wall ns)
    # and the newest gains it had heard then, of the killed learner's start epoch
    heard = summary['learner_deaths_heard']
    assert len(heard) == 1 and heard[0] >> 32 == seq_of(
        summary['published_gains_tags'][0]) >> 32
    with np.load(out / 'learner_checkpoint.npz') as final:
        lost = 30 - int(final['episode'])
    assert lost <= 1                            # one kill: at most the episode in progress
    assert summary['all_applied_inside_region'] and summary['all_published_inside_region']
    assert main(['audit', str(out / 'run.mcap'), '--json']) == 0     # the record agrees
    audit = json.loads(capsys.readouterr().out)
    assert audit['safe'] and audit['checked'] >= 30
    # Up to the kill the run is the uninterrupted in-process run, and the resumed learner
    # starts from exactly its gains (not the initial ones: the first update is in them).
    reference = run_trial(params, 0, 30)
    _, theta0 = load_safe_region('arm_safe_region.yaml')
    assert resumed_gains == reference['gains'][next_episode] != theta0.tolist()
    # From there on, every gains message of both learners is what one learner that never
    # stopped computes from the same transitions, minus the lost episode(s): the resume
    # kept the critic's and the schedules' state, not only theta.
    bag = read_bag(out / 'run.mcap')
    expected = _uninterrupted_gains(bag, params, set(range(next_episode,
                                                           next_episode + lost)))
    published = [(messages.parse_tag(decode(m))[1], list(decode(m).data))
                 for m in bag.messages if m.topic == '/pnac/gains']
    assert len(published) >= 31 and published[-1][0]['episode'] == 30
    for fields, gains in published:
        assert gains == expected[fields['episode']], fields
        if fields['episode'] <= next_episode:
            assert gains == reference['gains'][fields['episode']], fields
    assert summary['published_gains'][-1] == expected[30]
    # the resumed gains are in the bag; those the killed learner may have published after
    # its last checkpoint equal them (a kill between the save and the delivery leaves none)
    assert ({'episode': next_episode, 'resumed': 1}, resumed_gains) in [
        ({k: v for k, v in f.items() if k != 'seq'}, g) for f, g in published]


def _step_message(task, episode, step, obs, action=None, final=False):
    spec = get_task(task)
    env = make_env(spec)
    n_obs = env.observation_space.shape[0]
    env.close()
    enc = messages.StepEncoder(messages.step_names(spec.n_actions, n_obs))
    action = np.zeros(spec.n_actions) if action is None else action
    obs = np.resize(np.asarray(obs, dtype=float), n_obs)
    return enc.encode(messages.time_msg(step * 10_000_000), episode, step, 0.0,
                      (final, False, False, step > 0), action, obs)


def _statuses(probe, name):
    return [(level, message) for n, level, message, _ in probe.diagnostics if n == name]


class WatchedController(ControllerNode):
    """The controller, recording what each state-watch tick and each state left behind."""

    def __init__(self, **kwargs):
        self.ticks, self.steps = [], []
        super().__init__(**kwargs)

    def _watch_state(self):
        super()._watch_state()
        self.ticks.append((time.monotonic(), self.safe_commands))

    def _on_step(self, msg):
        super()._on_step(msg)
        if self.readers.deferred is msg:
            return              # kept until every /pnac/command reader is matched
        self.steps.append({'time': time.monotonic(), 'armed': self.armed,
                           'fallback': self.fallback, 'safe_commands': self.safe_commands,
                           'last_state': self.last_state})


STATE_TIMEOUT, LEARNER_TIMEOUT = 0.3, 2.0


@pytest.mark.timeout(120)
def test_controller_falls_back_to_the_safe_command_and_recovers(ros_domain):
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        controller = WatchedController(context=context, parameter_overrides=[
            Parameter('state_timeout', value=STATE_TIMEOUT),
            Parameter('learner_timeout', value=LEARNER_TIMEOUT),
            Parameter('diagnostics_period', value=0.1)])
        probe = Probe(context=context)
        plant = Node('plant', context=context)
        pub = plant.create_publisher(JointState, 'pnac/step', qos.STEP)
        spinner = Spinner(context, [controller, probe, plant])

        def safe_commands():
            return [(t, v) for t, (f, v) in zip(probe.command_times, probe.commands)
                    if f == {'safe': 1}]
        try:
            spinner.wait_for(lambda: pub.get_subscription_count() >= 2, 20, 'subscribers')
            pub.publish(_step_message('arm', 0, 0, [0.1]))
            spinner.wait_for(lambda: any(f == {'episode': 0, 'step': 0}
                                         for f, _ in probe.commands), 10, 'a command')
            # the state stream stops mid-episode: the safe command follows, not before
            # state_timeout after the last valid state (the controller's own time of it)
            spinner.wait_for(safe_commands, 10, 'the safe command')
            last_state = controller.steps[0]['last_state']
            first_time, first = safe_commands()[0]
            assert first == [0.0] * 6                    # the arm: zero stimulation
            assert first_time - last_state >= STATE_TIMEOUT, first_time - last_state
            # and not later than the watch's next tick past state_timeout (its own ticks,
            # not a wall-clock slack: a loaded machine delays ticks, not this order)

            def due():
                return [n for t, n in list(controller.ticks) if t >= last_state + STATE_TIMEOUT]
            spinner.wait_for(lambda: len(due()) >= 2, 10, 'two watch ticks past the timeout')
            assert due()[1] >= 1, due()[:3]
            spinner.wait_for(lambda: any(
                lv == 'ERROR' and m.startswith('safe command: no valid state')
                for lv, m in _statuses(probe, 'pnac_ros/controller')), 10, 'ERROR status')
            pub.publish(_step_message('arm', 0, 1, [float('nan')], final=False))
            spinner.wait_for(lambda: any(f == {'episode': 0, 'step': 1}
                                         for f, _ in probe.commands), 10, 'the NaN answer')
            assert [v for f, v in probe.commands if f == {'episode': 0, 'step': 1}] == [
                [0.0] * 6]
            # valid states return: the fallback ends with the next one; a final state
            # disarms the watch (between episodes no command is due)
            pub.publish(_step_message('arm', 0, 2, [0.1]))
            pub.publish(_step_message('arm', 0, 3, [0.1], final=True))
            spinner.wait_for(lambda: len(controller.steps) == 4, 10, 'the last two states')
            recovered, ended = controller.steps[2], controller.steps[3]
            assert recovered['fallback'] == '' and recovered['armed']
            assert ended['fallback'] == '' and not ended['armed']
            assert any(f == {'episode': 0, 'step': 2} for f, _ in probe.commands)
            # and stays quiet: a watch tick more than state_timeout after the final state
            # has sent no safe command since
            spinner.wait_for(lambda: any(t > ended['time'] + STATE_TIMEOUT
                                         for t, _ in controller.ticks), 10, 'a later tick')
            later = [n for t, n in controller.ticks if t > ended['time'] + STATE_TIMEOUT]
            assert later[0] == ended['safe_commands'] and controller.fallback == ''
            # no learner ever: WARN, STALE once learner_timeout has passed without one
            spinner.wait_for(lambda: 'STALE' in [lv for lv, _, _ in _no_learner(probe)],
                             10 + LEARNER_TIMEOUT, 'STALE')
        finally:
            spinner.close()
    # WARN while silent for less than learner_timeout, STALE after (whenever the reports
    # came: under load the first may already be late)
    reports = _no_learner(probe)
    assert reports
    for level, _, silent in reports:
        if abs(silent - LEARNER_TIMEOUT) > 1e-5:    # the report's 6 digits may round over it
            assert level == ('STALE' if silent > LEARNER_TIMEOUT else 'WARN'), reports


def _no_learner(probe):
    """Return (level, message, seconds without a learner) of the controller's learner reports."""
    return [(level, message, float(values['seconds without a learner']))
            for name, level, message, values in list(probe.diagnostics)
            if name == 'pnac_ros/controller' and message.startswith('no learner')]


class RecordingController(ControllerNode):
    """The controller, recording each gains message it handled: when, tag, rejected or not."""

    def __init__(self, **kwargs):
        self.handled = []
        super().__init__(**kwargs)

    def _take_gains(self, label, values):
        rejected, self.gate.rate_checked_at = self.rejected, None
        super()._take_gains(label, values)
        # 'time': the gate's own clock reading for its rate check (None: not rate-checked,
        # e.g. a message of the wrong length, refused before)
        self.handled.append({'time': self.gate.rate_checked_at,
                             'fields': messages.parse_label(label)[1],
                             'rejected': self.rejected > rejected,
                             'reason': self.last_rejection if self.rejected > rejected
                             else ''})


# A hostile writer that keeps every message for the readers (a one-sample writer would
# replace unacknowledged ones itself): what reaches the controller is then up to it.
FLOOD = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
RATE = 20.0
RATE_REASON = 'gains messages per second'


@pytest.mark.timeout(180)
def test_hostile_publishers_never_reach_the_plant(ros_domain):
    region, _ = load_safe_region('arm_safe_region.yaml')
    overrides = {'simulator': {'episodes': 30, 'wait_for_nodes': ['controller', 'learner',
                                                                  'probe']},
                 'controller': {'max_gains_rate': RATE}, 'learner': {}}
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        nodes = graph_nodes(context, overrides, controller=RecordingController)
        probe, controller, learner, sim = nodes
        foe = Node('foe', context=context)
        gains = foe.create_publisher(Float64MultiArray, 'pnac/gains', FLOOD)
        command = foe.create_publisher(Float64MultiArray, 'pnac/command', qos.COMMAND)
        step = foe.create_publisher(JointState, 'pnac/step', qos.STEP)
        spinner = Spinner(context, nodes + [foe])

        def foes():
            return [h for h in list(controller.handled)
                    if h['fields'].get('episode') == 99 or 'flood' in h['fields']]
        try:
            spinner.wait_for(lambda: len(probe.applied) >= 2, 30, 'the run to start')
            spinner.wait_for(lambda: gains.get_subscription_count() >= 2 and
                             command.get_subscription_count() >= 2 and
                             step.get_subscription_count() >= 3, 20, 'the foe matched')
            outside = region.interior_point() + 100.0 * np.abs(region.A).sum(axis=0)
            for values in (outside, [1.0, 2.0], [float('nan')] * region.n,
                           [float('inf')] * region.n):
                gains.publish(messages.array_message(values, 'gains episode=99'))
            for i in range(60):                 # a burst of safe-looking gains
                gains.publish(messages.array_message(region.interior_point(),
                                                     messages.tag('gains', flood=i)))
            for values in ([1.0], [float('nan')] * 6, [5.0] * 7):
                command.publish(messages.array_message(values, 'command episode=0 step=1'))
            bad = JointState(name=['x'], position=[1.0, 2.0])
            step.publish(bad)
            spinner.wait_for(lambda: len(foes()) == 64 and learner.rejected >= 1 and
                             controller.bad_steps >= 1 and sim.stray >= 3, 30,
                             'every hostile message to be handled')
            spinner.wait_for(lambda: sim.exit_code is not None, 60, 'the run to end')
        finally:
            spinner.close()
    assert sim.exit_code == 0 and sim.episode == 30
    assert controller.exit_code is None and learner.exit_code is None     # alive
    applied = [np.array(v) for _, v in probe.applied]
    assert applied and all(v.shape == (region.n,) and region.contains(v) for v in applied)
    # Every foreign message reached the controller, in order (its gains queue is deep:
    # none merged away), and the four malformed or unsafe ones were rejected.
    handled = controller.handled
    assert [h['fields'].get('flood') for h in foes()] == [None] * 4 + list(range(60))
    assert all(h['rejected'] for h in foes()[:4])
    assert controller.rejected == sum(h['rejected'] for h in handled)
    # The rate limit, message by message on the gate's own clock readings (exact): more
    # than RATE rate-checked messages within the last second -> rejected for the rate, and
    # only then. The burst engaged it.
    checked = [h for h in handled if h['time'] is not None]
    times = np.array([h['time'] for h in checked])
    for i, h in enumerate(checked):
        recent = times[:i + 1][times[:i + 1] >= h['time'] - 1.0]
        assert (RATE_REASON in h['reason']) == (len(recent) > RATE), h
    assert any(RATE_REASON in h['reason'] for h in foes()[4:])


@pytest.mark.timeout(60)
def test_a_bad_parameter_file_stops_bringup_before_anything_is_written(ros_env, tmp_path):
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'summary.json').write_text('{"precious": true}')
    bad = tmp_path / 'bad.yaml'
    text, replaced = re.subn(r'gamma: [0-9.]+', 'gamma: high', (CONFIG / 'ubot.yaml').read_text())
    assert replaced == 1                    # the shipped file has the line this test breaks
    bad.write_text(text)
    run = Bringup(['--params', str(bad), '--out', str(out)], ros_env)
    assert run.wait(50) == 1
    assert any(re.search(r'bad.yaml: learner.ros__parameters: gamma: expected float', x)
               for x in run.lines), run.lines
    assert (out / 'summary.json').read_text() == '{"precious": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml', 'ros_logs', 'run']


@pytest.mark.timeout(60)
def test_an_exception_in_a_callback_is_reported_and_the_node_goes_on(ros_domain):
    from pnac_ros.nodes.diagnostics import Reporter
    from pnac_ros.nodes.runner import GraphNode

    class Fragile(GraphNode):
        def __init__(self, **kwargs):
            super().__init__('fragile', **kwargs)
            self.seen = 0
            self.create_subscription(Float64MultiArray, 'pnac/gains', self.on_gains,
                                     qos.LATCHED)
            self.reporter = Reporter(self, lambda: ('OK', 'fine', {}), 0.1)

        def on_gains(self, msg):
            self.seen += 1
            if len(msg.data) != 2:
                raise ZeroDivisionError('a bug in a callback')

    with GraphContext(ros_domain) as context:
        fragile, probe = Fragile(context=context), Probe(context=context)
        foe = Node('foe', context=context)
        pub = foe.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED)
        spinner = Spinner(context, [fragile, probe, foe])
        try:
            spinner.wait_for(lambda: pub.get_subscription_count() >= 2, 20, 'matching')
            pub.publish(messages.array_message([1.0], 'bad'))
            spinner.wait_for(lambda: fragile.callback_errors == 1, 10, 'the exception')
            spinner.wait_for(lambda: any(n == 'pnac_ros/fragile' and lv == 'ERROR' and
                                         'ZeroDivisionError' in m
                                         for n, lv, m, _ in probe.diagnostics), 10, 'ERROR')
            pub.publish(messages.array_message([1.0, 2.0], 'good'))
            spinner.wait_for(lambda: fragile.seen == 2, 10, 'the next message')
        finally:
            spinner.close()
    assert fragile.exit_code is None and fragile.callback_errors == 1
