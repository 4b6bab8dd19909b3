"""Real-time scheduling (pnac_ros.nodes.realtime): SCHED_FIFO, locked memory, refusals."""

import json
import os
from pathlib import Path
import subprocess
import sys

from pnac_ros.bags.reader import decode, read_bag
from pnac_ros.config.params import load_parameters
from pnac_ros.experiment.trial import run_trial
from pnac_ros.nodes import realtime
from pnac_ros.wire.diagnostics import status_values
from processes import Bringup, Deadline
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def in_child(code):
    """Run `code` in a fresh interpreter (this process keeps its scheduling); its JSON."""
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def fifo_permitted():
    return in_child('import json, os\n'
                    'try:\n'
                    '    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1)); ok = 1\n'
                    'except OSError:\n'
                    '    ok = 0\n'
                    'print(json.dumps(ok))') == 1


needs_fifo = pytest.mark.skipif(not sys.platform.startswith('linux') or not fifo_permitted(),
                                reason='this process may not use SCHED_FIFO (CAP_SYS_NICE)')

POLICIES = """
def policies():
    return sorted({(os.sched_getscheduler(int(t)), os.sched_getparam(int(t)).sched_priority)
                   for t in os.listdir('/proc/self/task')})
"""


def test_priority_zero_changes_nothing_and_keeps_a_policy_given_from_outside():
    got = in_child('import json, os\nfrom pnac_ros.nodes.realtime import apply_scheduling\n'
                   + POLICIES +
                   'before = policies()\n'
                   'plain = apply_scheduling(0, False)\n'
                   'print(json.dumps([before, policies(), plain.describe()]))')
    before, after, text = got
    assert before == after == [[os.SCHED_OTHER, 0]] and text == 'normal scheduler'


@needs_fifo
def test_priority_zero_keeps_the_fifo_policy_a_process_was_started_with():
    got = in_child('import json, os\nfrom pnac_ros.nodes.realtime import apply_scheduling\n'
                   + POLICIES +
                   'os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(3))\n'
                   'print(json.dumps([policies(), apply_scheduling(0, False).describe()]))')
    assert got == [[[os.SCHED_FIFO, 3]], 'SCHED_FIFO 3']


@needs_fifo
def test_every_thread_gets_the_priority_and_threads_started_later_inherit_it():
    got = in_child(
        'import json, os, threading\nfrom pnac_ros.nodes.realtime import apply_scheduling\n'
        + POLICIES +
        'stop = threading.Event()\n'
        'early = threading.Thread(target=stop.wait); early.start()\n'
        'done = apply_scheduling(9, True)\n'
        'late = threading.Thread(target=stop.wait); late.start()\n'
        'seen = policies(); n = len(os.listdir("/proc/self/task")); stop.set()\n'
        'print(json.dumps([seen, n, done.describe(), list(done.refused)]))')
    seen, threads, text, refused = got
    assert threads == 3 and seen == [[os.SCHED_FIFO, 9]]     # main, early and late
    assert text == 'SCHED_FIFO 9, memory locked' and refused == []


def test_a_refused_priority_is_reported_and_each_thread_put_back_as_it_was(monkeypatch):
    calls = []
    was = {101: (os.SCHED_RR, 5), 102: (os.SCHED_OTHER, 0), 103: (os.SCHED_OTHER, 0)}

    def setscheduler(tid, policy, param):
        calls.append((tid, policy, param.sched_priority))
        if tid == 102 and policy == os.SCHED_FIFO:
            raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(realtime, '_threads', lambda: [101, 102, 103])
    monkeypatch.setattr(realtime.os, 'sched_setscheduler', setscheduler)
    monkeypatch.setattr(realtime.os, 'sched_getscheduler', lambda tid: was[tid][0])
    monkeypatch.setattr(realtime.os, 'sched_getparam',
                        lambda tid: os.sched_param(was[tid][1]))
    got = realtime.apply_scheduling(30, False)
    assert got.refused == ('thread_priority 30 refused: Operation not permitted',)
    assert (got.policy, got.priority, got.memory_locked) == ('rr', 5, False)
    assert calls[:2] == [(101, os.SCHED_FIFO, 30), (102, os.SCHED_FIFO, 30)]
    # all or none: the one changed (and the one refused) back on its own policy; 103 untouched
    assert calls[2:] == [(101, os.SCHED_RR, 5), (102, os.SCHED_OTHER, 0)]
    assert got.describe() == 'SCHED_RR 5; thread_priority 30 refused: Operation not permitted'


@needs_fifo
def test_reset_puts_every_thread_back_on_the_normal_scheduler():
    got = in_child(
        'import json, os, threading\n'
        'from pnac_ros.nodes.realtime import apply_scheduling, reset_scheduling\n'
        + POLICIES +
        'stop = threading.Event()\n'
        'other = threading.Thread(target=stop.wait); other.start()\n'
        'apply_scheduling(9, False); raised = policies()\n'
        'error = reset_scheduling(); seen = policies(); stop.set()\n'
        'print(json.dumps([raised, error, seen]))')
    assert got == [[[os.SCHED_FIFO, 9]], '', [[os.SCHED_OTHER, 0]]]


def test_a_refused_memory_lock_is_reported(monkeypatch):
    class Libc:
        def mlockall(self, flags):
            assert flags == 3                   # MCL_CURRENT | MCL_FUTURE
            return -1
    monkeypatch.setattr(realtime.ctypes, 'CDLL', lambda name, use_errno: Libc())
    monkeypatch.setattr(realtime.ctypes, 'get_errno', lambda: 12)
    got = realtime.apply_scheduling(0, True)
    assert not got.memory_locked
    assert got.refused == (f'lock_memory refused: {os.strerror(12)}',)


@needs_fifo
@pytest.mark.timeout(200)
def test_the_simulator_and_controller_run_at_their_priority_with_the_same_gains(
        ros_env, tmp_path):
    params = yaml.safe_load((ROOT / 'config' / 'ubot.yaml').read_text())
    params['/**']['ros__parameters']['diagnostics_period'] = 0.1
    for node in ('simulator', 'controller'):
        params.setdefault(node, {}).setdefault('ros__parameters', {}).update(
            thread_priority=7, lock_memory=True)
    path = tmp_path / 'ubot.yaml'
    path.write_text(yaml.safe_dump(params))
    with Bringup(['--episodes', '2', '--params', str(path), '--out', str(tmp_path / 'run')],
                 ros_env) as run:
        assert run.wait(Deadline(160).left()) == 0, '\n'.join(run.lines)
    for role in ('simulator', 'controller'):
        assert any(line.startswith(role) and 'scheduling: SCHED_FIFO 7, memory locked' in line
                   for line in run.lines), '\n'.join(run.lines)
    seen = {}
    bag = read_bag(tmp_path / 'run' / 'run.mcap', topics=['/diagnostics'])
    for message in bag.messages:
        for status in decode(message).status:
            seen.setdefault(status.name, set()).add(status_values(status).get('scheduling'))
    assert seen['pnac_ros/simulator'] == seen['pnac_ros/controller'] == {
        'SCHED_FIFO 7, memory locked'}
    assert seen['pnac_ros/learner'] == {None}          # the learner keeps the normal one
    record = run_trial(load_parameters('ubot.yaml'), 0, 2)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['published_gains'] == record['gains'] + [record['final_gains']]
