"""
The ceiling of bench/bench_latency.py: a ticker and an echo process, and the probe.

The ticker publishes a JointState of /pnac/step's size on a steady timer, the echo answers
each with a Float64MultiArray of /pnac/command's size (same QoS, same executor as the
graph's nodes); the probe, in the benchmark's process, takes the receive time of every
state and answer (of the echo pair or of the graph). Run as a script only by the
benchmark: python bench/latency_echo.py --role ticker|echo --rate HZ --steps N
--seconds S --thread-priority P.
"""

import argparse
from pathlib import Path
import sys
import threading
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
N_OBS = 7           # two-joint task: q (2), qdot (2), r (2), t / T
# The ticker's states of its first half second are a warm-up (index -1, not counted): the
# echo's first answers are slow while its process warms up (a first run had its first 13
# answers 19-138 ms late), which is the echo's startup, not its steady answer time.
WARM_UP_SECONDS = 0.5


def _role(role, rate, steps, seconds, priority):
    """Run the ticker (`steps` states, once echo and probe read it) or the echo process."""
    import rclpy
    from pnac_ros.nodes.realtime import apply_scheduling
    from pnac_ros.wire import qos
    from pnac_ros.wire.rclpy_tools import make_executor
    from rclpy.clock import Clock, ClockType
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    rclpy.init()
    node = rclpy.create_node(f'bench_{role}')
    apply_scheduling(priority, priority > 0)
    done = []
    if role == 'ticker':
        pub = node.create_publisher(JointState, 'bench/state', qos.STEP)
        msg = JointState(name=[f'v{i}' for i in range(7 + 2 + N_OBS)],
                         position=[0.0] * (7 + 2 + N_OBS))
        count, warm = [0], [int(round(WARM_UP_SECONDS * rate))]

        def tick():
            if count[0] == 0 and pub.get_subscription_count() < 2:
                return                                  # the echo and the probe first
            if warm[0] > 0:                             # warm-up states: index -1
                warm[0] -= 1
                msg.position[1] = -1.0
                pub.publish(msg)
                return
            count[0] += 1
            msg.position[1] = float(count[0])           # the state's index
            pub.publish(msg)
            if count[0] >= steps:
                done.append(True)
        node.create_timer(1.0 / rate, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    else:
        pub = node.create_publisher(Float64MultiArray, 'bench/answer', qos.COMMAND)
        answer = Float64MultiArray(data=[0.0, 0.0])
        answer.layout.dim = [MultiArrayDimension(label='', size=2, stride=2)]

        def echo(state):
            answer.layout.dim[0].label = f'answer step={int(state.position[1])}'
            pub.publish(answer)
            if int(state.position[1]) >= steps:
                done.append(True)
        node.create_subscription(JointState, 'bench/state', echo, qos.STEP)
    executor = make_executor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end and rclpy.ok() and not done:
        executor.spin_once(timeout_sec=0.1)
    executor.spin_once(timeout_sec=0.5)                 # the last answer on its way
    node.destroy_node()
    rclpy.try_shutdown()


class Probe:
    """Receive states and answers on a background executor; keep their receive times."""

    def __init__(self, state_topic, answer_topic, key_of_state, priority):
        import rclpy
        from pnac_ros.nodes.realtime import apply_scheduling
        from pnac_ros.wire import messages, qos
        from pnac_ros.wire.rclpy_tools import make_executor
        from rclpy.context import Context
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_probe', context=self.context)
        self.states, self.answers = {}, {}
        self._messages = messages

        def on_state(msg):
            self.states.setdefault(key_of_state(msg), time.monotonic_ns())

        def on_answer(msg):
            fields = messages.parse_tag(msg)[1]
            if 'step' in fields:
                self.answers.setdefault((fields.get('episode', 0), fields['step']),
                                        time.monotonic_ns())
        self.node.create_subscription(JointState, state_topic, on_state, qos.STEP)
        self.node.create_subscription(Float64MultiArray, answer_topic, on_answer, qos.COMMAND)
        from diagnostic_msgs.msg import DiagnosticArray
        from pnac_ros.wire.diagnostics import status_values
        self.reports = {}       # status name -> its latest values (the graph's nodes)

        def on_report(msg):
            for status in msg.status:
                self.reports[status.name] = status_values(status)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', on_report,
                                      qos.DIAGNOSTICS)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        # Every thread of the probe, not the main one: it starts bringup (SCHED_FIFO is
        # inherited by a child process) and only waits.
        self.scheduling = apply_scheduling(priority, False,
                                           skip=(threading.main_thread().native_id,))

    def _spin(self):
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        """Stop spinning and return (states, answers): key -> receive time in ns."""
        import rclpy
        self.stop.set()
        self.thread.join(timeout=10)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        return self.states, self.answers


def main(argv=None):
    """Run one side of the echo pair."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--role', choices=('ticker', 'echo'), required=True)
    parser.add_argument('--rate', type=float, required=True)
    parser.add_argument('--steps', type=int, required=True)
    parser.add_argument('--seconds', type=float, required=True)
    parser.add_argument('--thread-priority', type=int, default=0)
    args = parser.parse_args(argv)
    _role(args.role, args.rate, args.steps, args.seconds, args.thread_priority)
    return 0


if __name__ == '__main__':
    sys.exit(main())
