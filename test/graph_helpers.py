"""Helpers of the ROS graph tests: a probe node and the graph on an executor thread."""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from pnac_ros.wire import messages, qos
from pnac_ros.wire.diagnostics import level_name, status_values
from pnac_ros.wire.rclpy_tools import make_executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

CONFIG = __import__('pathlib').Path(__file__).resolve().parents[1] / 'config'


class Probe(Node):
    """Record what the graph publishes: gains, applied gains, diagnostics, stamps."""

    def __init__(self, **kwargs):
        super().__init__('probe', **kwargs)
        self.gains, self.applied, self.diagnostics = [], [], []
        self.step_stamps, self.joint_stamps, self.clocks, self.commands = [], [], 0, []
        self.command_times = []         # time.monotonic() at which each command arrived
        self.create_subscription(Float64MultiArray, 'pnac/gains', self.on_gains,
                                 qos.LATCHED_LOG)
        self.create_subscription(Float64MultiArray, 'pnac/applied_gains', self.on_applied,
                                 qos.LATCHED_LOG)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics,
                                 qos.DIAGNOSTICS)
        self.create_subscription(JointState, 'pnac/step', self.on_step, qos.STEP)
        self.create_subscription(JointState, 'joint_states', self.on_joint, qos.STATE)
        self.create_subscription(Clock, '/clock', self.on_clock, qos.CLOCK)
        self.create_subscription(Float64MultiArray, 'pnac/command', self.on_command,
                                 qos.COMMAND)
        self.region = None
        self.create_subscription(Float64MultiArray, 'pnac/safe_region', self.on_region,
                                 qos.LATCHED)

    def on_gains(self, msg):
        self.gains.append((messages.parse_tag(msg)[1], list(msg.data)))

    def on_applied(self, msg):
        self.applied.append((messages.parse_tag(msg)[1], list(msg.data)))

    def on_diagnostics(self, msg):
        for s in msg.status:
            self.diagnostics.append((s.name, level_name(s.level), s.message, status_values(s)))

    def on_step(self, msg):
        self.step_stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))

    def on_joint(self, msg):
        self.joint_stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))

    def on_clock(self, msg):
        self.clocks += 1

    def on_command(self, msg):
        self.command_times.append(time.monotonic())
        self.commands.append((messages.parse_tag(msg)[1], list(msg.data)))

    def on_region(self, msg):
        self.region = (msg.layout, messages.region_from_message(msg))

    def by_episode(self, items):
        """Return the values of episode-tagged messages in episode order."""
        tagged = {f['episode']: v for f, v in items if 'episode' in f}
        return [tagged[k] for k in sorted(tagged)]


class StepPlayer:
    """Publish synthetic /pnac/step records ((episode, t, r, flags, a, obs) tuples)."""

    def __init__(self, node, n_actions, n_obs, task='ubot'):
        self.pub = node.create_publisher(JointState, 'pnac/step', qos.STEP)
        self.encoder = messages.StepEncoder(messages.step_names(n_actions, n_obs), task)

    def play(self, records):
        """Publish every record, stamped t x 10 ms."""
        for episode, t, r, flags, a, obs in records:
            self.pub.publish(self.encoder.encode(messages.time_msg(t * 10_000_000), episode,
                                                 t, r, flags, a, obs))


def _bench(context, make_node, stand_in, make_io):
    """Start a controller, make_node(), a probe and node `stand_in` with make_io(it)."""
    from pnac_ros.nodes.controller import ControllerNode
    controller = ControllerNode(context=context)
    node = make_node()
    probe = Probe(context=context)
    other = Node(stand_in, context=context)
    io = make_io(other)
    spinner = Spinner(context, [controller, node, probe, other])
    return controller, node, probe, other, io, spinner


def _overrides(values):
    return [Parameter(k, value=v) for k, v in values.items()]


def learner_bench(context, n_actions, n_obs, **learner_parameters):
    """
    Start a controller, a learner, a probe and a synthetic plant on one spinner.

    The learner's first gains wait for the controller and the probe; the plant publishes
    /pnac/step through its StepPlayer. Returns them all as attributes.
    """
    from types import SimpleNamespace
    from pnac_ros.nodes.learner import LearnerNode
    values = dict({'gains_readers': ['controller', 'probe']}, **learner_parameters)
    controller, learner, probe, plant, player, spinner = _bench(
        context, lambda: LearnerNode(context=context, parameter_overrides=_overrides(values)),
        'plant', lambda node: StepPlayer(node, n_actions, n_obs))
    return SimpleNamespace(controller=controller, learner=learner, probe=probe, plant=plant,
                           player=player, spinner=spinner)


def plant_bench(context, simulator_class, **simulator_parameters):
    """
    Start a controller, a simulator, a probe and a stand-in learner on one spinner.

    The stand-in has only a gains publisher (``gains``, latched), as a learner would: the
    test publishes the gains it wants. Returns them all as attributes.
    """
    from types import SimpleNamespace
    values = dict({'wait_for_nodes': ['controller', 'probe']}, **simulator_parameters)
    controller, sim, probe, _, gains, spinner = _bench(
        context, lambda: simulator_class(context=context,
                                         parameter_overrides=_overrides(values)),
        'learner', lambda node: node.create_publisher(Float64MultiArray, 'pnac/gains',
                                                      qos.LATCHED))
    return SimpleNamespace(controller=controller, sim=sim, probe=probe, gains=gains,
                           spinner=spinner)


class QueuedHandle:
    """A subscription's handle: take_message pops what is queued (None when empty)."""

    def __init__(self, queued):
        self.queued, self.raw = list(queued), []      # raw: the flag of each take

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def take_message(self, msg_type, raw):
        self.raw.append(raw)
        return (self.queued.pop(0), None) if self.queued else None


def queued_subscription(queued, callback, msg_type=None, raw=False):
    """Return a stand-in subscription with `queued` messages, handed to callback(msg)."""
    return type('Sub', (), {'handle': QueuedHandle(queued), 'msg_type': msg_type, 'raw': raw,
                            'callback': staticmethod(callback)})()


class Spinner:
    """Spin an executor on a background thread until stopped (every wait has a deadline)."""

    def __init__(self, context, nodes):
        self.executor = make_executor(context)
        self.nodes = list(nodes)
        for node in self.nodes:
            self.executor.add_node(node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for(self, predicate, timeout, what='condition'):
        """Wait until predicate() holds; AssertionError after `timeout` seconds."""
        end = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < end, f'timed out after {timeout} s waiting for {what}'
            time.sleep(0.02)

    def close(self):
        """Stop the thread, then destroy every node."""
        self._stop.set()
        self.thread.join(timeout=10)
        assert not self.thread.is_alive(), 'executor thread did not stop'
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()


def graph_nodes(context, overrides, probe=True, controller=None):
    """
    Create controller, learner, simulator (and a probe); overrides: role -> {name: value}.

    ``controller``: a subclass of ControllerNode to create instead (one that records).
    """
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.nodes.learner import LearnerNode
    from pnac_ros.nodes.simulator import SimulatorNode
    nodes = [Probe(context=context)] if probe else []
    for cls in (controller or ControllerNode, LearnerNode, SimulatorNode):
        values = overrides.get(cls.ROLE, {})
        nodes.append(cls(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()]))
    return nodes


class GraphContext:
    """An rclpy Context of `domain` initialised with ``--params-file`` (a with-block)."""

    def __init__(self, domain, params_file=None):
        import rclpy
        from rclpy.context import Context
        self.context = Context()
        args = ['--ros-args', '--params-file', str(params_file)] if params_file else []
        rclpy.init(args=args, context=self.context, domain_id=domain)

    def __enter__(self):
        return self.context

    def __exit__(self, *exc):
        import rclpy
        rclpy.try_shutdown(context=self.context)


def mean_action_residuals(bag, spec, gains):
    """
    Return {episode: [max |command - K e| per step]} of a recorded run's /pnac/command.

    `gains` maps each plant episode to the gains its commands were computed with; K e is
    the policy's mean action at the recorded state (0 everywhere: no exploration draw).
    """
    import numpy as np
    from pnac_ros.bags.reader import read_bag
    from rclpy.serialization import deserialize_message
    contents = read_bag(bag, topics=['/pnac/step', '/pnac/command'])
    decoder, policy = messages.StepDecoder(), spec.make_policy(1.0)
    states, out = {}, {}
    for m in contents.messages:     # every state first: a command may be logged before it
        if m.topic == '/pnac/step':
            r = decoder.decode(deserialize_message(m.data, JointState))
            states[(r.episode, r.step)] = r.obs
    for m in contents.messages:
        if m.topic != '/pnac/command':
            continue
        msg = deserialize_message(m.data, Float64MultiArray)
        fields = messages.parse_tag(msg)[1]
        if 'step' not in fields:
            continue                    # the final safe command
        e, t = fields['episode'], fields['step']
        mean = policy.mean(gains[e], spec.features(states[(e, t)]))
        out.setdefault(e, []).append(float(np.max(np.abs(np.array(msg.data) - mean))))
    return out
