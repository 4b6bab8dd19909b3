"""
Any URDF robot in pybullet, joint-effort controlled, for a task file (pnac_ros.config.task_file).

The robot (``task.robot.urdf``: a path, or a model of pybullet_data such as
``franka_panda/panda.urdf``) is loaded with a fixed base. pybullet's default velocity
motors of every task joint are disabled (zero force), so the joints move only under the
efforts applied: the action, in the task's joint order, clipped to the effort limits and
held over the control period, which is ``physics_substeps`` pybullet steps. With
``gravity_compensation: true`` the gravity torques g(q) (pybullet's inverse dynamics at
zero velocity and acceleration) are added at every substep, as a torque-controlled arm's
own interface does (e.g. the Panda's FCI): the policy's effort is on top of it. Link
inertias are the URDF's, or with ``inertia_from_file: false`` pybullet's from the
collision shapes and masses (for URDFs whose inertia tags are placeholders). Movable
joints that are not task joints (a gripper's fingers) are held by position motors at
their initial positions.

reset(seed) starts at rest at the first set-point plus uniform noise of +-initial_noise
rad (a reference topic's ``initial`` set-point; ``set_reference`` then replaces the
set-point the robot tracks, across episodes, as the simulator node hears the topic); the
observation is (q, qdot, r(t), t / T) and the reward is the task's declared cost.
With ``termination.joint_limits`` an episode ends (terminated, info['fell'] = True,
minus the penalty) when a task joint comes within ``margin`` of its URDF limit.
"""

from pathlib import Path
from types import SimpleNamespace

import gymnasium
from gymnasium import spaces
import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.sims.c_stdout import to_stderr
import pybullet as p
import pybullet_data

__all__ = ['URDFJointEnv', 'robot_path']

_MOVABLE = (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)
_ROBOT_KEYS = {'urdf', 'gravity_compensation', 'physics_substeps', 'inertia_from_file'}


def robot_path(urdf, where):
    """Return the path of a URDF: an existing file, else a model in pybullet_data."""
    for path in (Path(urdf), Path(pybullet_data.getDataPath()) / urdf):
        if path.is_file():
            return path
    raise ConfigError(f'{where}: no such URDF {urdf!r} (neither a file nor a pybullet_data '
                      'model)')


class URDFJointEnv(gymnasium.Env):
    """A URDF robot tracking the task's set-points under joint efforts (one pybullet client)."""

    def __init__(self, task, render_mode=None):
        if render_mode is not None:
            raise ValueError('URDFJointEnv renders nothing (render_mode must be None)')
        where = f'{task.source}: task.robot'
        robot = task.robot
        extra = sorted(set(robot) - _ROBOT_KEYS)
        if extra:
            raise ConfigError(f'{where}.{extra[0]}: unknown key')
        if 'urdf' not in robot:
            raise ConfigError(f'{where}.urdf: missing (the simulator needs the robot)')
        self.task, self.path = task, robot_path(robot['urdf'], f'{where}.urdf')
        self.gravity_compensation = bool(robot.get('gravity_compensation', False))
        self.substeps = int(robot.get('physics_substeps', 1))
        if self.substeps < 1:
            raise ConfigError(f'{where}.physics_substeps: must be >= 1')
        self.params = SimpleNamespace(dt=task.dt, steps=task.steps)
        self._client = c = p.connect(p.DIRECT)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(task.dt / self.substeps, physicsClientId=c)
        inertia = robot.get('inertia_from_file', True)
        if not isinstance(inertia, bool):
            raise ConfigError(f'{where}.inertia_from_file: expected true or false')
        with to_stderr():               # its b3Warning lines (bad inertia tags, ...)
            self._body = p.loadURDF(str(self.path), useFixedBase=True, physicsClientId=c,
                                    flags=p.URDF_USE_INERTIA_FROM_FILE if inertia else 0)
        self._map_joints(where)
        n = task.n
        self.observation_space = spaces.Box(-np.inf, np.inf, (task.n_obs,), dtype=np.float64)
        self.action_space = spaces.Box(-task.effort_limits, task.effort_limits, (n,),
                                       dtype=np.float64)
        self._k, self._q, self._qd = 0, np.zeros(n), np.zeros(n)
        self._r = None          # a set-point from the reference topic (set_reference)

    def _map_joints(self, where):
        c, by_name, movable = self._client, {}, []
        for j in range(p.getNumJoints(self._body, physicsClientId=c)):
            info = p.getJointInfo(self._body, j, physicsClientId=c)
            by_name[info[1].decode()] = (j, info)
            if info[2] in _MOVABLE:
                movable.append(j)
        missing = [name for name in self.task.joints if name not in by_name]
        if missing:
            raise ConfigError(f'{self.task.source}: task.joints: joint {missing[0]!r} is not in '
                              f'{self.path} (its movable joints: '
                              f'{[n for n, (j, _) in by_name.items() if j in movable]})')
        fixed = [n for n in self.task.joints if by_name[n][1][2] not in _MOVABLE]
        if fixed:
            raise ConfigError(f'{self.task.source}: task.joints: {fixed[0]!r} is a fixed joint '
                              f'in {self.path}')
        self.joint_ids = [by_name[n][0] for n in self.task.joints]
        self.limits = np.array([by_name[n][1][8:10] for n in self.task.joints])
        self.limits[self.limits[:, 0] > self.limits[:, 1]] = (-np.inf, np.inf)  # unlimited
        self._movable = movable
        self._others = [j for j in movable if j not in self.joint_ids]
        # The task joints move under effort only: no velocity motor holds them.
        p.setJointMotorControlArray(self._body, self.joint_ids, p.VELOCITY_CONTROL,
                                    forces=[0.0] * len(self.joint_ids), physicsClientId=c)
        for j in self.joint_ids:        # no joint damping beyond the URDF's own
            p.changeDynamics(self._body, j, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=c)

    def set_reference(self, r):
        """Track set-point r (task joint order) from now on, until the next one."""
        r = np.asarray(r, dtype=float)
        if r.shape != (self.task.n,) or not np.all(np.isfinite(r)):
            raise ValueError(f'a set-point needs {self.task.n} finite positions, got {r!r}')
        self._r = r.copy()

    def _observation(self, t):
        obs = self.task.observation(self._q, self._qd, t)
        if self._r is not None:
            n = self.task.n
            obs[2 * n:3 * n] = self._r
        return obs

    def reset(self, *, seed=None, options=None):
        """Start at rest at the first set-point plus uniform noise (seeded)."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f'unknown reset options {sorted(options)}')
        task, c = self.task, self._client
        q0 = task.setpoints[0] + self.np_random.uniform(-task.initial_noise,
                                                        task.initial_noise, task.n)
        for j, q in zip(self.joint_ids, q0):
            p.resetJointState(self._body, j, float(q), 0.0, physicsClientId=c)
        for j in self._others:
            p.resetJointState(self._body, j, 0.0, 0.0, physicsClientId=c)
        if self._others:
            p.setJointMotorControlArray(self._body, self._others, p.POSITION_CONTROL,
                                        targetPositions=[0.0] * len(self._others),
                                        physicsClientId=c)
        self._k = 0
        self._read()
        return self._observation(0.0), {}

    def _read(self):
        states = p.getJointStates(self._body, self.joint_ids, physicsClientId=self._client)
        self._q = np.array([s[0] for s in states])
        self._qd = np.array([s[1] for s in states])

    def _gravity(self):
        """Return g(q) of the task joints (inverse dynamics of every movable joint at rest)."""
        c = self._client
        q_all = [s[0] for s in p.getJointStates(self._body, self._movable, physicsClientId=c)]
        zero = [0.0] * len(q_all)
        tau = p.calculateInverseDynamics(self._body, q_all, zero, zero, physicsClientId=c)
        return np.array([tau[self._movable.index(j)] for j in self.joint_ids])

    def substep(self, effort):
        """Apply efforts (already within the limits) for one pybullet step; return (q, qdot)."""
        tau = effort + self._gravity() if self.gravity_compensation else effort
        p.setJointMotorControlArray(self._body, self.joint_ids, p.TORQUE_CONTROL,
                                    forces=np.asarray(tau, dtype=float).tolist(),
                                    physicsClientId=self._client)
        p.stepSimulation(physicsClientId=self._client)
        self._read()
        return self._q.copy(), self._qd.copy()

    def step(self, action):
        """Apply the efforts (clipped) for one control period; return the 5-tuple."""
        task = self.task
        effort = np.asarray(action, dtype=float)
        if effort.shape != (task.n,) or not np.all(np.isfinite(effort)):
            raise ValueError(f'action must be {task.n} finite efforts, got {action!r}')
        effort = np.clip(effort, -task.effort_limits, task.effort_limits)
        for _ in range(self.substeps):
            self.substep(effort)
        self._k += 1
        obs = self._observation(self._k * task.dt)
        reward = task.reward(obs, effort)
        out = False
        if task.terminate_at_limits:
            m = task.limit_margin
            out = bool(np.any(self._q < self.limits[:, 0] + m)
                       or np.any(self._q > self.limits[:, 1] - m))
            if out:
                reward -= task.penalty
        return obs, reward, out, self._k >= task.steps and not out, {
            'fell': out, 'effort': effort}

    def close(self):
        """Disconnect the pybullet client (a repeated call does nothing)."""
        if self._client is not None:
            p.disconnect(physicsClientId=self._client)
            self._client = None
