"""Child processes of the graph tests: bringup (and other commands) with their output."""

import os
import re
import subprocess
import sys
import threading
import time


class Bringup:
    """Run ``python -m MODULE ARGS`` (bringup by default); collect its output lines."""

    def __init__(self, args, env, module='pnac_ros.bringup'):
        cmd = [sys.executable, '-m', module] + args
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True, env=env)
        self.lines = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern, timeout):
        """Return the first match of `pattern` in the output; fail after `timeout` seconds."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m:
                    return m
            if self.process.poll() is not None and not self.reader.is_alive():
                break
            time.sleep(0.05)
        raise AssertionError(f'no {pattern!r} in the output:\n' + '\n'.join(self.lines))

    def wait(self, timeout):
        """Return the exit code; kill the process (and fail) after `timeout` seconds."""
        try:
            code = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            raise AssertionError('bringup did not exit:\n' + '\n'.join(self.lines)) from None
        self.reader.join(5)
        return code

    def pids(self):
        """Return {role: pid} of the nodes bringup reported starting."""
        return {m.group(1): int(m.group(2)) for m in (
            re.search(r'started (\w+) \(pid (\d+)\)', x) for x in self.lines) if m}


def gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False
