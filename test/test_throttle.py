"""Log throttling: what a flood of bad messages costs a node is a clock read, not a log call."""

from pnac_ros.nodes.runner import GraphNode
from pnac_ros.nodes.throttle import Throttle


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_one_message_per_key_and_period_and_a_count_of_the_rest():
    clock = FakeClock()
    limit = Throttle(clock)
    assert limit.allow('a', 1.0) and limit.held('a') == 0
    assert [limit.allow('a', 1.0) for _ in range(5)] == [False] * 5
    assert limit.allow('b', 1.0)                     # keys are independent
    clock.now += 0.999
    assert not limit.allow('a', 1.0)
    clock.now += 0.001                              # the period is over
    assert limit.allow('a', 1.0) and limit.held('a') == 6 and limit.held('a') == 0


class Logged:
    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda message: self.lines.append((level, message))


def test_a_node_logs_a_flood_once_per_period_and_then_says_how_many_it_held(ros_context):
    node = GraphNode('throttled', context=ros_context)
    try:
        clock, logged = FakeClock(), Logged()
        node.log_limits = Throttle(clock)
        node.get_logger = lambda: logged

        def flood(first, n):
            for i in range(first, first + n):
                node.log_throttled('error', f'bad message {i}', 1.0)    # one call site
        flood(0, 50)
        node.log_throttled('warning', 'another kind', 1.0, key='other')
        node.log_throttled('warning', 'another kind again', 1.0, key='other')
        assert logged.lines == [('error', 'bad message 0'), ('warning', 'another kind')]
        clock.now += 1.0
        flood(50, 3)
        node.log_throttled('error', 'at another line', 1.0)
        assert logged.lines[2:] == [
            ('error', 'bad message 50 (49 more like it not logged since the last)'),
            ('error', 'at another line')]
    finally:
        node.destroy_node()


def test_a_flood_of_foreign_or_too_fast_gains_costs_the_controller_one_log_line(tmp_path):
    from graph_helpers import CONFIG, GraphContext
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.wire import messages
    from pnac_ros.wire.gains_auth import create_key_file
    from rclpy.parameter import Parameter
    import os
    (tmp_path / 'keys').mkdir(mode=0o700)
    key = create_key_file(tmp_path / 'keys' / 'gains.key')
    with GraphContext(int(os.environ['ROS_DOMAIN_ID']), CONFIG / 'arm.yaml') as context:
        for extra in ([Parameter('gains_key_file', value=str(key))], []):
            node = ControllerNode(context=context, parameter_overrides=[
                Parameter('max_gains_rate', value=5.0)] + extra)
            try:
                clock, logged = FakeClock(), Logged()
                node.log_limits = Throttle(clock)
                node.get_logger = lambda: logged
                flood = messages.array_message(node.theta, 'gains episode=1 seq=99')
                for _ in range(200):
                    node._on_gains(flood)
                assert node.rejected == (200 if extra else 195)
                assert [level for level, _ in logged.lines] == ['error'], logged.lines
                reason = 'not authenticated' if extra else 'gains messages per second'
                assert reason in logged.lines[0][1]
            finally:
                node.destroy_node()


def test_a_lasting_fallback_is_logged_once_not_every_control_period():
    from graph_helpers import CONFIG, GraphContext
    from pnac_ros.nodes.controller import ControllerNode
    import os
    import time
    with GraphContext(int(os.environ['ROS_DOMAIN_ID']), CONFIG / 'arm.yaml') as context:
        node = ControllerNode(context=context)
        try:
            logged = Logged()
            node.get_logger = lambda: logged
            node.armed, node.last_state = True, time.monotonic() - 5.0     # states stopped
            for _ in range(20):
                node._watch_state()                   # one control period each
            assert node.safe_commands == 20
            assert [m.split(' for ')[0] for _, m in logged.lines] == ['no valid state']
            assert node.fallback.startswith('no valid state for 5.')  # the latest, reported
            node._fall_back('non-finite state at episode 0 step 3', 'command')  # a new kind
            assert len(logged.lines) == 2 and 'non-finite' in logged.lines[1][1]
        finally:
            node.destroy_node()
