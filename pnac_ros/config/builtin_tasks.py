"""
The built-in tasks' TaskSpecs: features, gains and exploration, without their simulators.

uBot balancing (pnac_ros.sims.ubot) and FES arm reaching (pnac_ros.sims.arm): the nodes
and bag tools read these specs; only pnac_ros.sims.make_env (called in the simulator's
process) imports pybullet.
"""

import numpy as np
from pnac_ros.config.task_spec import TaskSpec
from pnac_ros.core.array_types import FloatArray

__all__ = ['ARM_GAIN_NAMES', 'ARM_TASK', 'MUSCLES', 'SHOULDER_MUSCLES', 'UBOT_TASK',
           'UBOT_TORQUE_LIMIT', 'W_ERROR', 'W_STIM']

MUSCLES = ('delt_ant', 'delt_post', 'brachialis', 'tri_short', 'biceps', 'tri_long')
SHOULDER_MUSCLES = ('delt_ant', 'delt_post', 'biceps', 'tri_long')   # cross the shoulder
W_ERROR, W_STIM = 10.0, 1.0          # the arm's reward weights (pnac_ros.sims.arm)
ARM_GAIN_NAMES = [f'{kind}_{m}_{joint}' for m in MUSCLES for kind in ('kp', 'kd')
                  for joint in ('shoulder', 'elbow')]
_E = np.array([[-1.0, 0, 0, 0, 1, 0], [0, -1, 0, 0, 0, 1], [0, 0, -1, 0, 0, 0],
               [0, 0, 0, -1, 0, 0]])
_V = 5.0     # rad/s: the speed scale of the arm's baseline features
UBOT_TORQUE_LIMIT = 20.0    # N m: the uBot's wheel torque limit (pnac_ros.sims.ubot)


def _floats(obs: FloatArray) -> list[float]:
    """Return obs as Python floats: the same double arithmetic as numpy scalars, cheaper."""
    floats: list[float] = np.asarray(obs, dtype=float).tolist()
    return floats


def _ubot_features(obs: FloatArray) -> FloatArray:
    return np.array(obs[:2], dtype=float)


def _ubot_baseline(obs: FloatArray) -> FloatArray:
    o = _floats(obs)
    a, b = o[0] / 0.1, o[1]
    return np.array((1.0, a * a, b * b, a * b, 1.0 - o[5]))


def _arm_features(obs: FloatArray) -> FloatArray:
    e: FloatArray = np.dot(_E, obs)
    return e


def _arm_baseline(obs: FloatArray) -> FloatArray:
    o = _floats(obs)
    e1, e2, w1, w2 = o[4] - o[0], o[5] - o[1], o[2] / _V, o[3] / _V
    return np.array((1.0, e1 * e1, e2 * e2, e1 * w1, e2 * w2, w1 * w1 + w2 * w2))


UBOT_TASK = TaskSpec(
    name='ubot', env_id='pnac_ros/UBotBalance-v0', gain_names=['kp', 'kd'],
    n_actions=1, n_features=2, features=_ubot_features, baseline_features=_ubot_baseline,
    n_baseline=5, sigma=1.0, safe_region_file='ubot_safe_region.yaml', dt=0.01,
    action_low=(-UBOT_TORQUE_LIMIT,), action_high=(UBOT_TORQUE_LIMIT,),
    notes={'features': 'e = [pitch, pitch rate]; torque = kp e1 + kd e2',
           'baseline': '[1, (pitch / 0.1 rad)^2, rate^2, (pitch / 0.1) rate, 1 - t / T]',
           'sigma': 'exploration std of the wheel torque, N m (5 % of the 20 N m limit)'})

ARM_TASK = TaskSpec(
    name='fes_arm', env_id='pnac_ros/FESArm-v0', gain_names=ARM_GAIN_NAMES,
    n_actions=len(MUSCLES), n_features=4, features=_arm_features,
    baseline_features=_arm_baseline, n_baseline=6, sigma=0.1,
    safe_region_file='arm_safe_region.yaml', dt=0.01,
    action_low=(0.0,) * len(MUSCLES), action_high=(1.0,) * len(MUSCLES),
    notes={'features': 'e = (phi1_target - phi1, phi2_target - phi2, -dphi1, -dphi2); '
                       'u = clip(K e, 0, 1), K (6, 4) row-major over MUSCLES',
           'baseline': f'(1, e1^2, e2^2, e1 w1, e2 w2, w1^2 + w2^2), w = dphi / {_V} rad/s',
           'sigma': 'exploration std of each stimulation (10 % of its [0, 1] range)',
           'reward': f'-dt ({W_ERROR} |angle error|^2 + {W_STIM} |u|^2)'})
