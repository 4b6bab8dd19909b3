"""Simulated control tasks in pybullet, behind the gymnasium Env API (no ROS here)."""

import importlib

__all__ = ['ENVS', 'make_env', 'register']

# A TaskSpec's env_id -> the simulator class that plays it ("module:Class" of pnac_ros.sims).
ENVS = {'pnac_ros/UBotBalance-v0': 'ubot:UBotBalanceEnv', 'pnac_ros/FESArm-v0': 'arm:FESArmEnv',
        'pnac_ros/URDFJoints-v0': 'urdf:URDFJointEnv'}


def make_env(spec, **kwargs):
    """
    Return the simulator of the TaskSpec `spec` (its ``env_args`` first, then `kwargs`).

    Only the simulator's process (and in-process experiments) call this: the task specs
    themselves (pnac_ros.config) never import a simulator.
    """
    try:
        module, name = ENVS[spec.env_id].split(':')
    except KeyError:
        raise ValueError(f'task {spec.name}: no simulator for env_id {spec.env_id!r} '
                         f'(known: {sorted(ENVS)})') from None
    cls = getattr(importlib.import_module(f'pnac_ros.sims.{module}'), name)
    return cls(*spec.env_args, **kwargs)


def register():
    """Register every task with gymnasium ('pnac_ros/UBotBalance-v0', 'pnac_ros/FESArm-v0')."""
    from pnac_ros.sims import arm, ubot
    ubot.register()
    arm.register()
