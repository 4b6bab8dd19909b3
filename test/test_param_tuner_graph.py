"""
The param_tuner on a running controller through the graph: the plant node, bringup, bags.

The plant node behaves like a joint_trajectory_controller (pnac_ros.nodes.plant); a test
double in this process stands in for controllers that refuse a set or hold another value
than the one set. Every run is short (a few episodes at ten times real time).
"""

import json

from graph_helpers import CONFIG, Spinner
from jtc_double import ControllerDouble, INITIAL, NAMES, tuner_run
from pnac_ros.bags.reader import decode, read_bag
from processes import Bringup, Deadline
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

pytestmark = pytest.mark.timeout(240)

TASK = CONFIG / 'two_joint_jtc_task.yaml'


def _params(tmp_path, episodes, pairs=2, extra=''):
    path = tmp_path / 'params.yaml'
    path.write_text('/**:\n  ros__parameters:\n    task: file\n    seed: 0\n'
                    f'    episodes: {episodes}\nparam_tuner:\n  ros__parameters:\n'
                    f'    certify_pairs: {pairs}\n{extra}')
    return path


def _plant(env, extra=()):
    gains = [f'{n}:={v}' for n, v in zip(NAMES, INITIAL)]
    args = ['--ros-args', '-p', f'task_file:={TASK}', '-p', 'real_time_factor:=10.0']
    for g in list(gains) + list(extra):
        args += ['-p', g]
    return Bringup(args, env, module='pnac_ros.nodes.plant')


def _tuner(env, episodes=6, summary=None):
    args = ['--ros-args', '-p', f'task_file:={TASK}', '-p', f'episodes:={episodes}',
            '-p', 'certify_pairs:=1']
    if summary is not None:
        args += ['-p', f'summary_file:={summary}']
    return Bringup(args, env, module='pnac_ros.nodes.param_tuner')


def _target_events(bag):
    contents = read_bag(bag, topics=['/parameter_events'])
    return [decode(m) for m in contents.messages
            if decode(m).node == '/joint_trajectory_controller']


def test_bringup_tunes_the_running_controller_and_the_audit_proves_every_vector(
        ros_env, tmp_path):
    out = tmp_path / 'run'
    with Bringup(['--task-file', str(TASK), '--params', str(_params(tmp_path, 12)),
                  '--real-time-factor', '10', '--out', str(out)], ros_env) as run:
        code = run.wait(200)
    text = '\n'.join(run.lines)
    assert code == 0, text
    s = json.loads((out / 'summary.json').read_text())
    assert s['status'] == 'completed' and s['restored'] and len(s['returns']) == 12, text
    assert s['initial_gains'] == INITIAL
    audit = s['audit']
    assert audit['passed'] and audit['parameters']['ok'], audit
    p = audit['parameters']
    # the first read-back, then an event for each set (the initial gains set again, 12
    # episodes, the restore) but those sent before the recorder's reader matched the
    # target's writer, confirmed by their read-backs
    early = len(p['before_first_event'])
    assert not p['outside'] and not p['unattributed'] and not p['events_missing'], p
    assert early < 14, p                # the bag holds the target's events after those
    events = [e for e in _target_events(out / 'run.mcap') if e.changed_parameters]
    assert len(events) == 14 - early
    # and the plant's declarations, when the recorder heard them (it starts first)
    assert p['held_vectors_checked'] >= 1 + len(events)
    for e in events:            # atomic: each event changed the whole vector at once
        assert sorted(x.name for x in e.changed_parameters) == sorted(NAMES)
    last = {x.name: x.value.double_value for x in events[-1].changed_parameters}
    assert [last[n] for n in NAMES] == s['deployed_gains']      # set back at the end
    assert (f'audit: {p["held_vectors_checked"]} gain vectors the target held, 0 outside '
            'the region') in text
    # every episode's trajectory, in the type the tuner offers (not one of pnac's topics)
    topic = '/joint_trajectory_controller/joint_trajectory'
    sent = [decode(m) for m in read_bag(out / 'run.mcap', topics=[topic]).messages]
    assert len(sent) == 12
    assert all(list(t.joint_names) == ['joint_1', 'joint_2'] and t.points for t in sent)


def test_a_group_the_controller_skips_is_caught_on_the_read_back(
        ros_env, ros_context, tmp_path):
    budget = Deadline(200)
    with _plant(ros_env) as plant:
        plant.wait_for('control periods|pybullet', budget.left())
        with _tuner(ros_env, episodes=40, summary=tmp_path / 's.json') as tuner:
            tuner.wait_for(r'episode 2/40', budget.left())
            # another node makes joint_2's clamps invalid: the set reports success (as
            # joint_trajectory_controller's does) and control_toolbox skips the group
            node = Node('operator', context=ros_context)
            spinner = Spinner(ros_context, [node])
            try:
                from rclpy.parameter_client import AsyncParameterClient
                client = AsyncParameterClient(node, '/joint_trajectory_controller')
                assert client.wait_for_services(timeout_sec=20)
                future = client.set_parameters_atomically([
                    Parameter('gains.joint_2.u_clamp_min', value=5.0),
                    Parameter('gains.joint_2.u_clamp_max', value=1.0)])
                spinner.wait_for(future.done, 20, 'the set')
                assert future.result().result.successful
            finally:
                spinner.close()
            code = tuner.wait(budget.left())
        text = '\n'.join(tuner.lines)
        assert code == 1, text
        assert 'gains.joint_2: u_clamp_min (5.0) must be less than u_clamp_max (1.0)' in text
        assert 'Skipping new gains' in text
        # the plant logged that it skipped the tuner's next set, as control_toolbox does
        plant.wait_for(r'gains.joint_2: received invalid gains: .*Skipping new gains',
                       budget.left())
    s = json.loads((tmp_path / 's.json').read_text())
    assert s['status'] == 'failed' and 'u_clamp_min' in s['error']
    assert s['restored'] is False       # every set back is skipped too: said, not hidden


@pytest.mark.parametrize('mode, words', [
    ('round', r'gains.joint_1.p reads back [\d.]+, not the [\d.]+ sent'),
    ('range', 'the set was refused'),
])
def test_a_set_not_held_as_sent_ends_the_run_and_the_initial_gains_are_restored(
        ros_env, ros_context, tmp_path, mode, words):
    # no value of INITIAL has one decimal: the double's rounding changes the very first
    # set (the initial gains set again); its range refuses every gain above INITIAL's
    node = ControllerDouble(ros_context, mode)
    spinner = Spinner(ros_context, [node])
    try:
        with _tuner(ros_env, episodes=20, summary=tmp_path / 's.json') as tuner:
            code = tuner.wait(120)
        text = '\n'.join(tuner.lines)
        assert code == 1, text
        s = json.loads((tmp_path / 's.json').read_text())
        assert s['status'] == 'failed' and s['returns'] == [], text
        import re
        assert re.search(words, s['error']), s['error']
        held = [node.get_parameter(n).value for n in NAMES]
        if mode == 'range':     # refused: the double still holds the initial gains
            assert held == INITIAL and s['restored'], text
        else:       # the initial gains set again come back rounded; set back, they
            assert not s['restored']    # round again: the tuner says so, it hides nothing
            assert held == [round(v, 1) for v in INITIAL]
    finally:
        spinner.close()


def test_a_stopped_tuner_sets_the_deployed_gains_back(ros_env, tmp_path):
    out = tmp_path / 'run'
    budget = Deadline(200)
    with Bringup(['--task-file', str(TASK), '--params', str(_params(tmp_path, 200)),
                  '--real-time-factor', '10', '--out', str(out)], ros_env) as run:
        run.wait_for(r'episode 3/200', budget.left())
        run.process.send_signal(2)
        code = run.wait(budget.left())
    text = '\n'.join(run.lines)
    assert code == 130, text
    s = json.loads((out / 'summary.json').read_text())
    assert s['status'] == 'interrupted' and s['restored'] and s['deployed_gains'] == INITIAL
    events = [e for e in _target_events(out / 'run.mcap') if e.changed_parameters]
    last = {x.name: x.value.double_value for x in events[-1].changed_parameters}
    assert [last[n] for n in NAMES] == INITIAL, text
    assert s['audit']['parameters']['ok'], s['audit']


def test_the_random_search_and_a_held_out_evaluation_through_the_same_graph(ros_env,
                                                                            tmp_path):
    out = tmp_path / 'run'
    extra = '    tuner_search: random\n    evaluate_episodes: 2\n'
    with Bringup(['--task-file', str(TASK), '--params', str(_params(tmp_path, 12, 2, extra)),
                  '--real-time-factor', '10', '--out', str(out)], ros_env) as run:
        code = run.wait(200)
    text = '\n'.join(run.lines)
    assert code == 0, text
    s = json.loads((out / 'summary.json').read_text())
    assert s['search'] == 'random' and len(s['returns']) == 12       # 8 points, 2 pairs
    assert s['kinds'] == ['train'] * 8 + ['test'] * 4
    e = s['evaluation']
    if s['deployed_gains'] == INITIAL:
        assert e['improvement'] == 0.0 and e['initial'] == []
    else:       # held-out pairs: initial, deployed, ... after the budget
        assert len(e['initial']) == len(e['deployed']) == 2
        mean = lambda x: sum(x) / len(x)      # noqa: E731
        assert e['improvement'] == pytest.approx(
            (mean(e['deployed']) - mean(e['initial'])) / abs(mean(e['initial'])))
    assert s['audit']['passed'], s['audit']


def test_an_exception_in_the_episode_logic_sets_the_initial_gains_back(
        ros_context, monkeypatch, tmp_path):
    from pnac_ros.nodes import param_episode
    double = ControllerDouble(ros_context, 'plain')
    calls = []

    def fails_at_the_third(self, budget):
        calls.append([double.get_parameter(n).value for n in NAMES])
        if len(calls) == 3:
            raise RuntimeError('a bug in the episode logic')
        return -1.0, self.task.steps
    monkeypatch.setattr(param_episode.EpisodeRunner, 'run', fails_at_the_third)
    with tuner_run(ros_context, double, task_file=str(TASK), episodes=20,
                   summary_file=str(tmp_path / 's.json')) as tuner:
        assert tuner.exit_code == 1 and 'a bug in the episode logic' in tuner.record['error']
        assert calls[2] != INITIAL          # it failed while the learner's gains were set
        assert [double.get_parameter(n).value for n in NAMES] == INITIAL
        assert tuner.record['restored'] and tuner.record['deployed_gains'] == INITIAL
