"""`pnac bringup`: the three nodes as processes (or in one), summary, signals, a dying node."""

import json
import os
import re
import signal

from pnac_ros.bags.reader import read_bag
from pnac_ros.experiment.trial import run_trial
from pnac_ros.params import load_parameters
from processes import Bringup, gone
import pytest


def expected_gains(episodes, **overrides):
    record = run_trial(load_parameters('ubot.yaml', overrides=overrides), 0, episodes)
    return record, record['gains'] + [record['final_gains']]


@pytest.mark.timeout(120)
def test_multi_process_bringup_equals_run_trial_and_writes_summary(ros_env, tmp_path):
    run = Bringup(['--episodes', '3', '--out', str(tmp_path / 'run')], ros_env)
    assert run.wait(100) == 0, '\n'.join(run.lines)
    record, expected = expected_gains(3)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['status'] == 'completed' and summary['processes'] == 'multi'
    assert summary['published_gains'] == expected                  # exactly run_trial's
    assert summary['returns'] == record['returns'] and summary['episodes'] == 3
    assert summary['gate'] is True and summary['gate_reported_by_controller'] == 'on'
    assert summary['all_published_inside_region'] and summary['all_applied_inside_region']
    assert summary['rejected_gain_messages'] == 0
    assert summary['applied_gains'][-1] == expected[-1]
    for name in ('returns.png', 'gain_trace.png', 'final_returns.png'):
        assert (tmp_path / 'run' / name).stat().st_size > 1000
    prefixes = {line.split('|')[0].strip() for line in run.lines if '|' in line}
    assert {'bringup', 'simulator', 'controller', 'learner'} <= prefixes
    assert any(re.match(r'bringup +\| episode 3/3: return', x) for x in run.lines)
    assert all(gone(pid) for pid in run.pids().values())
    again = Bringup(['--single-process', '--task', 'arm', '--episodes', '1', '--out',
                     str(tmp_path / 'run')], ros_env)
    assert again.wait(100) == 0                                     # never overwrites
    assert (tmp_path / 'run_1' / 'summary.json').is_file()


@pytest.mark.timeout(120)
@pytest.mark.parametrize('signum, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_every_node_cleanly(ros_env, tmp_path, signum, code):
    run = Bringup(['--task', 'arm', '--episodes', '500', '--out', str(tmp_path / 'run')],
                  ros_env)
    try:
        run.wait_for(r'episode 2/500', 60)
        pids = run.pids()
        assert set(pids) == {'recorder', 'controller', 'learner', 'simulator'}
        run.process.send_signal(signum)
        assert run.wait(40) == code
    finally:
        if run.process.poll() is None:
            run.process.kill()
    assert all(gone(pid) for pid in pids.values())
    bag = read_bag(tmp_path / 'run' / 'run.mcap')        # closed properly: footer, summary
    assert bag.complete and bag.problem is None and bag.statistics.message_count > 0
    assert bag.counts['/pnac/gains'] >= 2
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['status'] == 'interrupted' and summary['episodes'] >= 1
    assert all(c in (0, None) for role, c in summary['exit_codes'].items() if role in pids)


@pytest.mark.timeout(120)
def test_a_dying_node_makes_bringup_fail(ros_env, tmp_path):
    run = Bringup(['--task', 'arm', '--episodes', '500', '--out', str(tmp_path / 'run')],
                  ros_env)
    try:
        run.wait_for(r'episode 2/500', 60)
        pids = run.pids()
        os.kill(pids['learner'], signal.SIGKILL)        # a process this test started
        assert run.wait(40) == 1
    finally:
        if run.process.poll() is None:
            run.process.kill()
    run.wait_for(r'node died: .*learner \(exit -9\)', 1)
    assert all(gone(pid) for pid in pids.values())
    assert json.loads((tmp_path / 'run' / 'summary.json').read_text())['status'] == 'failed'


@pytest.mark.timeout(120)
def test_single_process_nac_run_says_the_gate_is_off(ros_env, tmp_path):
    run = Bringup(['--single-process', '--algorithm', 'nac', '--episodes', '2', '--out',
                   str(tmp_path / 'run')], ros_env)
    assert run.wait(100) == 0, '\n'.join(run.lines)
    _, expected = expected_gains(2, algorithm='nac')
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['processes'] == 'single' and summary['published_gains'] == expected
    assert summary['gate'] is False and summary['gate_reported_by_controller'] == 'off'
    run.wait_for(r'WARNING: safety gate OFF', 1)
    run.wait_for(r'controller \| \[WARN\].*safety gate OFF', 1)
    run.wait_for(r'completed: 2 episodes.*gate OFF', 1)
