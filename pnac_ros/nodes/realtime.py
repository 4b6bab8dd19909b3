"""
Real-time scheduling of a node's process: SCHED_FIFO priority and locked memory.

The parameters ``thread_priority`` (0: the normal time-sharing scheduler; 1-99: SCHED_FIFO
at that priority) and ``lock_memory`` (mlockall of the present and future pages) are those
of ros2_control's controller_manager, and behave the same way: what the process may not do
(no CAP_SYS_NICE / rtprio limit, no CAP_IPC_LOCK / memlock limit, not Linux) is logged as a
warning and the node runs on without it. The priority is given to every thread of the
process (the middleware's own threads included: Linux schedules threads, not processes);
threads started later inherit it from the thread that starts them.
"""

import ctypes
import os
import sys
from typing import NamedTuple

__all__ = ['Scheduling', 'apply_scheduling', 'reset_scheduling']

_MCL_CURRENT, _MCL_FUTURE = 1, 2


class Scheduling(NamedTuple):
    """What a process got: its policy, priority, locked memory and what was refused."""

    policy: str         # 'fifo', 'rr' or 'other' (the kernel's SCHED_ names)
    priority: int       # the real-time priority, 0 for 'other'
    memory_locked: bool
    refused: tuple[str, ...]    # one reason per request that failed, [] when none did

    def describe(self):
        """Return a one-line summary for logs and /diagnostics."""
        text = (f'SCHED_{self.policy.upper()} {self.priority}' if self.policy != 'other' else
                'normal scheduler')
        text += ', memory locked' if self.memory_locked else ''
        return text + ''.join(f'; {r}' for r in self.refused)


def _threads():
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return [0]


def _set_policy(policy, priority, threads):
    """
    Put the threads on `policy` at `priority`, all or none; return the error or ''.

    A refusal part-way puts the threads already changed back on the policy each had.
    """
    before = {}
    try:
        for tid in threads:
            try:
                before[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid))
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
            except ProcessLookupError:      # a thread that ended meanwhile
                before.pop(tid, None)
    except OSError as exc:
        for tid, (was, param) in before.items():    # all or none: undo what was done
            try:
                os.sched_setscheduler(tid, was, param)
            except OSError:
                pass
        return exc.strerror or str(exc)
    return ''


def _fifo(priority, threads):
    """Give the threads SCHED_FIFO `priority` (all or none); return the error or ''."""
    if not hasattr(os, 'sched_setscheduler'):
        return f'thread_priority {priority} refused: no SCHED_FIFO on {sys.platform}'
    error = _set_policy(os.SCHED_FIFO, priority, threads)
    return f'thread_priority {priority} refused: {error}' if error else ''


def reset_scheduling():
    """
    Put every thread of this process on the normal scheduler; return the error or ''.

    For a process that measures with and without SCHED_FIFO in turn (the benchmarks); a
    node never goes back.
    """
    if not hasattr(os, 'sched_setscheduler'):
        return ''
    return _set_policy(os.SCHED_OTHER, 0, _threads())


def _lock():
    """Lock this process's present and future pages in RAM; return the error or ''."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            return ''
        err = ctypes.get_errno()
        return f'lock_memory refused: {os.strerror(err)}'
    except (OSError, AttributeError) as exc:
        return f'lock_memory refused: {exc}'


def _current(tid):
    """Return (policy, priority) of thread `tid` as the kernel has them."""
    try:
        policy = os.sched_getscheduler(tid)
        return ('fifo' if policy == os.SCHED_FIFO else 'rr' if policy == os.SCHED_RR else
                'other'), os.sched_getparam(tid).sched_priority
    except (OSError, AttributeError):
        return 'other', 0


def apply_scheduling(priority, lock_memory, skip=()):
    """
    Apply `thread_priority` and `lock_memory` to this process; return its Scheduling.

    Every thread but those in `skip` (thread ids) gets the priority. Priority 0 and
    lock_memory False change nothing (a process started under ``chrt`` keeps its policy).
    Nothing is raised: a refusal is in ``refused`` (the caller logs it). The policy and
    priority returned are those the kernel reports afterwards.
    """
    refused = []
    threads = [t for t in _threads() if t not in skip]
    if priority > 0:
        error = _fifo(int(priority), threads)
        refused += [error] if error else []
    locked = False
    if lock_memory:
        error = _lock()
        locked = not error
        refused += [error] if error else []
    policy, now = _current(threads[0] if threads else 0)
    return Scheduling(policy, now, locked, tuple(refused))
