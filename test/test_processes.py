"""Node processes: stacks of a node that will not stop, startup objects frozen, stop signals."""

import gc
import io
import re
import signal
import sys
import threading
import time

from graph_helpers import CONFIG
from pnac_ros.graph.processes import NodeProcess, Printer
from pnac_ros.nodes import runner
from pnac_ros.nodes.runner import freeze_startup_objects, STACKS_SIGNAL, STOP_REQUESTED
import pytest

STUBBORN = """
import faulthandler, signal, time
faulthandler.register(signal.SIGUSR1, all_threads=True)
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('ready', flush=True)
def hang_here():
    while True:
        time.sleep(0.05)
hang_here()
"""


def wait_for(stream, pattern, seconds):
    """Wait (bounded) until the printed output matches `pattern`; return the output."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if re.search(pattern, stream.getvalue(), re.M):
            return stream.getvalue()
        time.sleep(0.02)
    raise AssertionError(f'no {pattern!r} within {seconds} s in:\n{stream.getvalue()}')


@pytest.mark.timeout(60)
def test_a_node_that_ignores_sigint_and_sigterm_prints_its_stacks_before_sigkill():
    out = io.StringIO()
    proc = NodeProcess('stubborn', None, {}, Printer(out),
                       command=[sys.executable, '-c', STUBBORN])
    wait_for(out, r'^stubborn +\| ready$', 30)
    assert proc.stop(timeout=0.5) == -9
    text = out.getvalue()
    for line in ('stubborn did not stop on SIGINT', 'stubborn did not stop on SIGTERM',
                 'stubborn: its stacks before SIGKILL:'):
        assert line in text
    # the stacks came from the node itself, before the kill: where it hung
    assert re.search(r'^stubborn +\| .*\(most recent call first\):$', text, re.M)
    assert re.search(r'^stubborn +\| +File "<string>", line \d+ in hang_here$', text, re.M)


@pytest.mark.timeout(90)
def test_a_running_node_answers_sigusr1_with_its_stacks_and_goes_on(ros_env, tmp_path):
    out = io.StringIO()
    proc = NodeProcess('simulator', CONFIG / 'ubot.yaml', {'start_timeout': 60.0},
                       Printer(out), env=ros_env)
    try:
        wait_for(out, r'simulator +\| .*lock-step', 60)         # the node is up
        proc.signal(STACKS_SIGNAL)
        wait_for(out, r'^simulator +\| .*\(most recent call first\):$', 30)
        wait_for(out, r'^simulator +\| +File ".*runner\.py", line \d+ in run_node$', 10)
        assert proc.poll() is None                              # printed, still running
    finally:
        code = proc.stop(timeout=20)
    assert code == 0, out.getvalue()


def test_a_node_freezes_its_startup_objects_so_collections_skip_them():
    class Cycle:
        pass
    keep = [Cycle() for _ in range(1000)]      # long-lived objects, as a node's are
    try:
        frozen = freeze_startup_objects()
        assert frozen == gc.get_freeze_count() >= len(keep)
        scanned = {id(o) for o in gc.get_objects()}     # what collections still look at
        assert not any(id(o) in scanned for o in keep)
        junk = Cycle()
        junk.me = junk                          # garbage made later is still collected
        del junk
        assert gc.collect() >= 1
    finally:
        gc.unfreeze()
    assert gc.get_freeze_count() == 0


def test_bringup_takes_every_last_message_though_uncounted_callbacks_come_between():
    from pnac_ros.graph.launch import _take_the_rest

    class Clock:
        now = 0.0

        def __call__(self):
            return self.now

    class Queue:
        """spin_once: the next queued callback at once, else its whole timeout."""

        def __init__(self, clock, events):
            self.clock, self.events, self.handled = clock, list(events), 0

        def spin_once(self, timeout_sec):
            if not self.events:
                self.clock.now += timeout_sec
                return
            self.clock.now += 0.001
            self.handled += self.events.pop(0)      # 0: a callback the monitor ignores

    clock = Clock()
    queue = Queue(clock, [0, 0, 1, 0, 1])   # /pnac/matched reports between the answers
    _take_the_rest(queue, queue, clock=clock)
    assert queue.handled == 2 and not queue.events


def completes_when_reentered(handler, seconds=5.0):
    """
    Run a signal handler with a second run of it landing at every line of the first.

    As a Python handler runs between two bytecodes of the main thread, a second signal
    (bringup's death sends one SIGTERM per thread of it) runs the handler again inside
    the first, wherever that is. Returns False if that blocked for `seconds`.
    """
    state = {'inside': False}

    def tracer(frame, event, arg):
        if event == 'line' and not state['inside']:
            state['inside'] = True
            handler(signal.SIGTERM, None)
            state['inside'] = False
        return tracer

    def run():
        sys.settrace(tracer)
        try:
            handler(signal.SIGTERM, None)
        finally:
            sys.settrace(None)
    worker = threading.Thread(target=run, daemon=True)     # left blocked if it deadlocks
    worker.start()
    worker.join(seconds)
    return not worker.is_alive()


def test_the_stop_signal_handler_survives_a_signal_inside_itself():
    STOP_REQUESTED.clear()
    try:
        assert completes_when_reentered(runner._on_stop_signal)
        assert STOP_REQUESTED.is_set()
    finally:
        STOP_REQUESTED.clear()
    # The harness catches the deadlock the node had: a handler calling threading.Event.set
    event = threading.Event()
    assert not completes_when_reentered(lambda signum, frame: event.set(), seconds=1.0)


def test_an_override_wins_over_the_node_section_of_the_parameter_file(tmp_path):
    """`pnac bringup --algorithm nac` with a file whose learner section says pnac."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from pnac_ros.graph.processes import ros_arguments
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    seed: 1\n'
                      'learner:\n  ros__parameters:\n    algorithm: pnac\n')
    seen = {}
    for node in (None, 'learner'):
        ctx = Context()
        rclpy.init(args=ros_arguments(params, {'algorithm': 'nac', 'seed': 2}, node),
                   context=ctx)
        try:
            n = Node('learner', context=ctx)
            seen[node] = {k: n._parameter_overrides[k].value for k in ('algorithm', 'seed')}
            n.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
    assert seen[None] == {'algorithm': 'pnac', 'seed': 2}      # rclpy: the section wins
    assert seen['learner'] == {'algorithm': 'nac', 'seed': 2}  # named: the override wins
