"""
FES arm reaching (paper section 10): a DAS1-like planar shoulder/elbow arm in pybullet.

Plant: two revolute joints about the vertical, so the arm moves in a horizontal plane with
its weight supported (DAS1 is planar, and FES reaching with a high-level spinal cord injury
uses an arm support); gravity acts along the joint axes and exerts no joint torque.  phi1
shoulder, phi2 elbow, flexion positive, phi2 = 0 with the elbow straight.  Six Hill-type
muscles (`pnac_ros.sims.muscles`) give the joint torques, minus viscous joint damping B.
Pybullet integrates the rigid bodies (semi-implicit Euler, one physics step per control
step).  The muscles' speed dependence is applied linearly implicitly: the torque held over
a step is tau + D' dq', D' = d tau / d dq (muscles and B), dq' the speed change it causes,
i.e. tau_applied = M (M - dt D')^-1 tau with the analytic mass matrix M.  With an explicit
force-velocity term, strong co-contraction at 100 Hz chatters (speed swings of several
rad/s from one step to the next); this one stays smooth.

================= ============================== ==========================================
quantity          value                          source
================= ============================== ==========================================
m1, l1, I1        1.93 kg, 0.31 m, 0.04 kg m2    J Neurosci 2009 29(40):12606 table 1; I
m2, l2, I2        1.52 kg, 0.34 m, 0.06 kg m2    about the CoM, segment 2 = forearm + hand
CoM from joint    0.436 l1; 0.5 l2               Winter (Biomechanics and Motor Control of
                                                 Human Movement); forearm+hand: assumed
joint damping B   [[0.05, 0.025], [0.025, 0.05]] Li & Todorov 2004 (ICINCO), 2-link arm
joint limits      phi1 [-0.2, 1.9], phi2 [0, 2.6]   rad; a choice (horizontal flexion ranges)
start and target  phi1 U[0.3, 1.2], phi2 U[0.6, 1.8] rad, at rest; a choice, around q_ref
dt, episode       0.01 s (100 Hz), 2 s = 200 steps   paper section 10 (two-second reaches)
================= ============================== ==========================================

Observation s = (phi1, phi2, dphi1, dphi2, phi1_target, phi2_target); action: the six
stimulations in `MUSCLES` order, clipped to [0, 1].  Reward per step, in the spirit of
Jagodnik & van den Bogert (J Biomech 2010): r = -dt (W_ERROR |phi_target - phi|^2 + W_STIM
|u|^2), W_ERROR = 10 /(rad^2 s), W_STIM = 1 /s: one muscle fully stimulated for 1 s costs
as much as a 0.32 rad error held for 1 s; a reach without stimulation returns about -5.5.
`info` per step: 'muscle_forces' (N, the forces that set the step's torque), 'stimulation'
(the clipped u) and 'humerus_load' (N): the summed force of the four muscles crossing the
shoulder, a proxy for the glenohumeral compression that co-contraction raises.
"""

from dataclasses import dataclass
import math
import os
import sys
import time

import gymnasium
from gymnasium import spaces
import numpy as np
from pnac_ros.config.builtin_tasks import (ARM_GAIN_NAMES as GAIN_NAMES, ARM_TASK, MUSCLES,
                                           SHOULDER_MUSCLES, W_ERROR, W_STIM)
from pnac_ros.sims.muscles import MuscleModel, MuscleParams
import pybullet as p

__all__ = ['ARM', 'ARM_TASK', 'ArmParams', 'ENV_ID', 'FESArmEnv', 'GAIN_NAMES', 'register']

ENV_ID = 'pnac_ros/FESArm-v0'


@dataclass(frozen=True)
class ArmParams:
    """Segment, joint and task constants of the module table (SI units)."""

    m: tuple = (1.93, 1.52)
    length: tuple = (0.31, 0.34)
    inertia: tuple = (0.04, 0.06)
    com: tuple = (0.436 * 0.31, 0.5 * 0.34)
    damping: tuple = (0.05, 0.025, 0.05)          # B11, B12 = B21, B22
    lower: tuple = (-0.2, 0.0)
    upper: tuple = (1.9, 2.6)
    start_low: tuple = (0.3, 0.6)
    start_high: tuple = (1.2, 1.8)
    dt: float = 0.01
    episode_time: float = 2.0
    w_error: float = W_ERROR
    w_stim: float = W_STIM

    @property
    def steps(self):
        """Return the number of control steps of an episode."""
        return int(round(self.episode_time / self.dt))


ARM = ArmParams()


def _build(client, q, visual):
    rot, shapes = p.getQuaternionFromEuler((0, math.pi / 2, 0)), [-1, -1]
    if visual:
        shapes = [p.createVisualShape(p.GEOM_CAPSULE, radius=0.03, length=ln,
                                      visualFramePosition=(ln / 2 - c, 0, 0),
                                      visualFrameOrientation=rot, physicsClientId=client)
                  for ln, c in zip(q.length, q.com)]
    pose = [(0, 0, 0, 1)] * 2
    body = p.createMultiBody(
        0, -1, -1, linkMasses=list(q.m), linkCollisionShapeIndices=[-1, -1],
        linkVisualShapeIndices=shapes, linkPositions=[(0, 0, 0), (q.length[0], 0, 0)],
        linkOrientations=pose, linkInertialFramePositions=[(c, 0, 0) for c in q.com],
        linkInertialFrameOrientations=pose, linkParentIndices=[0, 1],
        linkJointTypes=[p.JOINT_REVOLUTE] * 2, linkJointAxis=[(0, 0, 1)] * 2,
        physicsClientId=client)
    for j in range(2):      # separate calls: pybullet drops the inertia if combined
        p.changeDynamics(body, j, linearDamping=0, angularDamping=0, physicsClientId=client)
        p.changeDynamics(body, j, jointLowerLimit=q.lower[j], jointUpperLimit=q.upper[j],
                         physicsClientId=client)
        i = q.inertia[j]           # about the CoM: a slender segment along x, Izz acts
        p.changeDynamics(body, j, localInertiaDiagonal=(0.1 * i, i, i), physicsClientId=client)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=q.dt, numSubSteps=0, physicsClientId=client)
    p.setJointMotorControlArray(body, (0, 1), p.VELOCITY_CONTROL, forces=(0, 0),
                                physicsClientId=client)
    return body


def mass_matrix(phi2, q=ARM):
    """Return (M11, M12, M22) of the planar two-link arm at elbow angle phi2."""
    (m1, m2), (l1, _), (i1, i2), (c1, c2) = q.m, q.length, q.inertia, q.com
    m22 = i2 + m2 * c2 * c2
    m12 = m22 + m2 * l1 * c2 * math.cos(phi2)
    return i1 + m1 * c1 * c1 + m2 * l1 * l1 + 2.0 * m12 - m22, m12, m22


class FESArmEnv(gymnasium.Env):
    """Two-second reaches to a stationary target, with a private pybullet client."""

    metadata = {'render_modes': ['human'], 'render_fps': 100}

    def __init__(self, render_mode=None, params=ARM, muscles=None):
        if render_mode not in (None, 'human'):
            raise ValueError(f'render_mode must be None or "human", got {render_mode!r}')
        if render_mode == 'human' and sys.platform.startswith('linux') and not (
                os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
            raise RuntimeError('render_mode="human" needs a display (pybullet GUI would exit)')
        self.params, self.render_mode = params, render_mode
        self.muscles = MuscleModel(params.dt, muscles or MuscleParams())
        self._client = p.connect(p.GUI if render_mode == 'human' else p.DIRECT)
        self._body = _build(self._client, params, render_mode == 'human')
        self._marker = None
        # joint speeds: pybullet caps them at its default maximum joint velocity, 100 rad/s
        high = np.array([math.pi, math.pi, 100.0, 100.0, math.pi, math.pi])
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Box(0.0, 1.0, (len(MUSCLES),), dtype=np.float64)
        self._shoulder = np.array([float(m in SHOULDER_MUSCLES) for m in MUSCLES])
        self._zero, self._one = np.zeros(len(MUSCLES)), np.ones(len(MUSCLES))
        self._k, self._steps, self._obs = 0, params.steps, np.zeros(6)

    def reset(self, *, seed=None, options=None):
        """
        Start a reach at rest from a random posture towards a random stationary target.

        Both are uniform in [start_low, start_high], drawn from the generator seeded by
        reset(seed=...); options may fix 'start' and/or 'target' (pairs of angles in rad).
        """
        super().reset(seed=seed)
        opts, q = dict(options or {}), self.params
        start, target = opts.pop('start', None), opts.pop('target', None)
        if opts:
            raise ValueError(f'unknown reset options {sorted(opts)}')
        draw = self.np_random.uniform(q.start_low, q.start_high, (2, 2))
        start = draw[0] if start is None else np.asarray(start, dtype=float).reshape(2)
        target = draw[1] if target is None else np.asarray(target, dtype=float).reshape(2)
        for j in range(2):
            p.resetJointState(self._body, j, float(start[j]), 0.0, physicsClientId=self._client)
        self.muscles.reset()
        self._k, self._obs = 0, np.array((*start, 0.0, 0.0, *target), dtype=float)
        if self.render_mode == 'human':
            self._show_target()
        return self._obs.copy(), {}

    def step(self, action):
        """Stimulate the muscles for one control period; return the gymnasium 5-tuple."""
        q, s = self.params, self._obs
        u = np.minimum(np.maximum(action, self._zero), self._one)
        uu = float(np.dot(u, u))
        if not math.isfinite(uu):
            raise ValueError(f'action must be finite, got {action!r}')
        force, tau, D = self.muscles.step(u, s[:4])
        (t1, t2), (d11, d12, d21, d22) = tau.tolist(), D.tolist()
        _, phi2, v1, v2, g1, g2 = s.tolist()
        b11, b12, b22 = q.damping
        t1, t2 = t1 - b11 * v1 - b12 * v2, t2 - b12 * v1 - b22 * v2
        m11, m12, m22 = mass_matrix(phi2, q)
        h = q.dt                 # solve (M - dt D') x = tau, D' = D - B; apply M x
        a11, a12 = m11 - h * (d11 - b11), m12 - h * (d12 - b12)
        a21, a22 = m12 - h * (d21 - b12), m22 - h * (d22 - b22)
        det = a11 * a22 - a12 * a21
        x1, x2 = (a22 * t1 - a12 * t2) / det, (a11 * t2 - a21 * t1) / det
        p.setJointMotorControlArray(self._body, (0, 1), p.TORQUE_CONTROL,
                                    forces=(m11 * x1 + m12 * x2, m12 * x1 + m22 * x2),
                                    physicsClientId=self._client)
        p.stepSimulation(physicsClientId=self._client)
        (a1, w1, _, _), (a2, w2, _, _) = p.getJointStates(self._body, (0, 1),
                                                          physicsClientId=self._client)
        self._obs = obs = np.array((a1, a2, w1, w2, g1, g2))
        self._k += 1
        e1, e2 = g1 - a1, g2 - a2
        reward = -h * (q.w_error * (e1 * e1 + e2 * e2) + q.w_stim * uu)
        info = {'muscle_forces': force, 'stimulation': u,
                'humerus_load': float(np.dot(force, self._shoulder))}
        if self.render_mode == 'human':
            self.render()
        return obs.copy(), reward, False, self._k >= self._steps, info

    def _show_target(self):
        (l1, l2), (t1, t2) = self.params.length, self._obs[4:].tolist()
        pos = (l1 * math.cos(t1) + l2 * math.cos(t1 + t2),
               l1 * math.sin(t1) + l2 * math.sin(t1 + t2), 0.0)
        if self._marker is None:
            self._marker = p.createMultiBody(0, -1, p.createVisualShape(
                p.GEOM_SPHERE, radius=0.02, physicsClientId=self._client), pos,
                physicsClientId=self._client)
        p.resetBasePositionAndOrientation(self._marker, pos, (0, 0, 0, 1),
                                          physicsClientId=self._client)

    def render(self):
        """Pace the GUI at real time (the GUI draws itself; without it, a no-op)."""
        if self.render_mode == 'human':
            time.sleep(self.params.dt)

    def close(self):
        """Disconnect the private pybullet client (idempotent)."""
        if getattr(self, '_client', None) is not None:
            p.disconnect(physicsClientId=self._client)
            self._client = None


def register():
    """Register ENV_ID with gymnasium (a repeated call does nothing)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point='pnac_ros.sims.arm:FESArmEnv')
