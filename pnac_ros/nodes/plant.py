"""
The plant node: a task file's robot under a joint_trajectory_controller, ros2_control's way.

For a user whose robot runs ros2_control, and for the tuner's tests: pybullet simulates the
task file's URDF (pnac_ros.sims.jtc_plant) with the controller inside it at the physics
rate, and this node is that controller as ROS sees it. It is named
``joint_trajectory_controller`` (rename it with ``--ros-args -r __node:=NAME``) and has:

- read-only ``joints`` (the task's), and per joint the runtime parameters
  ``gains.<joint>.{p, i, d, ff_velocity_scale, u_clamp_max, u_clamp_min, i_clamp_max,
  i_clamp_min, antiwindup_strategy, tracking_time_constant, error_deadband}`` with the
  controller's defaults and behaviour: any double is accepted (a wrong type or an unknown
  anti-windup strategy is refused, as the generated parameter library refuses them), and a
  joint's group that control_toolbox would skip (pnac_ros.config.jtc_gains.group_error) is
  skipped at the next update, logged "Skipping new gains", while the set has already
  reported success and the parameters keep the new values;
- ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory): the trajectory to follow, checked
  as the controller checks it (pnac_ros.wire.trajectories; a rejected one is logged);
- ``/joint_states`` (positions, velocities and the efforts applied) every control period,
  and ``/clock``, both in the plant's time, which runs ``real_time_factor`` times as fast
  as the wall clock (0: as fast as it can), so that tests run faster than real time.

Parameters: task_file (needs task.robot.urdf), seed (the start's noise), real_time_factor.
"""

import time

from pnac_ros.config.jtc_gains import DEFAULTS, group_error, parameter_name, STRATEGIES
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.task_file import load_task_file
from pnac_ros.nodes.diagnostics import Reporter
from pnac_ros.nodes.parameters import declare_parameters
from pnac_ros.nodes.runner import GraphNode, run_node, STOP_REQUESTED
from pnac_ros.sims.jtc_plant import JTCPlant
from pnac_ros.wire import messages, qos
from pnac_ros.wire.trajectories import read_trajectory
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

__all__ = ['PlantNode', 'main']

BURST = 50          # control periods at most per timer callback (catching up, or unpaced)


class PlantNode(GraphNode):
    """A task file's robot under a simulated joint_trajectory_controller (effort)."""

    ROLE = 'plant'

    def __init__(self, **kwargs):
        super().__init__('joint_trajectory_controller', **kwargs)
        self.p = declare_parameters(self, 'plant', self._on_param, own=('gains.', 'joints'))
        if not self.p['task_file']:
            raise ConfigError(f'{self.get_name()}: task_file: the plant needs a task file '
                              'with task.robot.urdf')
        self.task = task = load_task_file(self.p['task_file'])
        self.plant = JTCPlant(task, self.p['seed'])
        self.declare_parameter('joints', list(task.joints),
                               ParameterDescriptor(read_only=True))
        self.add_on_set_parameters_callback(self._check_gains)
        for j in task.joints:
            for field, default in DEFAULTS.items():
                self.declare_parameter(parameter_name(j, field), default)
        groups = {i: self._group(j) for i, j in enumerate(task.joints)}
        for i, group in groups.items():
            reason = group_error(group)
            if reason:      # the controller fails to configure with such gains
                raise ConfigError(f'{self.get_name()}: gains.{task.joints[i]}: {reason}')
        self.plant.set_gains(groups)
        self.add_post_set_parameters_callback(self._gains_set)
        self.states = self.create_publisher(JointState, '/joint_states', qos.STATE)
        self.clock_pub = self.create_publisher(ClockMsg, '/clock', qos.CLOCK)
        self.create_subscription(JointTrajectory, '~/joint_trajectory', self._on_trajectory,
                                 qos.REQUESTS)
        self.trajectories = self.rejected = self.periods = 0
        self.skipped_logged = 0
        self._wall0, self._sim0 = time.monotonic(), self.plant.now_ns
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self._period(), self._tick, clock=steady)
        self.reporter = Reporter(self, self._diagnose, self.p['diagnostics_period'])

    def _period(self):
        rtf = self.p['real_time_factor']
        return self.task.dt / rtf if rtf > 0 else 0.001

    def _group(self, joint):
        return {f: self.get_parameter(parameter_name(joint, f)).value for f in DEFAULTS}

    def _check_gains(self, params):
        """Refuse what the controller's parameter library refuses: a wrong type or strategy."""
        for p in params:
            if p.name.startswith('gains.') and p.name.endswith('.antiwindup_strategy') \
                    and p.value not in STRATEGIES:
                return SetParametersResult(successful=False, reason=(
                    f'{p.name}: {p.value!r} is not one of {list(STRATEGIES)}'))
        return SetParametersResult(successful=True)

    def _gains_set(self, params):
        """Hand every changed joint's group to its PID at the next update."""
        changed = {p.name.split('.')[1] for p in params if p.name.startswith('gains.')}
        index = {j: i for i, j in enumerate(self.task.joints)}
        self.plant.set_gains({index[j]: self._group(j) for j in changed if j in index})

    def _on_param(self, name, value):
        if name == 'real_time_factor':
            self._wall0, self._sim0 = time.monotonic(), self.plant.now_ns
        elif name == 'diagnostics_period':
            self.reporter.set_period(value)

    def _on_trajectory(self, msg):
        start, points, reason = read_trajectory(msg, self.task.joints)
        if reason:
            self.rejected += 1
            self.get_logger().error(f'trajectory on {self.get_name()}/joint_trajectory '
                                    f'rejected: {reason}')
            return
        self.trajectories += 1
        self.plant.follow(start, points)

    def _owed(self):
        """Return how many control periods the wall clock owes (BURST when unpaced)."""
        rtf = self.p['real_time_factor']
        if rtf <= 0:
            return BURST
        due = self._sim0 + (time.monotonic() - self._wall0) * rtf * 1e9
        return max(0, min(BURST, int((due - self.plant.now_ns) // (self.task.dt * 1e9)) + 1))

    def _tick(self):
        if STOP_REQUESTED.is_set():     # ends the spin (a timer always due starves its
            self.finish(0)              # timeout in rclpy's EventsExecutor)
            return
        for _ in range(self._owed()):
            t, q, qd, effort = self.plant.control_period()
            self.periods += 1
            stamp = messages.time_msg(t)
            self.clock_pub.publish(ClockMsg(clock=stamp))
            msg = JointState(name=list(self.task.joints), position=q.tolist(),
                             velocity=qd.tolist(), effort=effort.tolist())
            msg.header.stamp = stamp
            self.states.publish(msg)
        skipped = self.plant.pids.skipped
        for j, reason in skipped[self.skipped_logged:]:
            self.get_logger().error(f'gains.{self.task.joints[j]}: received invalid gains: '
                                    f'{reason}. Skipping new gains.')
        self.skipped_logged = len(skipped)

    def _diagnose(self):
        level = 'WARN' if self.plant.pids.skipped else 'OK'
        return level, f'{self.periods} control periods', {
            'time': self.plant.now_ns * 1e-9, 'trajectories': self.trajectories,
            'rejected trajectories': self.rejected,
            'skipped gains': len(self.plant.pids.skipped)}

    def destroy_node(self):
        """Close the simulator, then the node."""
        self.plant.close()
        super().destroy_node()


def main(args=None):
    """Run the plant node (``ros2 run pnac_ros plant``)."""
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
