"""
The graph's topics: one table of name, message type, QoS profile, writers, readers, meaning.

Every topic the pnac_ros nodes publish or subscribe to by name is a row of ``TOPICS``;
``type_names.TOPIC_TYPES`` and the user guide's topic reference are built from it. ``qos``
names the writer's profile in ``pnac_ros.wire.qos`` (a reader may use a compatible
deeper one, e.g. ``GAINS_IN``). Publishers and subscribers are ROS node names: the
``simulator``, ``controller``, ``learner`` and ``recorder`` nodes, ``bringup`` (the monitor
node of ``pnac bringup``), ``foxglove`` (``pnac foxglove`` / ``--foxglove``) and
``operator`` (``pnac operator``). Not listed
per row: ``pnac_monitor`` (``pnac monitor``) subscribes to every topic that has a publisher,
and ``replay`` (``pnac replay``) publishes every topic of a bag. A joint task's own topics
(the plant's command topic, a reference or a reward topic) are named by its task file.
"""

from dataclasses import dataclass
from typing import Final

__all__ = ['FLOAT64_MULTI_ARRAY', 'Topic', 'TOPICS', 'topic']

FLOAT64_MULTI_ARRAY: Final = 'std_msgs/msg/Float64MultiArray'
_GRAPH: Final = ('simulator', 'controller', 'learner', 'recorder', 'bringup')


@dataclass(frozen=True)
class Topic:
    """
    One topic of the graph.

    ``name`` is absolute (``/pnac/step``), ``msg_type`` is ``pkg/msg/Type``, ``qos`` is
    the name of the writer's profile in ``pnac_ros.wire.qos``, ``publishers`` and
    ``subscribers`` are node names and ``meaning`` says in one line what a message is.
    """

    name: str
    msg_type: str
    qos: str
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    meaning: str


TOPICS: Final[tuple[Topic, ...]] = (
    Topic('/clock', 'rosgraph_msgs/msg/Clock', 'CLOCK', ('simulator',),
          ('controller', 'learner', 'recorder'),
          'simulated time: every control step in real time, every 0.1 s of sim time in '
          'lock-step (clock_period)'),
    Topic('/joint_states', 'sensor_msgs/msg/JointState', 'STATE', ('simulator',),
          ('recorder',), "the plant's joint positions and velocities every step, stamped "
          'with sim time'),
    Topic('/pnac/step', 'sensor_msgs/msg/JointState', 'STEP', ('simulator',),
          ('controller', 'learner', 'recorder', 'bringup', 'foxglove'),
          'the transition record of every state (episode, step, reward, flags, action, '
          'observation), the only input the learner learns from'),
    Topic('/pnac/command', FLOAT64_MULTI_ARRAY, 'COMMAND', ('controller',),
          ('simulator', 'recorder'),
          'the sampled action the controller applied, one per non-final state, tagged '
          '"command episode=k step=t"'),
    Topic('/pnac/gains', FLOAT64_MULTI_ARRAY, 'LATCHED', ('learner',),
          ('controller', 'bringup', 'recorder', 'foxglove'),
          "the learner's gains, at start and after every episode, tagged "
          '"gains episode=k seq=S mac=HEX"'),
    Topic('/pnac/recorded', FLOAT64_MULTI_ARRAY, 'RECORDED', ('recorder',), ('learner',),
          'the recorder has written the gains message of this seq to the bag: the learner '
          'sends its next gains once it has (bounded), tagged "recorded seq=S" (with a key '
          '"... mac=HEX"), no values'),
    Topic('/pnac/applied_gains', FLOAT64_MULTI_ARRAY, 'APPLIED', ('controller',),
          ('simulator', 'bringup', 'recorder', 'foxglove'),
          'the gains the controller applies, at start and in answer to every gains message '
          'of the learner, tagged "applied episode=k seq=S"'),
    Topic('/pnac/deployment', FLOAT64_MULTI_ARRAY, 'EVENTS', ('learner',),
          ('recorder',),
          "the learner's deployed gains (certified), at start and after every deployment "
          'test, tagged "deployment tests=T test=j deployed=0|1 episode=e seq=S mac=HEX"'),
    Topic('/pnac/deployment_certificate', 'std_msgs/msg/String', 'EVENTS', ('learner',),
          ('recorder',),
          "each deployment test's certificate as JSON (pairs, mean difference, bounds, "
          'delta, method, returns), with the seq of its /pnac/deployment message'),
    Topic('/pnac/safe_region', FLOAT64_MULTI_ARRAY, 'LATCHED', ('controller',),
          ('bringup', 'recorder', 'foxglove'),
          "the controller's safe region [A | b], once (layout dims rows, cols)"),
    Topic('/pnac/matched', 'diagnostic_msgs/msg/DiagnosticStatus', 'LATCHED', _GRAPH, _GRAPH,
          "the start-up handshake: how many writers each of a node's readers has matched "
          '(not recorded)'),
    Topic('/pnac/hold', FLOAT64_MULTI_ARRAY, 'LATCHED', ('bringup',),
          ('simulator', 'learner'),
          '[1] while a respawned recorder joins: no new episode and no new gains until '
          'released ([0]); tagged "hold seq=S" (with a key "... mac=HEX")'),
    Topic('/pnac/operator', 'std_msgs/msg/String', 'EVENTS', ('learner',), ('recorder',),
          'every operator action on the learner (freeze, resume, roll-back) and every '
          'refusal; an answer to a signed request names its seq'),
    Topic('/pnac/operator_request', FLOAT64_MULTI_ARRAY, 'REQUESTS', ('operator',),
          ('learner', 'recorder'),
          'an operator action for the learner with authentication on (`pnac operator`), '
          'tagged "operator action=K seq=S mac=HEX", no values'),
    Topic('/pnac/param_requests', FLOAT64_MULTI_ARRAY, 'EVENTS', ('param_tuner',),
          ('recorder',),
          "the param_tuner's gain vector for the target controller, before each atomic set, "
          'tagged "param_set seq=S episode=k purpose=P" (0 train, 1 test, 2 restore, 3 the '
          'initial gains set again before the first, 4 a held-out evaluation)'),
    Topic('/pnac/param_readback', 'std_msgs/msg/String', 'EVENTS', ('param_tuner',),
          ('recorder',),
          'what the param_tuner read back from the target after each set, and at start, as '
          'JSON (seq, node, tuned parameters in gain order, every value read)'),
    Topic('/parameter_events', 'rcl_interfaces/msg/ParameterEvent', 'PARAMETER_EVENTS',
          ('simulator', 'controller', 'learner', 'recorder'), ('recorder',),
          "rclpy's record of every parameter declared or changed on a node: a runtime "
          'change of a step size is in the bag'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'DIAGNOSTICS',
          ('simulator', 'controller', 'learner', 'recorder'),
          ('bringup', 'recorder', 'foxglove'),
          "each node's status every diagnostics_period and at once on a rejection or "
          'failure (OK/WARN/ERROR/STALE)'),
)


def topic(name: str) -> Topic:
    """Return the row of topic `name` (absolute, or relative to the root namespace)."""
    wanted = name if name.startswith('/') else '/' + name
    for row in TOPICS:
        if row.name == wanted:
            return row
    raise KeyError(f'{name!r} is not a topic of the graph (pnac_ros.wire.topics.TOPICS)')
