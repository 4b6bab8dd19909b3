"""Child processes of the graph tests: bringup (and other commands) with their output."""

import glob
import os
import re
import signal
import subprocess
import sys
import threading
import time

STARTED = re.compile(r'started (\w+) \(pid (\d+)\)')


class Bringup:
    """
    Run ``python -m MODULE ARGS`` (bringup by default); collect its output lines.

    A with-block (or ``end()`` in a finally) ends bringup and every node it reported
    starting that still runs: the nodes run in sessions of their own, so killing bringup
    alone could leave them behind, loading the machine and the test's domain.
    """

    def __init__(self, args, env, module='pnac_ros.graph.bringup', command=None, cwd=None):
        cmd = command or [sys.executable, '-m', module] + args   # command: run that instead
        self.env = env
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True, env=env, cwd=cwd)
        self.lines = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.end()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern, timeout):
        """Return the first match of `pattern` in the output; fail after `timeout` seconds."""
        end = time.monotonic() + timeout
        while True:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m:
                    return m
            if self.process.poll() is not None and not self.reader.is_alive():
                break
            if time.monotonic() >= end:
                break
            time.sleep(0.05)
        raise AssertionError(f'no {pattern!r} within {timeout:g} s in the output:\n'
                             + '\n'.join(self.lines))

    def wait(self, timeout):
        """Return the exit code; end the process and its nodes (and fail) after `timeout` s."""
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.end()
            raise AssertionError(f'did not exit within {timeout:g} s:\n'
                                 + '\n'.join(self.lines)) from None
        self.reader.join(5)
        return code

    def pids(self):
        """Return {role: pid} of the nodes bringup reported starting (the latest per role)."""
        return dict(self.started())

    def started(self):
        """Return [(role, pid)] of every node bringup reported starting, respawns included."""
        return [(m.group(1), int(m.group(2))) for m in (
            STARTED.search(x) for x in list(self.lines)) if m]

    def end(self):
        """
        SIGKILL this process, then every node it reported starting that still runs.

        A node's pid is signalled only while it still is that node (its command line runs
        pnac_ros.nodes.<role> in this run's ROS domain), so a pid that ended and was reused
        by another process is left alone. Returns the [(role, pid)] that were killed.
        """
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(10)
        self.reader.join(5)             # every 'started' line that bringup printed
        killed = []
        for role, pid in self.started():
            if is_node(pid, role, self.env.get('ROS_DOMAIN_ID')):
                try:
                    os.kill(pid, signal.SIGKILL)
                    killed.append((role, pid))
                except ProcessLookupError:
                    pass
        return killed


def is_node(pid, role, domain=None):
    """Return True if process `pid` runs the pnac_ros node `role` (in ROS domain `domain`)."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            args = f.read().split(b'\0')
        if f'pnac_ros.nodes.{role}'.encode() not in args:
            return False
        if domain is None:
            return True
        with open(f'/proc/{pid}/environ', 'rb') as f:
            return f'ROS_DOMAIN_ID={domain}'.encode() in f.read().split(b'\0')
    except OSError:                     # gone (or not ours to read)
        return False


def gone(pid):
    """Return True if no process `pid` exists any more (a zombie still exists)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def ended(pid):
    """Return True if process `pid` has exited: gone, or a zombie not reaped yet."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rpartition(')')[2].split()[0] == 'Z'
    except OSError:
        return gone(pid)


def ros_logs(env, pids):
    """Return the ROS log files (ROS_LOG_DIR of `env`) of the processes `pids`, as text."""
    folder = env.get('ROS_LOG_DIR')
    parts = []
    for pid in pids:
        for path in sorted(glob.glob(os.path.join(folder or '', f'*_{pid}_*.log'))):
            with open(path, errors='replace') as f:
                parts.append(f'{path}:\n{f.read()}')
    return '\n'.join(parts)


def wait_gone(pids, timeout):
    """Wait until every pid in `pids` is gone; return those still there after `timeout` s."""
    end = time.monotonic() + timeout
    while True:
        left = [p for p in pids if not gone(p)]
        if not left or time.monotonic() >= end:
            return left
        time.sleep(0.05)


class Deadline:
    """One time budget shared by several waits: ``left()`` is what remains of it."""

    def __init__(self, seconds):
        self.end = time.monotonic() + seconds

    def left(self):
        """Return the remaining seconds (0 once the budget is spent)."""
        return max(0.0, self.end - time.monotonic())


def wait_until(predicate, timeout, what='condition'):
    """Wait until predicate() holds; AssertionError after `timeout` seconds."""
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f'timed out after {timeout:g} s waiting for {what}'
        time.sleep(0.05)
