"""
Nodes end with bringup (also after its SIGKILL); the controller's last act is its safe command.

Also: a recorder started before or after the learner holds its first gains, a respawned
recorder's segments miss nothing, and an interrupted run's bag and summary agree.
"""

import os
import signal
import time

from graph_helpers import CONFIG, GraphContext, Probe, Spinner
from pnac_ros.bags.reader import decode, read_bag
from pnac_ros.sims import make_env
from pnac_ros.wire.gains_auth import unsigned
from processes import Bringup, ended, gone, ros_logs
import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.timeout(180)


def test_a_sigkilled_bringup_takes_its_nodes_with_it(ros_env, ros_domain, tmp_path):
    with GraphContext(ros_domain) as context:
        probe = Probe(context=context)
        spinner = Spinner(context, [probe])
        run = Bringup(['--task', 'ubot', '--episodes', '50', '--no-record', '--out',
                       str(tmp_path / 'run')], ros_env)
        pids = {}
        try:
            run.wait_for(r'episode 1/50', 120)
            pids = run.pids()
            assert set(pids) == {'controller', 'learner', 'simulator'}, run.lines
            assert all(not gone(p) for p in pids.values())
            os.kill(run.process.pid, signal.SIGKILL)
            assert run.wait(10) == -signal.SIGKILL
            # Each stops within its bounded waits (controller 5 s, learner 8 s); a zombie has
            # ended (reaping it is for whatever process adopted it). After bringup's death
            # their output went nowhere: their ROS log files tell how far each got.
            end = time.monotonic() + 20
            while not all(ended(p) for p in pids.values()):
                assert time.monotonic() < end, f'nodes still running: {pids}:\n' + ros_logs(
                    ros_env, [p for p in pids.values() if not ended(p)])
                time.sleep(0.05)
            # The controller held the plant with its safe command as it stopped.
            spinner.wait_for(lambda: any(f.get('safe') == 1 and f.get('final') == 1
                                         for f, _ in probe.commands), 10,
                             "the controller's final safe command")
            final = [v for f, v in probe.commands if f.get('final') == 1]
            assert final == [[0.0]]
        finally:
            spinner.close()
            if run.process.poll() is None:
                run.process.kill()
            for pid in pids.values():
                if not gone(pid):
                    os.kill(pid, signal.SIGKILL)


def _nodes(context, role, **values):
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.nodes.learner import LearnerNode
    from pnac_ros.nodes.recorder import RecorderNode
    cls = {'controller': ControllerNode, 'learner': LearnerNode,
           'recorder': RecorderNode}[role]
    return cls(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()])


def _first_gains(bag):
    return [unsigned(decode(m).layout.dim[0].label) for m in read_bag(bag).messages
            if m.topic == '/pnac/gains']


@pytest.mark.parametrize('learner_first', [False, True])
def test_the_bag_has_the_initial_gains_whoever_starts_first(ros_domain, tmp_path,
                                                            learner_first):
    """The learner long after the recorder, or before it: the bag holds 'gains episode=0'."""
    params = CONFIG / 'ubot.yaml'
    bag = tmp_path / 'run.mcap'
    with GraphContext(ros_domain, params) as context:
        controller = _nodes(context, 'controller')
        nodes = [controller]
        spinner = Spinner(context, nodes)
        learner = recorder = None
        try:
            def start_learner():
                nonlocal learner
                learner = _nodes(context, 'learner', gains_readers=['controller'])
                spinner.executor.add_node(learner)
                spinner.nodes.append(learner)

            def start_recorder():
                nonlocal recorder
                recorder = _nodes(context, 'recorder', bag=str(bag), params_file=str(params))
                spinner.executor.add_node(recorder)
                spinner.nodes.append(recorder)
            if learner_first:
                start_learner()
                spinner.wait_for(lambda: learner.writer.published == 1, 30, 'the initial gains')
                spinner.wait_for(lambda: controller.gate.last_seq == learner.writer.seq, 30,
                                 'the controller to apply them')
                start_recorder()
            else:
                start_recorder()
                spinner.wait_for(lambda: '/pnac/applied_gains' in recorder.bag.channels, 30,
                                 "the controller's startup gains in the bag")
                start_learner()
            spinner.wait_for(lambda: '/pnac/gains' in recorder.bag.channels, 30,
                             'the gains in the bag')
        finally:
            spinner.close()
    assert _first_gains(bag) == ['gains episode=0']


def test_a_killed_recorder_is_respawned_into_a_new_segment_and_nothing_is_missing(
        ros_env, tmp_path):
    out = tmp_path / 'run'
    run = Bringup(['--task', 'arm', '--episodes', '25', '--respawn', '1', '--out', str(out)],
                  ros_env)
    pids = []
    try:
        run.wait_for(r'episode 5/25', 120)
        first = run.pids()['recorder']
        pids.append(first)
        os.kill(first, signal.SIGKILL)
        run.wait_for(r'recorder recording .*run\.1\.mcap: hold released', 60)
        assert run.wait(150) == 0, '\n'.join(run.lines)
        pids.extend(run.pids().values())
    finally:
        if run.process.poll() is None:
            run.process.kill()
        for pid in pids:
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)
    summary = __import__('json').loads((out / 'summary.json').read_text())
    assert summary['bags'] == [str(out / 'run.mcap'), str(out / 'run.1.mcap')]
    check = summary['record_check']
    assert check['passed'] and check['record']['complete'], check
    assert check['record']['expected'] == 2 * 26 + 1     # gains 0..25 and their answers
    assert any('held by bringup' in x for x in run.lines)


@pytest.mark.parametrize('attempt', range(3))
def test_an_interrupted_run_has_the_same_gains_in_its_bag_and_its_summary(ros_env, tmp_path,
                                                                          attempt):
    """SIGINT right after episode 2: the messages of the shutdown are in both records."""
    out = tmp_path / 'run'
    run = Bringup(['--task', 'arm', '--episodes', '500', '--out', str(out)], ros_env)
    try:
        run.wait_for(r'episode 2/500', 120)
        run.process.send_signal(signal.SIGINT)
        assert run.wait(60) == 130
    finally:
        if run.process.poll() is None:
            run.process.kill()
        for pid in run.pids().values():
            if not gone(pid):
                os.kill(pid, signal.SIGKILL)
    summary = __import__('json').loads((out / 'summary.json').read_text())
    check = summary['record_check']
    assert check['passed'] and check['record']['complete'], check
    assert len(summary['published_gains']) >= 3 and check['record']['expected'] == len(
        summary['published_gains']) + len(summary['applied_gains'])


def test_the_learner_holds_its_gains_while_bringup_holds_the_run(ros_domain):
    """Gains due while /pnac/hold is true go out on release (a recorder joins meanwhile)."""
    from graph_helpers import learner_bench
    from pnac_ros.wire import qos
    from pnac_ros.config.tasks import get_task
    from pnac_ros.wire import messages
    from std_msgs.msg import Float64MultiArray
    from test_claims_graph import _fields, _synthetic_episode
    import numpy as np
    spec = get_task('ubot')
    env = make_env(spec)
    n_obs = env.observation_space.shape[0]
    env.close()
    episode = _synthetic_episode(np.random.default_rng(5), 0, 30, spec.n_actions, n_obs)
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bench = learner_bench(context, spec.n_actions, n_obs)
        learner, probe, player, spinner = bench.learner, bench.probe, bench.player, bench.spinner
        hold = bench.plant.create_publisher(Float64MultiArray, 'pnac/hold', qos.LATCHED)
        try:
            spinner.wait_for(lambda: _fields(probe.gains, episode=0), 20, 'the initial gains')
            spinner.wait_for(lambda: player.pub.get_subscription_count() >= 3, 10,
                             'the readers of /pnac/step')
            hold.publish(messages.array_message([1.0], 'hold seq=1'))
            spinner.wait_for(lambda: learner.writer.held, 10, 'the learner to hear the hold')
            player.play(episode)
            spinner.wait_for(lambda: learner.writer.pending is not None, 10, 'gains due')
            assert not _fields(probe.gains, episode=1) and learner.writer.published == 1
            hold.publish(messages.array_message([0.0], 'hold seq=2'))
            spinner.wait_for(lambda: _fields(probe.gains, episode=1), 10, 'the held gains')
        finally:
            spinner.close()
    assert learner.writer.published == 2 and learner.writer.pending is None
    assert _fields(probe.gains, episode=1) == [learner.agent.theta.tolist()]
