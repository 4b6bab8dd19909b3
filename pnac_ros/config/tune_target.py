"""
The ``tune:`` section of a task file: a running controller whose gains are ROS parameters.

::

    tune:
      node: /joint_trajectory_controller   # the controller node that holds the gains
      parameters:                          # gain name -> that node's parameter (default:
        kp_joint1: gains.joint1.p          #   kp_<j> -> gains.<j>.p, kd_<j> -> gains.<j>.d,
        kd_joint1: gains.joint1.d          #   joint_trajectory_controller's names)
      trajectory_topic: /joint_trajectory_controller/joint_trajectory  # default <node>/...
      state_topic: /joint_states           # sensor_msgs/JointState, positions and efforts
      approach: 1.0                        # s to the first set-point, not counted
      settle: 0.5                          # s held there, not counted
      ramp: 0.05                           # s of each set-point change (a cubic)
      lead: 0.5                            # s between the gains' read-back and the start
      timeout: 10.0                        # s to wait for the node's parameter services

An episode sets the whole gain vector in one SetParametersAtomically call, reads it back,
sends the task's set-points as one trajectory_msgs/JointTrajectory (pnac_ros.config.
trajectory.episode_points) and sums the task's declared cost over the tracking window
from the states on ``state_topic``. Only per-joint gains can be tuned this way (a
joint_trajectory_controller has no cross-joint gains).
"""

from dataclasses import dataclass
from typing import Any

from pnac_ros.config.regions import ConfigError
from pnac_ros.config.yaml_checks import mapping_keys, need, positive, text

__all__ = ['parse_tune', 'TuneTarget']

_KEYS = {'node', 'parameters', 'trajectory_topic', 'state_topic', 'approach', 'settle',
         'ramp', 'lead', 'timeout'}


@dataclass(frozen=True)
class TuneTarget:
    """A validated ``tune:`` section; ``parameters`` in the order of the task's gains."""

    node: str
    gain_names: tuple[str, ...]
    parameters: tuple[str, ...]
    trajectory_topic: str
    state_topic: str
    approach: float
    settle: float
    ramp: float
    lead: float
    timeout: float

    def groups(self) -> dict[str, str]:
        """Return {joint: (gains parameter prefix)} of every ``gains.<joint>.<field>`` tuned."""
        out: dict[str, str] = {}
        for name in self.parameters:
            parts = name.split('.')
            if len(parts) == 3 and parts[0] == 'gains':
                out[parts[1]] = f'gains.{parts[1]}'
        return out


def parse_tune(value: object, task: Any, where: str) -> TuneTarget | None:
    """Return the TuneTarget of a task's ``tune:`` section (None when there is none)."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ConfigError(f'{where}: expected a mapping with node (and parameters)')
    mapping_keys(value, _KEYS, where)
    node = text(need(value, 'node', where), f'{where}.node')
    if not node.startswith('/'):
        node = '/' + node
    if task.reference_topic:
        raise ConfigError(f'{where}: a reference topic ({task.reference_topic}) cannot be '
                          "tuned through parameters: an episode needs the task's set-points")
    if task.coupling != 'per_joint':
        raise ConfigError(f"{where}: only per_joint gains can be tuned through a controller's "
                          f'parameters (task.gains is {task.coupling!r})')
    names, _ = task.gain_layout()
    default = {f'{kind}_{j}': f'gains.{j}.{field}' for j in task.joints
               for kind, field in (('kp', 'p'), ('kd', 'd'))}
    given = value.get('parameters', default)
    mapping_keys(given, set(names), f'{where}.parameters', 'not a gain of the task')
    missing = [g for g in names if g not in given]
    if missing:
        raise ConfigError(f'{where}.parameters: no parameter for gain {missing[0]!r}')
    params = tuple(text(given[g], f'{where}.parameters.{g}') for g in names)
    if len(set(params)) != len(params):
        raise ConfigError(f'{where}.parameters: two gains map to one parameter')
    times = {k: positive(value.get(k, d), f'{where}.{k}')
             for k, d in (('approach', 1.0), ('settle', 0.5), ('ramp', 0.05), ('lead', 0.5),
                          ('timeout', 10.0))}
    holds = [float(h) for h in task.holds]
    if any(times['ramp'] >= h for h in holds[1:]):
        raise ConfigError(f'{where}.ramp: {times["ramp"]} s must be shorter than every hold '
                          f'of the reference ({min(holds)} s)')
    return TuneTarget(
        node=node, gain_names=tuple(names), parameters=params,
        trajectory_topic=text(value.get('trajectory_topic', f'{node}/joint_trajectory'),
                              f'{where}.trajectory_topic'),
        state_topic=text(value.get('state_topic', '/joint_states'), f'{where}.state_topic'),
        **times)
