"""
rclpy helpers of every process of the package: the executor, bounded spinning, shutdown.

The executor is rclpy's EventsExecutor, driven by ``spin_until_future_complete`` or
``spin_once`` with a timeout: its ``spin()`` and the variant without a timeout busy-wait at
full CPU and ignore Ctrl-C here. PNAC_EXECUTOR=single selects the SingleThreadedExecutor,
which costs 8.4x the wall time per lock-step step of the one-process uBot graph (1341
against 159 us, medians of 3 alternating runs each: `python bench/profile_lockstep.py
--compare executor`).
Nodes (pnac_ros.nodes.runner), bringup, the bag tools and the live views share these.
"""

from collections.abc import Callable, Iterable
import os
import signal
import time
from types import FrameType
from typing import Any, TYPE_CHECKING

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.signals import uninstall_signal_handlers

if TYPE_CHECKING:
    from rclpy.context import Context
    from rclpy.subscription import Subscription

__all__ = ['drain', 'make_executor', 'shutdown', 'StopSignals', 'take_queued']


def make_executor(context: 'Context | None' = None) -> Executor:
    """Return the executor for a context (see the module docstring)."""
    if os.environ.get('PNAC_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def drain(executor: Executor, seconds: float, until: Callable[[], bool] | None = None) -> None:
    """Handle callbacks for `seconds` more (wall clock), or until `until()` is true."""
    end = time.monotonic() + seconds
    while time.monotonic() < end and not (until and until()):
        executor.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))


def take_queued(subscriptions: 'Iterable[Subscription]',
                stop: Callable[[], bool] | None = None) -> int:
    """
    Hand every message queued in `subscriptions` to its callback; return how many there were.

    The take of rclpy's executors, without a wait: a pass that returns 0 found every queue
    empty (the end of a drain once the writers are gone; no quiet spell to wait out).
    `stop()` true ends the pass early; a destroyed subscription is skipped. Callbacks take
    the message alone (every one of the package's).
    """
    took = 0
    for sub in subscriptions:
        while stop is None or not stop():
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
            except InvalidHandle:
                break
            if taken is None:
                break
            sub.callback(taken[0])
            took += 1
    return took


def shutdown() -> None:
    """
    Shut rclpy's default context down (if up) and remove rclpy's signal handlers.

    rclpy.try_shutdown() leaves the SIGINT/SIGTERM handlers of rclpy.init() installed: a
    command run in-process (tests, scripts) would leave the caller catching SIGTERM, and
    processes it forks after that (a multiprocessing pool) ignoring their terminate().
    """
    rclpy.try_shutdown()
    uninstall_signal_handlers()


class StopSignals:
    """
    Catch SIGINT and SIGTERM in a with-block; ``received`` is the latest one (None before).

    Nothing is raised: a loop checks ``received`` between callbacks, so no KeyboardInterrupt
    can land inside one. The handlers in place before the block are restored after it.
    """

    received: int | None
    saved: dict[signal.Signals, Any]

    def __enter__(self) -> 'StopSignals':
        self.received = None
        self.saved = {s: signal.signal(s, self._handle) for s in (signal.SIGINT,
                                                                  signal.SIGTERM)}
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.received = signum

    def __exit__(self, *exc: object) -> None:
        for s, handler in self.saved.items():
            signal.signal(s, handler)
