"""A stand-in for a joint_trajectory_controller's gain parameters (the tuner's tests)."""

from contextlib import contextmanager

from graph_helpers import Spinner
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ['ControllerDouble', 'INITIAL', 'NAMES', 'tuner_run']

NAMES = ['gains.joint_1.p', 'gains.joint_1.d', 'gains.joint_2.p', 'gains.joint_2.d']
INITIAL = [22.17, 13.21, 5.871, 6.167]          # two_joint_safe_region.yaml's


class ControllerDouble(Node):
    """
    A controller's gain parameters: rounding what is set, or refusing a range.

    With ``reward`` (a float) it also publishes that reward on /test/reward with each state.
    """

    def __init__(self, context, mode, reward=None):
        super().__init__('joint_trajectory_controller', context=context)
        from std_msgs.msg import Float64
        self.reward = reward
        self.rewards = self.create_publisher(Float64, '/test/reward', 100)
        for name, value in zip(NAMES, INITIAL):
            limits = ParameterDescriptor(floating_point_range=[FloatingPointRange(
                from_value=0.0, to_value=value)]) if mode == 'range' else ParameterDescriptor()
            self.declare_parameter(name, value, limits)
        if mode == 'round':
            self.add_post_set_parameters_callback(self._round)
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory
        self.create_subscription(JointTrajectory, '~/joint_trajectory', lambda m: None, 10)
        self.states = self.create_publisher(JointState, '/joint_states', 100)
        self.create_timer(0.01, self._state)
        self.t = 0

    def _round(self, params):
        for p in params:
            if p.value != round(p.value, 1):
                self.set_parameters([Parameter(p.name, value=round(p.value, 1))])

    def _state(self):
        from sensor_msgs.msg import JointState
        self.t += 10_000_000
        msg = JointState(name=['joint_1', 'joint_2'], position=[0.0, 0.0],
                         velocity=[0.0, 0.0], effort=[0.0, 0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.t, 1_000_000_000)
        self.states.publish(msg)
        if self.reward is not None:
            from std_msgs.msg import Float64
            self.rewards.publish(Float64(data=self.reward))


@contextmanager
def tuner_run(context, double, **parameters):
    """Drive a ParamTunerNode against `double` in this process; yield it once it ended."""
    from pnac_ros.nodes.param_tuner import ParamTunerNode
    from pnac_ros.wire.rclpy_tools import make_executor
    spinner = Spinner(context, [double])
    tuner = executor = None
    try:
        tuner = ParamTunerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in parameters.items()])
        executor = make_executor(context)
        executor.add_node(tuner)
        tuner.drive(executor, lambda: False)
        yield tuner
    finally:
        if executor is not None:
            executor.shutdown()
        if tuner is not None:
            tuner.destroy_node()
        spinner.close()
