"""The three nodes in one process: lock-step equals the in-process loop, exactly."""

from graph_helpers import CONFIG, graph_nodes, GraphContext, Spinner
import numpy as np
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import load_safe_region
from pnac_ros.experiment.trial import run_trial
from pnac_ros.nodes.learner import LearnerNode
from pnac_ros.nodes.simulator import SimulatorNode
import pytest
from rclpy.parameter import Parameter


def run_graph(domain, task, episodes, learner=None, controller=None, simulator=None,
              timeout=60.0, controller_class=None, until=None):
    """Run the lock-step graph in-process; return (probe, simulator); `until(probe)` too."""
    overrides = {'simulator': dict(simulator or {}, episodes=episodes,
                                   wait_for_nodes=['controller', 'learner', 'probe']),
                 'learner': dict(learner or {}), 'controller': dict(controller or {})}
    with GraphContext(domain, CONFIG / f'{task}.yaml') as context:
        nodes = graph_nodes(context, overrides, controller=controller_class)
        probe, sim = nodes[0], nodes[-1]
        spinner = Spinner(context, nodes)
        try:
            spinner.wait_for(lambda: sim.exit_code is not None, timeout, 'the simulator')
            spinner.wait_for(lambda: len(probe.by_episode(probe.applied)) > episodes, 5.0,
                             'the last applied gains')
            if until is not None:
                spinner.wait_for(lambda: until(probe), 10.0, 'the condition of the test')
        finally:
            spinner.close()
    return probe, sim


def reference(task, episodes, **overrides):
    """Return run_trial's gain sequence (gains at each episode start, then the final)."""
    record = run_trial(load_parameters(f'{task}.yaml', overrides=overrides), 0, episodes)
    return record, record['gains'] + [record['final_gains']]


@pytest.mark.timeout(120)
def test_ubot_lockstep_equals_run_trial(ros_domain):
    probe, sim = run_graph(ros_domain, 'ubot', 3, simulator={'clock_period': 0.0})
    record, expected = reference('ubot', 3)
    assert sim.exit_code == 0
    assert probe.by_episode(probe.gains) == expected            # exact, not approximate
    assert probe.by_episode(probe.applied) == expected          # the gate passed them all
    assert sim.returns == record['returns']
    assert len(probe.step_stamps) == record['steps'] + 3        # + each episode's state 0
    assert probe.joint_stamps == probe.step_stamps              # one stamp per state
    assert probe.clocks == len(probe.step_stamps)               # clock_period 0: every state
    region, _ = load_safe_region('ubot_safe_region.yaml')
    assert all(region.contains(np.array(g)) for _, g in probe.applied)
    steps = [c for c in probe.commands if 'step' in c[0]]
    assert len(steps) == record['steps']                        # one draw per non-final state


@pytest.mark.timeout(120)
@pytest.mark.parametrize('algorithm', ['nac', 'pnac-e'])
def test_other_algorithms_equal_run_trial(ros_domain, algorithm):
    gate = algorithm != 'nac'               # nac needs the gate off to match in-process

    def controller_reports(probe):
        return [d for d in probe.diagnostics if d[0] == 'pnac_ros/controller']
    # The controller reports periodically: a two-episode run on a loaded machine can end
    # before its first report reached the probe, so the run waits for one (bounded).
    probe, sim = run_graph(ros_domain, 'ubot', 2, learner={'algorithm': algorithm},
                           controller={'gate': gate}, until=controller_reports)
    _, expected = reference('ubot', 2, algorithm=algorithm)
    assert probe.by_episode(probe.gains) == expected
    assert probe.by_episode(probe.applied) == expected
    controller = controller_reports(probe)
    assert controller and all(d[3]['gate'] == ('on' if gate else 'off') for d in controller)
    if not gate:
        assert all(d[1] == 'WARN' for d in controller)          # a run without gate says so


@pytest.mark.timeout(120)
def test_arm_lockstep_equals_run_trial_with_updates_every_five_reaches(ros_domain):
    settings = {'update_every': 0, 'update_episodes': 5}
    probe, sim = run_graph(ros_domain, 'arm', 11, learner=settings)
    record, expected = reference('arm', 11, **settings)
    assert record['statuses'], 'the reference made no update: the test would prove little'
    assert probe.by_episode(probe.gains) == expected
    assert sim.returns == record['returns']
    # Every command clamped to the stimulation range [0, 1] by the controller; about half
    # sit at a limit, and the learner's scores of those (their tails') match in-process.
    commands = np.array([c[1] for c in probe.commands if 'step' in c[0]])
    assert len(commands) == record['steps']
    assert commands.min() == 0.0 and commands.max() <= 1.0
    assert 0.2 < np.mean((commands == 0.0) | (commands == 1.0)) < 0.8


@pytest.mark.timeout(120)
def test_every_node_reports_diagnostics(ros_domain):
    fast = {'diagnostics_period': 0.1}    # several reports even from a sub-second run
    nodes = {'pnac_ros/controller', 'pnac_ros/learner', 'pnac_ros/simulator'}
    probe, _ = run_graph(ros_domain, 'ubot', 2, learner=fast, controller=fast, simulator=fast,
                         until=lambda probe: nodes <= {d[0] for d in probe.diagnostics})
    names = {d[0] for d in probe.diagnostics}
    assert nodes <= names
    levels = {d[1] for d in probe.diagnostics}
    assert levels <= {'OK', 'WARN', 'ERROR', 'STALE'}
    last = {d[0]: d for d in probe.diagnostics}
    assert last['pnac_ros/controller'][1] == 'OK'
    assert float(last['pnac_ros/controller'][3]['margin']) > 0
    assert last['pnac_ros/controller'][3]['rejected gain messages'] == '0'
    assert last['pnac_ros/learner'][1] == 'OK' and 'return' in last['pnac_ros/learner'][3]
    assert 'loop rate (steps/s)' in last['pnac_ros/simulator'][3]


@pytest.mark.timeout(60)
def test_real_time_mode_runs_at_the_wall_clock_rate(ros_domain):
    def reports_after_the_run(probe):
        return [v for n, _, m, v in probe.diagnostics
                if n == 'pnac_ros/simulator' and m == 'done']
    probe, sim = run_graph(ros_domain, 'arm', 2, timeout=35.0, simulator={'real_time': True},
                           until=reports_after_the_run)
    assert sim.exit_code == 0 and sim.sim_steps == 400
    # 400 steps of 10 ms: a steady-clock timer of period dt never fires twice within one
    # period (a late tick is not made up for), so the run cannot be faster than real time
    # (lock-step does these 400 steps in a fraction of a second). Load may make it slower;
    # the wait above bounds that.
    wall = sim.wall_seconds()
    assert wall >= 0.95 * 4.0, wall
    # Its own schedule saw every running tick: the 400 steps and the second episode's reset.
    assert sim.schedule.ticks >= 401 and sim.schedule.worst > 0.0    # a measured lateness
    values = reports_after_the_run(probe)[-1]
    assert int(values['late ticks (> half a period)']) == sim.schedule.late
    assert float(values['latest tick (ms)']) == pytest.approx(sim.schedule.worst * 1e3, 1e-5)
    region, _ = load_safe_region('arm_safe_region.yaml')
    assert len(probe.by_episode(probe.gains)) == 3
    assert all(region.contains(np.array(g)) for _, g in probe.applied)


def _sigma_for_the_controller_only(tmp_path):
    """Return a copy of config/ubot.yaml whose sigma is the controller's, not under /**."""
    params = tmp_path / 'ubot.yaml'
    text = (CONFIG / 'ubot.yaml').read_text()
    line = next(t for t in text.splitlines(keepends=True) if t.strip().startswith('sigma:'))
    params.write_text(text.replace(line, '') + 'controller:\n  ros__parameters:\n' + line)
    return params


@pytest.mark.timeout(60)
@pytest.mark.parametrize('cls, waits_for', [(SimulatorNode, 'controller subscribed to'),
                                            (LearnerNode, "parameter service of 'controller'")])
def test_startup_waits_are_bounded_with_a_clear_error(ros_domain, tmp_path, cls, waits_for):
    # Without sigma in its parameters the learner asks the controller's parameter service.
    params = _sigma_for_the_controller_only(tmp_path)
    with GraphContext(ros_domain, params) as context:
        node = cls(context=context, parameter_overrides=[Parameter('start_timeout',
                                                                   value=0.5)])
        spinner = Spinner(context, [node])
        try:
            spinner.wait_for(lambda: node.exit_code is not None, 10.0, 'the timeout')
        finally:
            spinner.close()
    assert node.exit_code == 1
    assert 'timed out after 0.5 s' in node.message and waits_for in node.message


@pytest.mark.timeout(60)
def test_the_first_gains_wait_until_every_named_reader_is_matched(ros_domain):
    from pnac_ros.wire import qos
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray
    readers = {'learner': {'gains_readers': ['controller', 'probe', 'late']}}
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        probe, controller, learner, simulator = graph_nodes(context, readers)
        simulator.destroy_node()                    # not needed: nothing is stepped here
        spinner = Spinner(context, [probe, controller, learner])
        late = None
        try:
            spinner.wait_for(lambda: learner.agent is not None and learner.first.waiting_for(
                0.0) == ['late subscribed to /pnac/gains'], 20.0, 'the learner to wait for late')
            assert learner.writer.published == 0 and probe.gains == []
            node = Node('late', context=context)
            node.create_subscription(Float64MultiArray, 'pnac/gains', lambda msg: None,
                                     qos.LATCHED)
            late = Spinner(context, [node])
            spinner.wait_for(lambda: probe.gains, 20.0, 'the first gains')
        finally:
            spinner.close()
            if late is not None:
                late.close()
    assert probe.gains[0][0]['episode'] == 0 and 'seq' in probe.gains[0][0] \
        and learner.writer.published == 1


def test_with_a_key_the_learner_never_takes_sigma_from_another_nodes_answer(
        ros_domain, tmp_path):
    from pnac_ros.config.regions import ConfigError
    from pnac_ros.wire.gains_auth import create_key_file
    key = create_key_file(tmp_path / 'gains.key')
    params = _sigma_for_the_controller_only(tmp_path)
    with GraphContext(ros_domain, params) as context:
        refusal = 'sigma: not given; with authentication on it is not taken from another'
        with pytest.raises(ConfigError, match=f'learner: {refusal}'):
            LearnerNode(context=context, parameter_overrides=[
                Parameter('gains_key_file', value=str(key))])
        node = LearnerNode(context=context, parameter_overrides=[     # given: it starts
            Parameter('gains_key_file', value=str(key)), Parameter('sigma', value=0.5)])
        try:
            assert node.sigma_source.given
        finally:
            node.destroy_node()


def test_a_fault_in_the_command_sends_the_safe_command_and_says_so(ros_domain):
    from rclpy.serialization import serialize_message
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.wire import messages
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        node = ControllerNode(context=context)
        try:
            node.readers.done = True
            sent = []
            node._send = lambda msg: sent.append((msg.layout.dim[0].label, list(msg.data)))

            def broken(obs):
                raise FloatingPointError('a fault in the features')
            node.spec = type(node.spec)(**{**node.spec.__dict__, 'features': broken})
            enc = messages.StepEncoder(messages.step_names(1, 6), 'ubot')
            state = serialize_message(enc.encode(messages.time_msg(1), 0, 1, 0.0,
                                                 (0, 0, 0, 1), [0.0], np.zeros(6)))
            with pytest.raises(FloatingPointError):
                node._on_step(state)
            assert sent == [('command episode=0 step=1', node.safe.tolist())]
            assert node.safe_commands == 1 and 'a fault in the features' in node.fallback
            level, message, _ = node._diagnose()
            assert level == 'ERROR' and message.startswith('safe command: no command for')
        finally:
            node.destroy_node()
