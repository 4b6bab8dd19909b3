"""`pnac monitor` against a running graph and without one: snapshot, live screen, Ctrl-C."""

import json
import signal
import subprocess
import sys

from pnac_ros.cli import main
from processes import Bringup, Deadline, wait_until
import pytest


def _once(ros_env, *args, timeout=60):
    """Run `pnac monitor --once ARGS` as a process of its own; return its CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'pnac_ros.cli', 'monitor', '--once', *args],
                          env=ros_env, capture_output=True, text=True, timeout=timeout)


NODES = {'simulator', 'controller', 'learner', 'bringup'}


def _complete(snap):
    """Return True once a snapshot shows the whole graph (discovery may lag under load)."""
    if snap.returncode != 0:
        return False
    s = json.loads(snap.stdout)
    step = {t['name']: t for t in s['topics']}.get('/pnac/step', {})
    return (NODES <= set(s['nodes']) and 'pnac_ros/controller' in s['diagnostics']
            and step.get('messages', 0) > 0 and s.get('region_source') == '/pnac/safe_region'
            and all('inside' in (s['gains'].get(k) or {}) for k in ('published', 'applied')))


@pytest.mark.timeout(240)
def test_monitor_snapshot_of_a_running_graph(ros_env, tmp_path):
    budget = Deadline(200)
    with Bringup(['--task', 'arm', '--episodes', '500', '--no-record', '--out',
                  str(tmp_path / 'run')], ros_env) as run:
        run.wait_for(r'episode 2/500', budget.left())
        # a snapshot shows what was discovered within its window: take snapshots until one
        # shows every node and the controller's diagnostics (bounded by the budget)
        while True:
            snap = _once(ros_env, '--json', '--window', '2', timeout=40)
            if _complete(snap) or budget.left() < 100:
                break
        with Bringup(['monitor', '--period', '0.5'], ros_env, module='pnac_ros.cli') as live:
            # screens refresh until /pnac/step has been discovered and shown
            live.wait_for(r'^/pnac/step +sensor_msgs/msg/JointState', budget.left())
            live.wait_for(r'^published gains: \[', budget.left())
            screens = len([x for x in live.lines if 'pnac monitor:' in x])
            wait_until(lambda: sum('pnac monitor:' in x for x in live.lines) > screens,
                       budget.left(), 'a refreshed screen')
            live.process.send_signal(signal.SIGINT)
            assert live.wait(budget.left()) == 0, '\n'.join(live.lines[-40:])
        screen = '\n'.join(live.lines)
        run.process.send_signal(signal.SIGINT)
        assert run.wait(budget.left()) == 130, '\n'.join(run.lines[-40:])   # interrupted
    assert snap.returncode == 0, snap.stderr
    assert _complete(snap), snap.stdout
    s = json.loads(snap.stdout)
    topics = {t['name']: t for t in s['topics']}
    assert topics['/pnac/step']['type'] == 'sensor_msgs/msg/JointState'
    assert topics['/pnac/step']['rate_hz'] > 0 and topics['/pnac/step']['publishers'] == 1
    assert topics['/pnac/gains']['type'] == 'std_msgs/msg/Float64MultiArray'
    for key in ('published', 'applied'):
        g = s['gains'][key]
        assert len(g['values']) == 24 and g['inside'] and g['margin'] >= 0
    assert s['region_source'] == '/pnac/safe_region'
    assert s['episode']['episode'] >= 2
    assert s['diagnostics']['pnac_ros/controller']['level'] == 'OK', s
    assert screen.count('pnac monitor:') >= 2


@pytest.mark.timeout(150)
def test_ctrl_c_ends_the_live_monitor_cleanly_whenever_it_comes(ros_env):
    """
    SIGINT ends the view between callbacks; nothing it interrupts is an error.

    The signal comes after the first screen, and after the 2nd, 4th and 8th refresh (every
    0.05 s, so it lands anywhere in a refresh); an rclpy call failing after a shutdown from
    outside is made to happen in the test below.
    """
    budget = Deadline(120)
    for screens in (1, 2, 4, 8):
        with Bringup(['monitor', '--period', '0.05'], ros_env, module='pnac_ros.cli') as live:
            wait_until(lambda: sum('pnac monitor:' in x for x in live.lines) >= screens,
                       budget.left(), f'{screens} screens')
            live.process.send_signal(signal.SIGINT)
            code = live.wait(budget.left())
        assert code == 0 and not any('Traceback' in x for x in live.lines), (
            f'after {screens} screens: exit {code}\n' + '\n'.join(live.lines[-30:]))


def test_monitor_treats_an_rclpy_error_after_shutdown_as_the_interrupt(ros_env, monkeypatch):
    """Deterministic form of the race above; an error while rclpy is still up propagates."""
    import rclpy
    from pnac_ros.wire import rclpy_tools as runner
    from rclpy.signals import get_current_signal_handlers_options, SignalHandlerOptions

    def shut_down_then_fail(executor, seconds, until=None):
        rclpy.shutdown()                  # what rclpy's SIGINT handler does
        raise RuntimeError('failed to create timer: the given context is not valid')
    monkeypatch.setattr(runner, 'drain', shut_down_then_fail)
    assert main(['monitor', '--period', '0.1']) == 0

    def fail(executor, seconds, until=None):
        # the view's own flag handles SIGINT, not rclpy's handler (see run_command)
        assert get_current_signal_handlers_options() == SignalHandlerOptions.NO
        raise RuntimeError('a real fault')
    monkeypatch.setattr(runner, 'drain', fail)
    with pytest.raises(RuntimeError, match='a real fault'):
        main(['monitor', '--period', '0.1'])
    # rclpy.try_shutdown() alone would leave rclpy's SIGINT/SIGTERM handlers in this process
    assert get_current_signal_handlers_options() == SignalHandlerOptions.NO


def test_monitor_without_a_graph_says_so(ros_env):
    snap = _once(ros_env, '--timeout', '1')
    assert snap.returncode == 1 and 'no pnac topic found within 1 s' in snap.stderr
