"""
Where every random number of a run comes from, so in-process and ROS runs draw the same.

A run is identified by (seed, trial). Episode k of a trial resets the simulator with
``episode_seed(seed, trial, k)``; the exploration noise of the PD controller comes from one
generator per trial, ``action_rng(seed, trial)``, drawn once per control step in order.
"""

import numpy as np

__all__ = ['action_rng', 'episode_seed']


def episode_seed(seed: int, trial: int, episode: int) -> int:
    """Return the simulator seed of episode `episode` of trial `trial` (an int < 2**31)."""
    ss = np.random.SeedSequence([int(seed), int(trial), 0, int(episode)])
    return int(ss.generate_state(1)[0] & 0x7FFFFFFF)


def action_rng(seed: int, trial: int) -> np.random.Generator:
    """Return the exploration-noise generator of trial `trial`."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(trial), 1]))
