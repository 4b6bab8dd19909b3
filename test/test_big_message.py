"""
A 10 MB foreign gains message through DDS costs the controller less than one control period.

The controller takes /pnac/gains from its bytes (a view, no copy), so the length check
refuses a 10 MB message before any copy, code or log of its values; the state published
right after it is answered. What is bounded is the time the controller's callback spends
on the big message (its thread's CPU time around it, inside the node: a preemption or a
hypervisor's steal burst during the callback is not the controller's cost), not a
wall-clock sleep.
"""

import time

from graph_helpers import CONFIG, GraphContext, Probe, Spinner, StepPlayer
import numpy as np
from pnac_ros.nodes.controller import ControllerNode
from pnac_ros.wire import messages, qos
from pnac_ros.wire.gains_auth import create_key_file
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

BIG = 10_000_000 // 8           # float64 values: 10 MB


class TimedController(ControllerNode):
    """The controller, with the time of each /pnac/gains callback kept (sizes, seconds)."""

    def __init__(self, **kwargs):
        self.gains_seconds = []
        super().__init__(**kwargs)

    def _on_gains_bytes(self, data):
        start = time.thread_time()
        super()._on_gains_bytes(data)
        self.gains_seconds.append((len(data), time.thread_time() - start))


@pytest.mark.timeout(120)
@pytest.mark.parametrize('with_key', [True, False])
def test_a_10_mb_foreign_message_does_not_delay_the_next_command(ros_domain, tmp_path,
                                                                 with_key):
    params = [Parameter('max_gains_rate', value=1e6)]
    if with_key:
        params.append(Parameter('gains_key_file',
                                value=str(create_key_file(tmp_path / 'gains.key'))))
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        controller = TimedController(context=context, parameter_overrides=params)
        stranger, probe = Node('stranger', context=context), Probe(context=context)
        pub = stranger.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED_LOG)
        player = StepPlayer(stranger, 1, 6)
        spinner = Spinner(context, [controller, stranger, probe])
        try:
            spinner.wait_for(lambda: pub.get_subscription_count() >= 2 and
                             player.pub.get_subscription_count() >= 2, 20, 'the readers')
            big = messages.array_message(np.ones(BIG), 'gains episode=1 seq=9 mac=' + 'ab' * 32)
            pub.publish(big)
            spinner.wait_for(lambda: any(n > 10_000_000 for n, _ in controller.gains_seconds),
                             60, 'the 10 MB message at the controller')
            if with_key:    # a state needs a code with a key: the plain one is refused
                assert controller.rejected == 1 and controller.foreign == 1
            else:
                player.play([(0, 1, 0.0, (0, 0, 0, 1), [0.0], np.zeros(6))])
                spinner.wait_for(lambda: probe.commands, 20, 'the command for the state')
                assert probe.commands[-1][0] == {'episode': 0, 'step': 1}
                assert controller.rejected == 1
        finally:
            spinner.close()
    seconds = max(s for n, s in controller.gains_seconds if n > 10_000_000)
    assert seconds < controller.spec.dt, (
        f'the controller spent {seconds * 1e3:.2f} ms of CPU on a 10 MB foreign message, over '
        f'one control period ({controller.spec.dt * 1e3:g} ms)')
    assert 'wrong length 1250000, expected 2' in controller.last_rejection
    assert len(controller.last_rejection) < 2000        # the first 30 values, not 1.25 M
