"""
A joint-space PD tuning task described in YAML (``task_file``): no code, no simulator.

The file format (every key is checked; errors name the file and the key)::

    task:
      name: panda_setpoints
      joints: [joint1, joint2]            # names as in /joint_states; the effort order
      command:                            # std_msgs/Float64MultiArray, one entry per joint
        topic: /effort_controller/commands
        joints: [joint1, joint2]          # the layout; default: joints
      control_period: 0.005               # s
      reference:                          # one of:
        setpoints:                        #   a sequence of set-points with hold times
          - {positions: {joint1: 0.0, joint2: 0.5}, hold: 1.0}
        # fixed: {joint1: 0.0, joint2: 0.5}   a fixed set-point, or a JointState topic:
        # topic: /pnac/reference, initial: {...}, max_step: {joint1: 0.5, joint2: 0.5}
      gains: per_joint                    # kp_<joint>, kd_<joint>; or full (every pair)
      effort_limits: {joint1: 87, joint2: 87}        # N m, the command is clipped to them
      exploration_sigma: auto             # default; or N m per joint {joint1: 1.0} or one
                                          # number (auto: pnac_ros.config.joint_model)
      episode: {duration: 4.0, initial_noise: 0.02}  # s; start at the first set-point
      reward:                             # a declared cost, per step (times the period;
                                          # pnac_ros.config.task_reward)
        cost: {position_error: 1.0, velocity: 0.01, effort: 0.0001}
        termination: {joint_limits: true, margin: 0.05, penalty: 100.0}
        # or topic: /my_robot/reward          std_msgs/Float64, one per /joint_states message
        #                                     (pnac_ros.nodes.reward_input), instead of cost
      safe_region: my_robot_safe_region.yaml   # beside this file, else the working
                                          # directory, else config/
      robot:                              # read only by the simulator (robot: urdf)
        urdf: franka_panda/panda.urdf     # beside this file, a path, or pybullet_data's
        gravity_compensation: true        # the robot's torque interface adds g(q)
        physics_substeps: 5

The policy is a = K e + noise with e = (r - q, -qdot): the per-joint structure makes joint
i's effort kp_i (r_i - q_i) - kd_i qdot_i (rate feedback on the measurement, no kick at a
set-point change). The observation a node sees on /pnac/step is (q, qdot, r, t / T).
"""

from collections.abc import Callable
import math
import os
from typing import Any

import numpy as np
from pnac_ros.config.regions import beside, ConfigError, load_yaml
from pnac_ros.config.task_reward import parse_reward
from pnac_ros.config.task_spec import TaskSpec
from pnac_ros.config.tune_target import parse_tune
from pnac_ros.config.yaml_checks import (mapping_keys as _unknown, names as _names,
                                         need as _need, number as _number,
                                         positive as _positive, text as _text)
from pnac_ros.core.array_types import ArrayLike, FloatArray, IntArray

__all__ = ['JointTask', 'load_task_file', 'parse_task']

_KEYS = {'name', 'joints', 'command', 'control_period', 'reference', 'gains',
         'effort_limits', 'exploration_sigma', 'episode', 'reward', 'safe_region', 'robot',
         'description', 'feature_scales', 'tune'}


class JointTask:
    """
    A validated task file: layout, reference, cost and the TaskSpec the nodes use.

    Shapes, for n joints: q, qdot and a set-point (n,), an observation (3 n + 1,), the
    features e (2 n,), the baseline features phi (2 + 3 n,), per-joint values (n,),
    ``setpoints`` (k, n) with ``holds`` and ``switch_times`` (k,).
    """

    command_order: IntArray
    setpoints: FloatArray
    holds: FloatArray
    switch_times: FloatArray
    max_step: FloatArray | None
    sigma: FloatArray | None
    weights: dict[str, float]
    robot: dict[str, Any]

    def __init__(self, data: object, source: str | os.PathLike[str],
                 region_data: object = None) -> None:
        where = f'{source}: task'
        self.region_data = region_data      # the region file's YAML, if not to be read
        if not isinstance(data, dict) or not isinstance(data.get('task'), dict):
            raise ConfigError(f'{source}: missing top-level mapping task')
        t = data['task']
        _unknown(t, _KEYS, where)
        self.source = str(source)
        self.name = _text(_need(t, 'name', where), f'{where}.name')
        self.description = str(t.get('description', ''))
        self.joints = _names(_need(t, 'joints', where), f'{where}.joints')
        self.n = n = len(self.joints)
        self._command(_need(t, 'command', where), f'{where}.command')
        self.dt = _positive(_need(t, 'control_period', where), f'{where}.control_period')
        self._reference(_need(t, 'reference', where), f'{where}.reference')
        self.coupling = t.get('gains', 'per_joint')
        if self.coupling not in ('per_joint', 'full'):
            raise ConfigError(f'{where}.gains: expected per_joint or full, got '
                              f'{self.coupling!r}')
        self.effort_limits = self._per_joint(_need(t, 'effort_limits', where),
                                             f'{where}.effort_limits')
        self._sigma(t.get('exploration_sigma', 'auto'), f'{where}.exploration_sigma')
        self._episode(_need(t, 'episode', where), f'{where}.episode')
        (self.weights, self.reward_topic, self.terminate_at_limits, self.limit_margin,
         self.penalty) = parse_reward(_need(t, 'reward', where), f'{where}.reward')
        self.safe_region_file = beside(source, _text(_need(t, 'safe_region', where),
                                                     f'{where}.safe_region'))
        scales = t.get('feature_scales', {'position': 0.1, 'velocity': 1.0})
        _unknown(scales, {'position', 'velocity'}, f'{where}.feature_scales')
        self.scale_e = _positive(scales.get('position', 0.1), f'{where}.feature_scales.position')
        self.scale_v = _positive(scales.get('velocity', 1.0), f'{where}.feature_scales.velocity')
        self.robot = t.get('robot', {})
        if not isinstance(self.robot, dict):
            raise ConfigError(f'{where}.robot: expected a mapping')
        if isinstance(self.robot.get('urdf'), str):
            self.robot = dict(self.robot, urdf=beside(source, self.robot['urdf']))
        self.n_obs = 3 * n + 1
        self.tune = parse_tune(t.get('tune'), self, f'{where}.tune')

    # -- parsing ---------------------------------------------------------------------------
    def _command(self, c: object, where: str) -> None:
        if not isinstance(c, dict):
            raise ConfigError(f'{where}: expected a mapping with topic (and joints)')
        _unknown(c, {'topic', 'joints', 'type'}, where)
        self.command_topic = _text(_need(c, 'topic', where), f'{where}.topic')
        if c.get('type', 'std_msgs/msg/Float64MultiArray') != 'std_msgs/msg/Float64MultiArray':
            raise ConfigError(f'{where}.type: only std_msgs/msg/Float64MultiArray (one effort '
                              f'per joint) is supported, got {c["type"]!r}')
        order = _names(c.get('joints', self.joints), f'{where}.joints')
        if sorted(order) != sorted(self.joints):
            missing = sorted(set(self.joints) - set(order))
            extra = sorted(set(order) - set(self.joints))
            raise ConfigError(f'{where}.joints: the layout must list every joint once '
                              f'(missing {missing}, not a task joint {extra})')
        self.command_joints = order
        # command[k] = effort of joint command_order[k] (an index into joints)
        self.command_order = np.array([self.joints.index(j) for j in order])

    def _reference(self, r: object, where: str) -> None:
        self.reference_topic, self.max_step = '', None
        if isinstance(r, dict) and 'topic' in r:
            return self._reference_topic(r, where)
        if not isinstance(r, dict) or len(r) != 1:
            raise ConfigError(f'{where}: expected exactly one of setpoints, fixed, topic')
        kind, value = next(iter(r.items()))
        if kind == 'fixed':
            self.setpoints = self._positions(value, f'{where}.fixed')[None, :]
            self.holds = np.array([math.inf])
        elif kind == 'setpoints':
            if not isinstance(value, list) or not value:
                raise ConfigError(f'{where}.setpoints: expected a non-empty list')
            points, holds = [], []
            for i, item in enumerate(value):
                w = f'{where}.setpoints[{i}]'
                if not isinstance(item, dict):
                    raise ConfigError(f'{w}: expected a mapping with positions and hold')
                _unknown(item, {'positions', 'hold'}, w)
                points.append(self._positions(_need(item, 'positions', w), f'{w}.positions'))
                holds.append(_positive(_need(item, 'hold', w), f'{w}.hold'))
            self.setpoints, self.holds = np.array(points), np.array(holds)
        else:
            raise ConfigError(f'{where}.{kind}: unknown key; expected setpoints, fixed or topic')
        self.switch_times = np.concatenate(([0.0], np.cumsum(self.holds)[:-1]))

    def _reference_topic(self, r: dict[str, Any], where: str) -> None:
        """Read a JointState topic reference: `initial` until its first message, `max_step`."""
        _unknown(r, {'topic', 'initial', 'max_step'}, where)
        self.reference_topic = _text(r['topic'], f'{where}.topic')
        self.setpoints = self._positions(_need(r, 'initial', where), f'{where}.initial')[None]
        self.holds, self.switch_times = np.array([math.inf]), np.array([0.0])
        # the largest set-point change the region must allow for (pnac joint-region)
        self.max_step = self._per_joint(_need(r, 'max_step', where), f'{where}.max_step')

    def _sigma(self, value: object, where: str) -> None:
        """Read exploration_sigma: auto (the default; pnac_ros.config.joint_model) or N m."""
        if isinstance(value, str) and value != 'auto' or isinstance(value, (list, bool)):
            raise ConfigError(f'{where}: expected auto, a positive number (N m) or a mapping '
                              f'of joint to N m, got {value!r}')
        self.sigma = None if value == 'auto' else self._per_joint(value, where, scalar=True)
        self.sigma_auto = self.sigma is None
        self.sigma_reasons: list[str] = []
        self.sigma_warnings: list[str] = []

    def resolve_sigma(self) -> FloatArray:
        """Return the sigma per joint (auto from the region file's model), with its reasons."""
        if not self.sigma_reasons:
            from pnac_ros.config.joint_model import task_sigma
            self.sigma, self.sigma_reasons, self.sigma_warnings = task_sigma(self)
        assert self.sigma is not None
        return self.sigma

    def _episode(self, e: object, where: str) -> None:
        if not isinstance(e, dict):
            raise ConfigError(f'{where}: expected a mapping with duration')
        _unknown(e, {'duration', 'initial_noise'}, where)
        self.duration = _positive(_need(e, 'duration', where), f'{where}.duration')
        self.steps = int(round(self.duration / self.dt))
        if self.steps < 1:
            raise ConfigError(f'{where}.duration: shorter than one control period')
        self.initial_noise = _number(e.get('initial_noise', 0.0), f'{where}.initial_noise')
        if self.initial_noise < 0:
            raise ConfigError(f'{where}.initial_noise: must be >= 0')

    def _positions(self, value: object, where: str) -> FloatArray:
        return self._joint_values(value, where, _number, 'position')

    def _per_joint(self, value: object, where: str, scalar: bool = False) -> FloatArray:
        if scalar and not isinstance(value, dict):
            return np.full(self.n, _positive(value, where))
        return self._joint_values(value, where, _positive, 'value')

    def _joint_values(self, value: object, where: str, check: Callable[[object, str], float],
                      what: str) -> FloatArray:
        """Return one checked value per task joint from a {joint: value} mapping."""
        if not isinstance(value, dict):
            raise ConfigError(f'{where}: expected a mapping of joint to {what}')
        _unknown(value, set(self.joints), where, 'not a task joint')
        missing = [j for j in self.joints if j not in value]
        if missing:
            raise ConfigError(f'{where}: no {what} for joint {missing[0]!r}')
        return np.array([check(value[j], f'{where}.{j}') for j in self.joints])

    # -- the task's functions (used by every node; pure numpy) ----------------------------
    def reference(self, t: float) -> FloatArray:
        """Return the set-point at time t (a sequence holds its last point after its end)."""
        point: FloatArray = self.setpoints[
            int(np.searchsorted(self.switch_times, t, side='right')) - 1]
        return point

    def observation(self, q: ArrayLike, qdot: ArrayLike, t: float) -> FloatArray:
        """Return the observation: q, qdot, the set-point at t, and t / T."""
        return np.concatenate((q, qdot, self.reference(t), (t / self.duration,)))

    def features(self, obs: FloatArray) -> FloatArray:
        """Return e(s) = (r - q, -qdot)."""
        n = self.n
        return np.concatenate((obs[2 * n:3 * n] - obs[:n], -obs[n:2 * n]))

    def baseline_features(self, obs: FloatArray) -> FloatArray:
        """Return phi(s) = (1, 1 - t / T, (e/s_e)^2, (qdot/s_v)^2, (e/s_e)(qdot/s_v))."""
        n = self.n
        e = (obs[2 * n:3 * n] - obs[:n]) / self.scale_e
        v = obs[n:2 * n] / self.scale_v
        return np.concatenate(((1.0, 1.0 - obs[-1]), e * e, v * v, e * v))

    def reward(self, obs: FloatArray, effort: ArrayLike) -> float:
        """Return the declared cost's reward of one step: -dt (w_e |e|^2 + ...)."""
        n, w = self.n, self.weights
        e = obs[2 * n:3 * n] - obs[:n]
        return -self.dt * (w['position_error'] * float(e @ e)
                           + w['velocity'] * float(obs[n:2 * n] @ obs[n:2 * n])
                           + w['effort'] * float(np.dot(effort, effort)))

    def gain_layout(self) -> tuple[list[str], tuple[int, ...] | None]:
        """Return (gain names, structure or None) in the order of theta."""
        n = self.n
        if self.coupling == 'full':
            names = [f'{kind}_{j}_{src}' for j in self.joints for kind in ('kp', 'kd')
                     for src in self.joints]          # row j of K: errors, then rates
            return names, None
        names = [f'{kind}_{j}' for j in self.joints for kind in ('kp', 'kd')]
        structure = tuple(idx for i in range(n) for idx in (i * 2 * n + i, i * 2 * n + n + i))
        return names, structure

    def spec(self) -> TaskSpec:
        """Return the TaskSpec of this task (pnac_ros.sims.make_env builds its simulator)."""
        names, structure = self.gain_layout()
        return TaskSpec(
            name=self.name, env_id='pnac_ros/URDFJoints-v0', env_args=(self,),
            gain_names=names, n_actions=self.n, n_features=2 * self.n,
            features=self.features, baseline_features=self.baseline_features,
            n_baseline=2 + 3 * self.n, sigma=1.0, safe_region_file=self.safe_region_file,
            dt=self.dt, structure=structure, sigma_weights=tuple(self.resolve_sigma()),
            source=self.source, command_topic=self.command_topic,
            reference_topic=self.reference_topic, reward_topic=self.reward_topic,
            command_order=tuple(int(i) for i in self.command_order),
            joint_names=tuple(self.joints),
            action_low=tuple(-float(x) for x in self.effort_limits),
            action_high=tuple(float(x) for x in self.effort_limits),
            notes={'features': 'e = (r - q, -qdot)', 'source': self.source,
                   'exploration_sigma': '; '.join(self.sigma_reasons),
                   'exploration_warnings': '; '.join(self.sigma_warnings)})


def parse_task(data: object, source: str | os.PathLike[str],
               region_data: object = None) -> JointTask:
    """Return the JointTask of parsed YAML `data` read from `source` (and its region's)."""
    return JointTask(data, source, region_data)


def load_task_file(name: str | os.PathLike[str]) -> JointTask:
    """Load a task file (a path, or a name in config/) and return its JointTask."""
    path, data = load_yaml(name)
    return JointTask(data, path)
