"""The reader-side start-up handshake (/pnac/matched): announced counts, the simulator waits."""

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from graph_helpers import CONFIG, GraphContext, Spinner
from pnac_ros.config.regions import load_safe_region
from pnac_ros.nodes.matches import MATCHED_TOPIC
from pnac_ros.nodes.runner import GraphNode
from pnac_ros.nodes.simulator import SimulatorNode
from pnac_ros.wire import messages, qos
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_claims_graph import StepLog


class Reports(Node):
    """Keep every /pnac/matched report, by node name, in arrival order."""

    def __init__(self, **kwargs):
        super().__init__('reports', **kwargs)
        self.by_node = {}
        self.create_subscription(DiagnosticStatus, MATCHED_TOPIC, self._on, qos.LATCHED_LOG)

    def _on(self, msg):
        self.by_node.setdefault(msg.name, []).append({v.key: v.value for v in msg.values})


@pytest.mark.timeout(60)
def test_a_graph_node_announces_how_many_writers_its_readers_have_matched(ros_domain):
    with GraphContext(ros_domain) as context:
        reader = GraphNode('reader', context=context)
        reader.create_subscription(JointState, 'pnac/step', lambda msg: None, qos.STEP)
        reports = Reports(context=context)
        writers = Node('writers', context=context)
        spinner = Spinner(context, [reader, reports, writers])
        try:
            spinner.wait_for(lambda: reports.by_node.get('reader'), 10, 'the first report')
            assert reports.by_node['reader'][0] == {'/pnac/step': '0'}
            writers.create_publisher(JointState, 'pnac/step', qos.STEP)
            writers.create_publisher(JointState, 'pnac/step', qos.STEP)
            spinner.wait_for(lambda: reports.by_node['reader'][-1] == {'/pnac/step': '2'},
                             10, 'the report of two matched writers')
        finally:
            spinner.close()


@pytest.mark.timeout(60)
def test_the_simulator_waits_until_each_announced_reader_has_matched_every_writer(ros_domain):
    with GraphContext(ros_domain, CONFIG / 'arm.yaml') as context:
        sim = SimulatorNode(context=context, parameter_overrides=[
            Parameter('episodes', value=1), Parameter('wait_for_nodes', value=['ctl'])])
        ctl = StepLog('ctl', 6, context=context)
        # ctl announces (as a GraphNode does: a /pnac/matched reader says it does) a reader
        # on /pnac/step that matched nothing.
        ctl.create_subscription(DiagnosticStatus, MATCHED_TOPIC, lambda msg: None,
                                qos.LATCHED_LOG)
        ctl.create_publisher(Float64MultiArray, 'pnac/command', qos.COMMAND)
        applied = ctl.create_publisher(Float64MultiArray, 'pnac/applied_gains', qos.LATCHED)
        theta0 = load_safe_region('arm_safe_region.yaml')[1]
        applied.publish(messages.array_message(theta0, 'applied episode=0'))
        spinner = Spinner(context, [sim, ctl])
        try:
            spinner.wait_for(lambda: sim._missing() == [f"ctl's report on {MATCHED_TOPIC}"],
                             10, 'the simulator to wait for the report alone')
            announce = ctl.create_publisher(DiagnosticStatus, MATCHED_TOPIC, qos.LATCHED)
            announce.publish(DiagnosticStatus(name='ctl', values=[
                KeyValue(key='/pnac/step', value='0')]))
            # Everything else is ready: only ctl's report keeps the simulator waiting.
            spinner.wait_for(lambda: sim._missing() == [
                "ctl's reader on /pnac/step matched with 1 writers (has 0)"], 10,
                'the simulator to wait for nothing but the report')
            assert sim.phase == 'starting' and ctl.records == []
            announce.publish(DiagnosticStatus(name='ctl', values=[
                KeyValue(key='/pnac/step', value='1')]))
            spinner.wait_for(lambda: ctl.latest() == (0, 0), 10, 'state 0 of episode 0')
        finally:
            spinner.close()
    assert sim.phase != 'starting'
