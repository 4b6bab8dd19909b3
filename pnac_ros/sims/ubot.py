"""
uBot-5 style balancing (paper section 11): a planar wheeled inverted pendulum in pybullet.

Model: contact-free planar chain world -> prismatic x (wheel axle; rolling without slip, so
the wheels' inertia is reflected mass I_w / r^2) -> revolute pitch (body) -> revolute arm
(upper body and arms, 0 rad hanging).  Angles are about +y: positive pitch leans the top
towards +x.  The wheel torque tau acts between wheel and body (axle force tau / r, body
torque -tau): positive tau drives forward and pitches the body back.  UBotParams are assumed
values for a small two-wheeled mobile manipulator (14.5 kg, ~0.7 m; the later uBot-7 is 95
cm, ~27 kg); the paper's crude simulation is unpublished.  One pybullet step (semi-implicit
Euler) of dt = 0.01 s per control step.  Disturbance: the arm's PD loop tracks a reference
moving at <= arm_speed towards targets uniform in +-arm_range, redrawn after arm_hold[0] s
plus an exponential time of mean arm_hold[1] s (seeded by reset(seed=...)).  Commands are
clipped to +-torque_limit, applied one step late (the command from observation k acts over
step k + 1) and held over the step.  Episodes: 20 s; |pitch| > fall_angle ends one (fall).

Reward per step: -(w_energy E + w_angle |pitch| dt) - fall_penalty * fell, E = (tau /
motor_constant)^2 dt the motors' copper loss in J: the return is 0.02 / J * energy plus 20 s
* 1 / (rad s) * mean angle error (1 W over an episode weighs as 0.02 rad = 1.15 deg of mean
error; both terms are O(0.1..1) for good gains).  fall_penalty is twice the cost bound of a
non-fall episode (saturated torque at the fall angle throughout): every fall returns less.

Wheel drift: pitch-only feedback leaves wheel position and speed uncontrolled.  The plane
is infinite and rolling lossless: x is cyclic, x' never enters the pitch dynamics (Galilean
invariance) and E ignores speed, so the robot may roll away (it accelerates while the arm
holds the centre of mass off the axle) but cannot fall because of it.  Observation: (pitch,
pitch rate, axle speed m/s, arm angle, arm rate, t / 20 s); action: wheel torque, N m, (1,).
"""

from dataclasses import dataclass
import math
import os
import tempfile
import time

import gymnasium
from gymnasium import spaces
import numpy as np
from pnac_ros.config.builtin_tasks import UBOT_TASK, UBOT_TORQUE_LIMIT
import pybullet as p

__all__ = ['ENV_ID', 'UBOT', 'UBOT_TASK', 'UBotBalanceEnv', 'UBotParams', 'register']

ENV_ID = 'pnac_ros/UBotBalance-v0'


@dataclass(frozen=True)
class UBotParams:
    """Physical and task constants (SI units; masses and inertias are assumed, see module)."""

    wheel_radius: float = 0.1        # m
    wheel_mass: float = 2.0          # kg, both wheels
    wheel_inertia: float = 0.01      # kg m^2, both wheels about the axle (0.5 m r^2)
    body_mass: float = 9.0           # kg, base, batteries and torso
    body_com: float = 0.25           # m, body centre of mass above the axle
    body_inertia: float = 0.234      # kg m^2 about its centre of mass (0.25 x 0.5 m box)
    arm_mass: float = 2.5            # kg, both arms and a held object
    shoulder: float = 0.5            # m, arm joint above the axle
    arm_com: float = 0.2             # m, arm centre of mass from the shoulder
    arm_inertia: float = 0.033       # kg m^2 about its centre of mass (0.4 m rod)
    gravity: float = 9.81
    dt: float = 0.01                 # s, control period = physics step
    torque_limit: float = UBOT_TORQUE_LIMIT  # N m at the axle, both wheel motors
    motor_constant: float = 1.0      # N m / sqrt(W): copper loss (tau / km)^2
    arm_kp: float = 40.0             # N m / rad, the arm's own position loop
    arm_kd: float = 4.0              # N m s / rad
    arm_torque_limit: float = 30.0   # N m
    arm_speed: float = 2.0           # rad/s, reference rate limit
    arm_range: float = 1.2           # rad, targets uniform in +-arm_range
    arm_hold: tuple = (0.3, 1.2)     # s, minimum hold and mean of the exponential extra
    fall_angle: float = 0.5          # rad (29 deg)
    initial_pitch: float = 0.05      # rad, initial pitch uniform in +-initial_pitch
    episode_time: float = 20.0       # s
    w_energy: float = 0.02           # per J
    w_angle: float = 1.0             # per rad s

    @property
    def cart_mass(self):
        """Return the axle's mass: wheel mass plus reflected wheel inertia I_w / r^2."""
        return self.wheel_mass + self.wheel_inertia / self.wheel_radius ** 2

    @property
    def steps(self):
        """Return the number of control steps of a full episode."""
        return int(round(self.episode_time / self.dt))

    @property
    def fall_penalty(self):
        """Return twice the cost bound of a non-fall episode (saturated torque, fall angle)."""
        return 2.0 * self.episode_time * (self.w_angle * self.fall_angle + self.w_energy
                                          * (self.torque_limit / self.motor_constant) ** 2)


UBOT = UBotParams()


def _link(name, mass, com, inertia, z, geometry, rgba, rpy='0 0 0'):
    return (f'<link name="{name}"><inertial><origin xyz="0 0 {com}"/><mass value="{mass}"/>'
            f'<inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" '
            f'iyz="0"/></inertial><visual><origin xyz="0 0 {z}" rpy="{rpy}"/><geometry>'
            f'{geometry}</geometry><material name="{name}"><color rgba="{rgba}"/></material>'
            '</visual></link>')


def _joint(name, kind, parent, child, z=0.0, axis='0 1 0'):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child '
            f'link="{child}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/><limit '
            'lower="-1e9" upper="1e9" effort="0" velocity="1e9"/></joint>')


def urdf(q=UBOT):
    """Return the URDF text of the planar model (no collision shapes: contact-free)."""
    return ''.join([
        '<robot name="ubot"><link name="world"/>',
        _link('axle', q.cart_mass, 0, 0.01, 0, f'<cylinder radius="{q.wheel_radius}" '
              'length="0.05"/>', '.2 .2 .2 1', '1.5708 0 0'),
        _link('body', q.body_mass, q.body_com, q.body_inertia, q.body_com,
              f'<box size="0.25 0.4 {2 * q.body_com}"/>', '.8 .5 .1 1'),
        _link('arm', q.arm_mass, -q.arm_com, q.arm_inertia, -q.arm_com,
              f'<box size="0.05 0.05 {2 * q.arm_com}"/>', '.2 .4 .8 1'),
        _joint('x', 'prismatic', 'world', 'axle', axis='1 0 0'),
        _joint('pitch', 'continuous', 'axle', 'body'),
        _joint('arm', 'continuous', 'body', 'arm', z=q.shoulder), '</robot>'])


def _load(client, params):
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as f:
        f.write(urdf(params))
    try:
        body = p.loadURDF(f.name, [0, 0, params.wheel_radius], useFixedBase=True,
                          flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    finally:
        os.unlink(f.name)
    p.setGravity(0, 0, -params.gravity, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=params.dt, numSubSteps=0,
                                physicsClientId=client)
    for j in range(3):      # no damping, and no default velocity motors
        p.changeDynamics(body, j, linearDamping=0, angularDamping=0, jointDamping=0,
                         physicsClientId=client)
        p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0, physicsClientId=client)
    return body


class UBotBalanceEnv(gymnasium.Env):
    """The balancing task as a gymnasium environment with a private pybullet client."""

    metadata = {'render_modes': ['human'], 'render_fps': 100}
    obs_names = ('pitch', 'pitch_rate', 'wheel_speed', 'arm', 'arm_rate', 'time')

    def __init__(self, render_mode=None, params=UBOT):
        if render_mode not in (None, 'human'):
            raise ValueError(f'render_mode must be None or "human", got {render_mode!r}')
        self.params, self.render_mode = params, render_mode
        self._client = p.connect(p.GUI if render_mode == 'human' else p.DIRECT)
        self._body = _load(self._client, params)
        high = np.array([math.pi, np.inf, np.inf, math.pi, np.inf, 1.0])
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Box(-params.torque_limit, params.torque_limit, (1,),
                                       dtype=np.float64)
        self._k = self._pending = self._ref = self._target = 0.0
        self._next_change, self._state = math.inf, (0.0,) * 4

    def reset(self, *, seed=None, options=None):
        """
        Start an episode upright with a small random pitch and the arm hanging at rest.

        options may set 'pitch', 'pitch_rate', 'arm', 'arm_rate' (the arm reference starts
        at 0), 'speed' (of the axle), 'torque' (pending for step 1) and 'disturbance'
        (False: the arm target stays 0).
        """
        super().reset(seed=seed)
        opts, q, rng = dict(options or {}), self.params, self.np_random
        pitch = opts.pop('pitch', rng.uniform(-q.initial_pitch, q.initial_pitch))
        state = [pitch, opts.pop('pitch_rate', 0.0), opts.pop('arm', 0.0),
                 opts.pop('arm_rate', 0.0)]
        speed, self._pending = float(opts.pop('speed', 0.0)), float(opts.pop('torque', 0.0))
        disturb = bool(opts.pop('disturbance', True))
        if opts:
            raise ValueError(f'unknown reset options {sorted(opts)}')
        for j, (pos, vel) in enumerate([(0.0, speed), state[0:2], state[2:4]]):
            p.resetJointState(self._body, j, pos, vel, physicsClientId=self._client)
        self._k, self._ref, self._target = 0, 0.0, 0.0
        self._next_change = self._hold() if disturb else math.inf
        self._state = tuple(state)
        return self._obs(speed), {}

    def _hold(self):
        lo, mean = self.params.arm_hold
        return self._k * self.params.dt + lo + self.np_random.exponential(mean)

    def _obs(self, speed):
        s = self._state
        return np.array([s[0], s[1], speed, s[2], s[3], self._k / self.params.steps])

    def _arm_torque(self):
        q, s = self.params, self._state
        if self._k * q.dt >= self._next_change:
            self._target = self.np_random.uniform(-q.arm_range, q.arm_range)
            self._next_change = self._hold()
        step = q.arm_speed * q.dt
        self._ref += min(max(self._target - self._ref, -step), step)
        torque = q.arm_kp * (self._ref - s[2]) - q.arm_kd * s[3]
        return min(max(torque, -q.arm_torque_limit), q.arm_torque_limit)

    def step(self, action):
        """Apply the previous command for one step and queue this one (clipped)."""
        q = self.params
        u = float(action[0]) if hasattr(action, '__len__') else float(action)
        if not math.isfinite(u):
            raise ValueError(f'action must be finite, got {action!r}')
        tau, self._pending = self._pending, min(max(u, -q.torque_limit), q.torque_limit)
        p.setJointMotorControlArray(self._body, (0, 1, 2), p.TORQUE_CONTROL,
                                    forces=(tau / q.wheel_radius, -tau, self._arm_torque()),
                                    physicsClientId=self._client)
        p.stepSimulation(physicsClientId=self._client)
        axle, pitch, arm = p.getJointStates(self._body, (0, 1, 2),
                                            physicsClientId=self._client)
        self._state = (pitch[0], pitch[1], arm[0], arm[1])
        self._k += 1
        energy, error = (tau / q.motor_constant) ** 2 * q.dt, abs(pitch[0])
        fell = error > q.fall_angle
        reward = -(q.w_energy * energy + q.w_angle * error * q.dt) - fell * q.fall_penalty
        self.render()
        info = {'fell': fell, 'energy': energy, 'angle_error': error, 'torque': tau, 'x': axle[0]}
        return self._obs(axle[1]), reward, fell, not fell and self._k >= q.steps, info

    def render(self):
        """Follow the robot with the GUI camera at about real time (DIRECT mode: no-op)."""
        if self.render_mode == 'human':
            x = p.getJointState(self._body, 0, physicsClientId=self._client)[0]
            p.resetDebugVisualizerCamera(1.6, 0, -10, [x, 0, 0.4],
                                         physicsClientId=self._client)
            time.sleep(self.params.dt)

    def close(self):
        """Disconnect the private pybullet client (idempotent)."""
        if getattr(self, '_client', None) is not None:
            p.disconnect(physicsClientId=self._client)
            self._client = None


def register():
    """Register ENV_ID with gymnasium (a repeated call does nothing)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point='pnac_ros.sims.ubot:UBotBalanceEnv',
                           max_episode_steps=UBOT.steps)
