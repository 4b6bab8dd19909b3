"""`pnac bringup`: the three nodes as processes (or in one), summary, signals, a dying node."""

import json
import os
from pathlib import Path
import re
import signal
import subprocess

from pnac_ros.bags.reader import read_bag
from pnac_ros.config.params import load_parameters
from pnac_ros.experiment.trial import run_trial
from processes import Bringup, Deadline, gone, wait_until
import pytest

ROOT = Path(__file__).resolve().parents[1]


def expected_gains(episodes, **overrides):
    record = run_trial(load_parameters('ubot.yaml', overrides=overrides), 0, episodes)
    return record, record['gains'] + [record['final_gains']]


ROLES = {'recorder', 'controller', 'learner', 'simulator'}


def recorded_counts(path):
    """Return {topic: messages} of the readable part of a bag being written (or {})."""
    from pnac_ros.bags.reader import BagError
    try:
        return dict(read_bag(path, partial=True).counts)
    except BagError:                    # not created yet, or no header written yet
        return {}


@pytest.mark.timeout(240)
def test_make_demo_is_a_multi_process_bringup_equal_to_run_trial_and_its_bag_audits_safe(
        ros_env, tmp_path):
    # The README's `make demo` recipe itself (in CI: on a fresh clone, after `make test`'s
    # setup), three episodes instead of forty: `pnac bringup --task ubot --algorithm pnac`.
    budget = Deadline(200)
    with Bringup([], ros_env, cwd=ROOT, command=[
            'make', '--no-print-directory', 'demo', 'EPISODES=3',
            f'OUT={tmp_path / "run"}']) as run:
        assert run.wait(budget.left()) == 0, '\n'.join(run.lines)
        nodes = run.started()
        assert {r for r, _ in nodes} == ROLES and len(nodes) == 4
        assert all(gone(pid) for _, pid in nodes)       # every node ended with the run
    record, expected = expected_gains(3)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['status'] == 'completed' and summary['processes'] == 'multi'
    assert summary['published_gains'] == expected                  # exactly run_trial's
    assert summary['returns'] == record['returns'] and summary['episodes'] == 3
    assert summary['gate'] is True and summary['gate_reported_by_controller'] == 'on'
    assert summary['all_published_inside_region'] and summary['all_applied_inside_region']
    assert summary['rejected_gain_messages'] == 0
    assert summary['applied_gains'][-1] == expected[-1]
    assert summary['exit_codes'] == dict.fromkeys(ROLES, 0)
    for name in ('returns.png', 'gain_trace.png', 'final_returns.png'):
        assert (tmp_path / 'run' / name).stat().st_size > 1000
    prefixes = {line.split('|')[0].strip() for line in run.lines if '|' in line}
    assert {'bringup', 'simulator', 'controller', 'learner'} <= prefixes
    assert any(re.match(r'bringup +\| episode 3/3: return', x) for x in run.lines)
    audit = subprocess.run([str(ROOT / '.venv' / 'bin' / 'pnac'), 'audit',
                            str(tmp_path / 'run' / 'run.mcap')], env=ros_env,
                           capture_output=True, text=True, timeout=60)
    assert audit.returncode == 0 and 'SAFE' in audit.stdout, audit.stdout + audit.stderr
    with Bringup(['--single-process', '--task', 'arm', '--episodes', '1', '--out',
                  str(tmp_path / 'run')], ros_env) as again:
        assert again.wait(budget.left()) == 0                       # never overwrites
    assert (tmp_path / 'run_1' / 'summary.json').is_file()


@pytest.mark.timeout(150)
@pytest.mark.parametrize('signum, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_every_node_cleanly(ros_env, tmp_path, signum, code):
    budget = Deadline(120)
    bag = tmp_path / 'run' / 'run.mcap'
    with Bringup(['--task', 'arm', '--episodes', '500', '--out', str(tmp_path / 'run')],
                 ros_env) as run:
        run.wait_for(r'episode 2/500', budget.left())
        # the signal comes once the recorder has written gains (it may lag behind the run)
        wait_until(lambda: recorded_counts(bag).get('/pnac/gains', 0) >= 2, budget.left(),
                   'two gains messages in the bag')
        pids = run.pids()
        assert set(pids) == ROLES
        run.process.send_signal(signum)
        assert run.wait(budget.left()) == code, '\n'.join(run.lines[-150:])
        assert all(gone(pid) for pid in pids.values())
    contents = read_bag(bag)                            # closed properly: footer, summary
    assert contents.complete and contents.problem is None
    assert contents.statistics.message_count > 0 and contents.counts['/pnac/gains'] >= 2
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['status'] == 'interrupted' and summary['episodes'] >= 1
    codes = {role: summary['exit_codes'].get(role) for role in pids}
    assert codes == dict.fromkeys(pids, 0), '\n'.join(run.lines[-150:])   # each cleanly


@pytest.mark.timeout(150)
def test_a_dying_node_makes_bringup_fail(ros_env, tmp_path):
    budget = Deadline(120)
    with Bringup(['--task', 'arm', '--episodes', '500', '--out', str(tmp_path / 'run')],
                 ros_env) as run:
        run.wait_for(r'episode 2/500', budget.left())
        pids = run.pids()
        assert set(pids) == ROLES
        os.kill(pids['learner'], signal.SIGKILL)        # a process this test started
        assert run.wait(budget.left()) == 1
        run.wait_for(r'node died: .*learner \(exit -9\)', 1)
        assert all(gone(pid) for pid in pids.values())
    assert json.loads((tmp_path / 'run' / 'summary.json').read_text())['status'] == 'failed'


@pytest.mark.timeout(120)
def test_single_process_nac_run_says_the_gate_is_off(ros_env, tmp_path):
    with Bringup(['--single-process', '--algorithm', 'nac', '--episodes', '2', '--out',
                  str(tmp_path / 'run')], ros_env) as run:
        assert run.wait(100) == 0, '\n'.join(run.lines)
    _, expected = expected_gains(2, algorithm='nac')
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['processes'] == 'single' and summary['published_gains'] == expected
    assert summary['gate'] is False and summary['gate_reported_by_controller'] == 'off'
    run.wait_for(r'WARNING: safety gate OFF', 1)
    run.wait_for(r'controller \| \[WARN\].*safety gate OFF', 1)
    run.wait_for(r'completed: 2 episodes.*gate OFF', 1)
