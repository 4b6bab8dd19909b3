"""`pnac monitor` against a running graph and without one: snapshot, live screen, Ctrl-C."""

import json
import signal
import subprocess
import sys
import time

from pnac_ros.cli import main
from processes import Bringup
import pytest


def _once(ros_env, *args, timeout=60):
    """Run `pnac monitor --once ARGS` as a process of its own; return its CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'pnac_ros.cli', 'monitor', '--once', *args],
                          env=ros_env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.timeout(240)
def test_monitor_snapshot_of_a_running_graph(ros_env, tmp_path):
    run = Bringup(['--task', 'arm', '--episodes', '500', '--no-record', '--out',
                   str(tmp_path / 'run')], ros_env)
    try:
        run.wait_for(r'episode 2/500', 60)
        # a snapshot shows the /diagnostics of the nodes discovered within its window: under
        # load the controller's participant can be discovered later, so up to 3 snapshots
        for _ in range(3):
            snap = _once(ros_env, '--json', '--window', '3', timeout=40)
            if snap.returncode != 0 or 'pnac_ros/controller' in json.loads(
                    snap.stdout)['diagnostics']:
                break
        live = Bringup(['monitor', '--period', '0.5'], ros_env, module='pnac_ros.cli')
        try:        # screens refresh until /pnac/step has been discovered and shown
            live.wait_for(r'^/pnac/step +sensor_msgs/msg/JointState', 60)
            live.wait_for(r'^published gains: \[', 60)
            end = time.monotonic() + 30
            while sum('pnac monitor:' in x for x in live.lines) < 2:   # a refreshed screen
                assert time.monotonic() < end, 'the screen was not refreshed'
                time.sleep(0.1)
        finally:
            live.process.send_signal(signal.SIGINT)
        assert live.wait(30) == 0
        screen = '\n'.join(live.lines)
    finally:
        run.process.send_signal(signal.SIGINT)
        run.wait(40)
    assert snap.returncode == 0, snap.stderr
    s = json.loads(snap.stdout)
    topics = {t['name']: t for t in s['topics']}
    assert topics['/pnac/step']['type'] == 'sensor_msgs/msg/JointState'
    assert topics['/pnac/step']['rate_hz'] > 10 and topics['/pnac/step']['publishers'] == 1
    assert topics['/pnac/gains']['type'] == 'std_msgs/msg/Float64MultiArray'
    # node names come from ros_discovery_info, which may lag under load: at least one
    assert {'simulator', 'controller', 'learner', 'bringup'} & set(s['nodes'])
    for key in ('published', 'applied'):
        g = s['gains'][key]
        assert len(g['values']) == 24 and g['inside'] and g['margin'] >= 0
    assert s['region_source'] == '/pnac/safe_region'
    assert s['episode']['episode'] >= 2
    assert s['diagnostics'].get('pnac_ros/controller', {}).get('level') == 'OK', s
    assert screen.count('pnac monitor:') >= 2


@pytest.mark.timeout(150)
def test_ctrl_c_ends_the_live_monitor_cleanly_whenever_it_comes(ros_env):
    """SIGINT shuts rclpy's context down; an rclpy call it cuts short is not an error."""
    for delay in (0.0, 0.13, 0.27, 0.41, 0.55, 0.69, 0.83, 0.97):
        live = Bringup(['monitor', '--period', '0.05'], ros_env, module='pnac_ros.cli')
        try:
            live.wait_for(r'pnac monitor:', 30)
            time.sleep(delay)
        finally:
            live.process.send_signal(signal.SIGINT)
        code = live.wait(30)
        assert code == 0 and not any('Traceback' in x for x in live.lines), (
            f'after {delay} s: exit {code}\n' + '\n'.join(live.lines[-30:]))


def test_monitor_treats_an_rclpy_error_after_shutdown_as_the_interrupt(ros_env, monkeypatch):
    """Deterministic form of the race above; an error while rclpy is still up propagates."""
    import rclpy
    from pnac_ros.nodes import runner
    from rclpy.signals import get_current_signal_handlers_options, SignalHandlerOptions

    def shut_down_then_fail(executor, seconds, until=None):
        rclpy.shutdown()                  # what rclpy's SIGINT handler does
        raise RuntimeError('failed to create timer: the given context is not valid')
    monkeypatch.setattr(runner, 'drain', shut_down_then_fail)
    assert main(['monitor', '--period', '0.1']) == 0

    def fail(executor, seconds, until=None):
        assert get_current_signal_handlers_options() == SignalHandlerOptions.ALL
        raise RuntimeError('a real fault')
    monkeypatch.setattr(runner, 'drain', fail)
    with pytest.raises(RuntimeError, match='a real fault'):
        main(['monitor', '--period', '0.1'])
    # rclpy.try_shutdown() alone would leave rclpy's SIGINT/SIGTERM handlers in this process
    assert get_current_signal_handlers_options() == SignalHandlerOptions.NO


def test_monitor_without_a_graph_says_so(ros_env):
    snap = _once(ros_env, '--timeout', '1')
    assert snap.returncode == 1 and 'no pnac topic found within 1 s' in snap.stderr
