"""
The uniform ``main`` of the pnac_ros nodes, and the executor loop they share.

A node class sets ``exit_code`` (None while it runs) when it is done or has failed; the
loop spins until then or until SIGINT / SIGTERM (which end the loop between callbacks;
the node then exits 0). The executor and its bounded spinning: pnac_ros.wire.rclpy_tools
(re-exported here for the nodes).
"""

import faulthandler
import gc
import os
import signal
import sys
import traceback

from pnac_ros.config.params import PARAMETERS
from pnac_ros.config.regions import ConfigError
from pnac_ros.nodes.matches import MatchAnnouncer, MATCHED_TOPIC
from pnac_ros.nodes.realtime import apply_scheduling
from pnac_ros.nodes.throttle import Throttle
from pnac_ros.wire.rclpy_tools import drain, make_executor, shutdown
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

__all__ = ['GraphNode', 'drain', 'make_executor', 'run_node', 'shutdown', 'spin_nodes',
           'STOP_REQUESTED']

EXIT_CONFIG = 2         # a bad parameter or configuration file
PARENT_ENV = 'PNAC_PARENT_PID'     # set by bringup: the node ends when that process does
_PR_SET_PDEATHSIG = 1
STACKS_SIGNAL = signal.SIGUSR1     # a node prints its Python stacks to stderr (faulthandler)


class StopFlag:
    """
    Set by SIGINT / SIGTERM in a node's process (run_node): a plain attribute, no lock.

    A Python signal handler runs in the main thread between two bytecodes: inside whatever
    that thread is doing, an earlier run of the same handler included. The kernel sends the
    parent-death SIGTERM once for every thread of a dying bringup (2-6 in a row, measured),
    and a ``threading.Event.set()`` here deadlocked a node at the second signal (on the
    Event's lock, held by the first, in the same thread). Setting an attribute cannot block.
    """

    def __init__(self):
        self._set = False

    def set(self):  # noqa: A003 - the name of threading.Event.set, which this replaces
        """Request the stop (safe in a signal handler, also re-entered)."""
        self._set = True

    def clear(self):
        """Forget a request (a new run in the same process)."""
        self._set = False

    def is_set(self):
        """Return True once a stop was requested."""
        return self._set


# A callback that waits (bounded) checks it and gives up, so that the node stops between
# callbacks soon after the signal.
STOP_REQUESTED = StopFlag()


def _on_stop_signal(signum, frame):
    STOP_REQUESTED.set()


def watch_parent():
    """
    Return a function that is True once the parent named by PNAC_PARENT_PID is gone.

    Set by bringup for the nodes it starts: on Linux the kernel also sends SIGTERM when the
    parent dies (prctl PR_SET_PDEATHSIG, even after a SIGKILL of bringup); the check of
    the parent pid covers the moment before that was set, and other systems.
    """
    pid = os.environ.get(PARENT_ENV, '')
    if not pid.isdigit():
        return lambda: False
    if sys.platform.startswith('linux'):
        try:
            import ctypes
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            pass
    return lambda: os.getppid() != int(pid)


class GraphNode(Node):
    """
    A node that can finish: ``exit_code`` (None while running) and the ``done`` future.

    ``DRAIN_SECONDS``: how long run_node keeps handling callbacks after the loop ends, at
    most (until ``drained()``: a recorder takes the messages still on their way before it
    closes its file).

    Every subscription and timer callback runs guarded: an exception is logged with its
    traceback and the callback's topic, counted (``callback_errors``) and passed to
    ``on_callback_error`` (by default: reported at ERROR on /diagnostics through the node's
    ``reporter``), and the node goes on instead of dying with its executor.
    """

    DRAIN_SECONDS = 0.0

    def __init__(self, name, **kwargs):
        self._early_readers = []    # Node's own (TimeSource's /clock with use_sim_time)
        super().__init__(name, **kwargs)
        self.exit_code = None
        self.done = Future()
        self.callback_errors, self.last_callback_error = 0, ''
        self.log_limits = Throttle()
        self.matches = MatchAnnouncer(self)     # before this class's readers (nodes.matches)
        for sub in self._early_readers:
            self.matches.add(sub)

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        """Create a subscription whose callback runs guarded (see the class docstring)."""
        def guarded(msg):
            self._guarded(callback, msg, where=f'subscription {topic}')
        sub = super().create_subscription(msg_type, topic, guarded, *args, **kwargs)
        if sub.topic_name == MATCHED_TOPIC:
            pass
        elif hasattr(self, 'matches'):
            self.matches.add(sub)
        else:
            self._early_readers.append(sub)
        return sub

    def create_timer(self, period, callback, *args, **kwargs):
        """Create a timer whose callback runs guarded (see the class docstring)."""
        def guarded():
            self._guarded(callback, where=f'timer {getattr(callback, "__name__", "")}')
        return super().create_timer(period, guarded, *args, **kwargs)

    def _guarded(self, callback, *args, where):
        try:
            callback(*args)
        except Exception as exc:         # noqa: B902 - any bug in a callback is reported
            self.callback_errors += 1
            self.last_callback_error = f'{where}: {type(exc).__name__}: {exc}'
            self.log_throttled('error', f'exception in {where}:\n{traceback.format_exc()}',
                               5.0, key=where)
            try:
                self.on_callback_error(self.last_callback_error)
            except Exception:           # noqa: B902 - reporting must not raise again
                pass

    def log_throttled(self, level, message, period, key=None):
        """
        Log `message` at `level` at most once per `period` seconds per key (nodes.throttle).

        `key` defaults to the calling line. A message that goes out after some were held
        back says how many.
        """
        if key is None:
            caller = sys._getframe(1)
            key = (caller.f_code, caller.f_lineno)
        if not self.log_limits.allow(key, period):
            return
        held = self.log_limits.held(key)
        note = f' ({held} more like it not logged since the last)' if held else ''
        getattr(self.get_logger(), level)(message + note)

    def apply_scheduling(self, p):
        """
        Apply the parameters thread_priority and lock_memory to this process (realtime).

        Sets ``scheduling`` (on /diagnostics from then on); a refusal is a warning.
        """
        self.scheduling = apply_scheduling(p['thread_priority'], p['lock_memory'])
        if p['thread_priority'] or p['lock_memory']:
            log = self.get_logger()
            (log.warning if self.scheduling.refused else log.info)(
                f'scheduling: {self.scheduling.describe()}')

    def on_callback_error(self, message):
        """Report a callback exception (default: ERROR on /diagnostics, if a reporter)."""
        reporter = getattr(self, 'reporter', None)
        if reporter is not None:        # its report turns ERROR for a new callback error
            reporter.report()

    def missing_readers(self, publisher, names):
        """
        Return what keeps the named nodes from reading `publisher`, [] when nothing does.

        Each node must have a subscription on the topic in the graph, and the publisher
        must be matched with at least as many subscriptions as there are names.
        """
        topic = publisher.topic_name
        have = {i.node_name for i in self.get_subscriptions_info_by_topic(topic)}
        missing = [f'{n} subscribed to {topic}' for n in names if n not in have]
        if not missing and publisher.get_subscription_count() < len(names):
            missing.append(f'{len(names)} matched subscriptions on {topic}')
        return missing

    def drained(self):
        """Return True when the drain after the loop may end early (default: never)."""
        return False

    def finish(self, code):
        """Record the exit code (the first one counts) and complete ``done``."""
        if self.exit_code is None:
            self.exit_code = code
            self.done.set_result(code)


def spin_nodes(executor, nodes, context=None, until=None, period=0.5):
    """
    Spin until a node finishes, `until()` is true or the context shuts down.

    The executor runs inside spin_until_future_complete with a timeout (EventsExecutor's
    variant without one busy-waits and ignores shutdown); `until` is checked each period.
    """
    ok = context.ok if context is not None else rclpy.ok
    any_done = Future()
    for node in nodes:
        if node.done.done():
            return
        node.done.add_done_callback(lambda _: any_done.done() or any_done.set_result(True))
    while ok() and not any_done.done() and not (until and until()):
        executor.spin_until_future_complete(any_done, timeout_sec=period)


def _help(role, summary):
    from pnac_ros.nodes.parameters import NODE_PARAMETERS, RUNTIME
    lines = [f'usage: {role} [--ros-args --params-file FILE -p NAME:=VALUE ...]', '',
             summary, '', 'parameters (* may be set at runtime):']
    for name in NODE_PARAMETERS[role]:
        spec = PARAMETERS[name]
        star = '*' if name in RUNTIME[role] else ' '
        limits = f' one of {list(spec.choices)}' if spec.choices else ''
        if spec.low is not None or spec.high is not None:
            limits += f' in [{spec.low if spec.low is not None else "-inf"}, ' \
                      f'{spec.high if spec.high is not None else "inf"}]'
        lines.append(f' {star} {name} (default {spec.default!r}){limits}: {spec.description}')
    return '\n'.join(lines)


def freeze_startup_objects():
    """
    Collect, then move every object alive now out of the collector's reach (gc.freeze).

    A node's imports and entities are some 80,000 objects; a full collection of them takes
    ~50 ms on these machines (bench/gc_pause.py), five control periods at 100 Hz, and
    Python runs one whenever enough survivors pile up. Frozen, they are never scanned again:
    the collections during the run look at what the run allocates. Returns how many froze.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def run_node(node_class, args=None):
    """Run one node in its own process: the body of every node's ``main``; returns exit code."""
    argv = sys.argv if args is None else args
    user = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if '-h' in user or '--help' in user:
        print(_help(node_class.ROLE, (node_class.__doc__ or '').strip()))
        return 0
    # SIGINT / SIGTERM only set a flag: the loop then stops between callbacks, instead of
    # rclpy's handler shutting the context down under a callback that is publishing.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    faulthandler.register(STACKS_SIGNAL, all_threads=True)  # works while stuck in C code
    STOP_REQUESTED.clear()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_stop_signal)
    orphaned = watch_parent()
    node = executor = None
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        freeze_startup_objects()
        stop = lambda: STOP_REQUESTED.is_set() or orphaned()    # noqa: E731
        if hasattr(node, 'drive'):      # a node that runs a sequence of its own (a tuner)
            node.drive(executor, stop)
        else:
            spin_nodes(executor, [node], until=stop, period=0.2)
        if orphaned() and not STOP_REQUESTED.is_set():
            node.get_logger().error('bringup (the parent process) is gone: stopping')
        drain(executor, node.DRAIN_SECONDS, until=node.drained)
        return node.exit_code or 0
    except ConfigError as exc:
        print(f'[{node_class.ROLE}] error: {exc}', file=sys.stderr, flush=True)
        return EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)    # a second Ctrl-C: let cleanup finish
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
