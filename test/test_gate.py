"""The controller's safety gate against a foreign publisher of bad gains; the learner's refusal."""

import math

from graph_helpers import CONFIG, GraphContext, Probe, Spinner
import numpy as np
from pnac_ros.config.regions import load_safe_region
from pnac_ros.config.seeding import action_rng
from pnac_ros.nodes.controller import ControllerNode
from pnac_ros.nodes.learner import LearnerNode
from pnac_ros.sims.ubot import UBOT_TASK
from pnac_ros.wire import messages, qos
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

REGION, THETA0 = load_safe_region('ubot_safe_region.yaml')
BAD = [([200.0, 6.0], 'outside the safe region'), ([35.0], 'wrong length'),
       ([35.0, 6.0, 1.0], 'wrong length'), ([math.nan, 6.0], 'non-finite'),
       ([35.0, math.inf], 'non-finite')]


class Intruder(Node):
    """Publishes whatever gains and states it is told to, as any other node could."""

    def __init__(self, **kwargs):
        super().__init__('intruder', **kwargs)
        self.gains = self.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED)
        self.steps = self.create_publisher(JointState, 'pnac/step', qos.STEP)


def start(domain, gate=True):
    graph = GraphContext(domain, CONFIG / 'ubot.yaml')
    context = graph.context
    controller = ControllerNode(context=context, parameter_overrides=[
        Parameter('gate', value=gate), Parameter('diagnostics_period', value=0.1)])
    probe, intruder = Probe(context=context), Intruder(context=context)
    spinner = Spinner(context, [controller, probe, intruder])
    spinner.wait_for(lambda: probe.applied and intruder.gains.get_subscription_count() >= 2,
                     20.0, 'discovery')
    return graph, spinner, controller, probe, intruder


def send(spinner, probe, intruder, values):
    """Publish one gains message; return the controller's applied answer."""
    count = len(probe.applied)
    intruder.gains.publish(messages.array_message(values, 'intruder'))
    spinner.wait_for(lambda: len(probe.applied) > count, 10.0, 'the applied gains')
    return probe.applied[-1][1]


@pytest.mark.timeout(60)
def test_gate_never_applies_unsafe_wrong_length_or_nonfinite_gains(ros_domain):
    graph, spinner, controller, probe, intruder = start(ros_domain)
    try:
        assert probe.applied[0][1] == THETA0.tolist()          # at startup
        for values, _ in BAD:
            assert send(spinner, probe, intruder, values) == THETA0.tolist()
        safe = [40.0, 7.0]
        assert REGION.contains(np.array(safe))
        assert send(spinner, probe, intruder, safe) == safe
        assert send(spinner, probe, intruder, [161.0, 7.0]) == safe     # last safe gains kept
        # The commands use the applied (safe) gains: one draw of action_rng(seed, trial).
        obs = np.array([0.05, -0.2, 0.0, 0.1, 0.0, 0.0])
        names = messages.step_names(1, 6)
        intruder.steps.publish(messages.StepEncoder(names).encode(
            messages.time_msg(0), 0, 0, 0.0, (0, 0, 0, 0), [0.0], obs))
        spinner.wait_for(lambda: probe.commands, 10.0, 'a command')
        expected = np.array(safe) @ UBOT_TASK.features(obs) + action_rng(0, 0).standard_normal(1)
        assert probe.commands[-1][1] == expected.tolist()
        spinner.wait_for(lambda: probe.diagnostics and probe.diagnostics[-1][3].get(
            'rejected gain messages') == '6', 10.0, 'the rejection count')
        spinner.wait_for(lambda: probe.region is not None, 10.0, '/pnac/safe_region')
    finally:
        spinner.close()
        graph.__exit__()
    assert all(REGION.contains(np.array(v)) for _, v in probe.applied)
    assert controller.rejected == 6 and controller.received == 7
    errors = [d for d in probe.diagnostics if d[0] == 'pnac_ros/controller' and d[1] == 'ERROR']
    for _, reason in BAD:
        assert any(reason in d[2] for d in errors), reason
    assert any('violates kp <= 160' in d[2] for d in errors)
    layout, (A, b) = probe.region
    assert [(d.label, d.size) for d in layout.dim] == [('rows', 5), ('cols', 3)]
    assert np.array_equal(A, REGION.A) and np.array_equal(b, REGION.b)


@pytest.mark.timeout(60)
def test_gate_off_applies_outside_gains_but_never_malformed_ones(ros_domain):
    graph, spinner, controller, probe, intruder = start(ros_domain, gate=False)
    try:
        assert send(spinner, probe, intruder, [200.0, 6.0]) == [200.0, 6.0]
        assert send(spinner, probe, intruder, [math.nan, 6.0]) == [200.0, 6.0]
        assert send(spinner, probe, intruder, [1.0]) == [200.0, 6.0]
        spinner.wait_for(lambda: any(d[1] == 'WARN' and 'gate off' in d[2]
                                     for d in probe.diagnostics), 10.0, 'the gate-off status')
    finally:
        spinner.close()
        graph.__exit__()
    assert controller.rejected == 2


@pytest.mark.timeout(60)
def test_learner_refuses_to_publish_gains_outside_the_region(ros_domain):
    graph = GraphContext(ros_domain, CONFIG / 'ubot.yaml')
    controller = ControllerNode(context=graph.context)
    learner, probe = LearnerNode(context=graph.context), Probe(context=graph.context)
    spinner = Spinner(graph.context, [controller, learner, probe])
    try:
        spinner.wait_for(lambda: probe.gains, 20.0, "the learner's initial gains")
        learner.agent._theta = np.array([500.0, 6.0])     # as if a projection had failed
        learner.publish_gains('gains episode=1')
        assert learner.refused == 1 and learner.writer.published == 1
        spinner.wait_for(lambda: any(d[0] == 'pnac_ros/learner' and d[1] == 'ERROR'
                                     for d in probe.diagnostics), 10.0, 'an ERROR status')
    finally:
        spinner.close()
        graph.__exit__()
    assert [v for _, v in probe.gains] == [THETA0.tolist()]
