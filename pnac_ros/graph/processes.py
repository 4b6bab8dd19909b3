"""
Child processes of `pnac bringup`: one per node, with prefixed output and a clean stop.

Each node runs as ``python -m pnac_ros.nodes.<role> --ros-args --params-file FILE -p ...``
(each value also as ``-p <role>:name:=value``, so it wins over the file's node section)
in its own session (so a Ctrl-C on the terminal reaches only bringup, which forwards it).
Its stdout and stderr are merged and every line is printed as ``<role> | line``. A node
that ignores SIGINT and SIGTERM is asked for its Python stacks (SIGUSR1, which the nodes'
faulthandler answers: pnac_ros.nodes.runner) before it is killed, so the log says where it
hung.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from pnac_ros.nodes.runner import PARENT_ENV, STACKS_SIGNAL

__all__ = ['NodeProcess', 'Printer', 'ros_arguments']


class Printer:
    """Print whole lines from several threads, each prefixed with its source."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stdout
        self.lock = threading.Lock()
        self.width = 10

    def line(self, source, text):
        """Print one line as ``source | text``."""
        with self.lock:
            self.stream.write(f'{source:<{self.width}}| {text}\n')
            self.stream.flush()


def _value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(str(v) for v in value) + ']'
    return str(value) if value != '' else "''"      # YAML: the empty string


def ros_arguments(params_file, overrides, node=None):
    """
    Return ``--ros-args --params-file FILE -p [node:]name:=value ...``.

    With `node` every value is given for that node by name as well: rclpy lets a node's
    own section of the file (``learner: ros__parameters: algorithm: pnac``) win over a
    ``-p name:=value``, which counts as ``/**``, so without the name an override of a key
    the file sets for that node would be silently ignored.
    """
    args = ['--ros-args', '--params-file', str(params_file)]
    for name, value in overrides.items():
        args += ['-p', f'{name}:={_value(value)}']
        if node:
            args += ['-p', f'{node}:{name}:={_value(value)}']
    return args


class NodeProcess:
    """One node in a child process (``command`` replaces the node's own command line)."""

    def __init__(self, role, params_file, overrides, printer, env=None, command=None):
        self.role, self.printer = role, printer
        self.command = command or [sys.executable, '-m', f'pnac_ros.nodes.{role}'] + \
            ros_arguments(params_file, overrides, role)
        env = dict(os.environ if env is None else env)
        # The nodes import the same pnac_ros as bringup (also from an uninstalled checkout).
        here = str(Path(__file__).resolve().parents[2])
        env['PYTHONPATH'] = os.pathsep.join([here] + [p for p in env.get(
            'PYTHONPATH', '').split(os.pathsep) if p and p != here])
        env.setdefault('PYTHONUNBUFFERED', '1')
        env[PARENT_ENV] = str(os.getpid())     # the node stops when bringup is gone
        env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
        self.process = subprocess.Popen(self.command, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        env=env, start_new_session=True)
        self.pid = self.process.pid
        self.stacks = threading.Event()     # set when the node prints its stacks
        self.reader = threading.Thread(target=self._pump, name=f'{role}-output', daemon=True)
        self.reader.start()

    def _pump(self):
        for raw in self.process.stdout:
            text = raw.decode(errors='replace').rstrip('\n')
            self.printer.line(self.role, text)
            if text.endswith('(most recent call first):'):
                self.stacks.set()
        self.process.stdout.close()

    def poll(self):
        """Return the exit code, or None while the process runs."""
        return self.process.poll()

    def signal(self, signum):
        """Send `signum` to the process if it still runs."""
        if self.process.poll() is None:
            try:
                self.process.send_signal(signum)
            except ProcessLookupError:
                pass

    def stop(self, timeout=10.0, interrupted=False):
        """
        Stop the process: SIGINT, then SIGTERM, then SIGKILL; return its exit code.

        ``interrupted``: SIGINT was sent already (it is not sent twice).
        """
        for signum, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0),
                             (signal.SIGKILL, 3.0)):
            if self.process.poll() is not None:
                break
            if signum == signal.SIGKILL:
                self._dump_stacks()
            if not (interrupted and signum == signal.SIGINT):
                self.signal(signum)
            try:
                self.process.wait(wait)
            except subprocess.TimeoutExpired:
                self.printer.line('bringup', f'{self.role} did not stop on '
                                  f'{signal.Signals(signum).name}')
        self.reader.join(timeout=2.0)
        return self.process.poll()

    def _dump_stacks(self, timeout=2.0):
        """Ask the hung node for its Python stacks; wait (bounded) until they are printed."""
        self.printer.line('bringup', f'{self.role}: its stacks before SIGKILL:')
        self.signal(STACKS_SIGNAL)
        if self.stacks.wait(timeout):
            end = time.monotonic() + 0.5        # the rest of the dump follows its first line
            while time.monotonic() < end and self.process.poll() is None:
                time.sleep(0.05)
