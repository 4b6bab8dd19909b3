"""
Where every random number of a run comes from, so in-process and ROS runs draw the same.

A run is identified by (seed, trial). Three purposes draw random numbers, each from streams
of its own:

    training       episode k of a trial resets the simulator with
                   ``episode_seed(seed, trial, k)``; the exploration noise of the PD
                   controller comes from one generator per trial, ``action_rng(seed,
                   trial)``, drawn once per control step in order;
    evaluation     held-out episode j (pnac_ros.experiment.evaluate) resets with
                   ``evaluation_seed(seed, j)`` and draws its noise from
                   ``evaluation_rng(seed, j)``, the same for every trial and gains;
    certification  the paired candidate/incumbent episode ``episode`` that the learner of
                   trial ``trial`` runs to certify a deployment: ``certification_seed``,
                   ``certification_rng`` (both gains of a pair use the same ones).

Why the purposes never share a stream, by construction (numpy's SeedSequence, numpy >= 1.19:
``_seed_seq.get_assembled_entropy``). A SeedSequence hashes one word array: its entropy as
uint32 words (an int below 2**32 is one word, a list one word per int), then, if it has a
spawn key, that entropy zero-padded to the pool size of 4 words followed by the spawn key's
words. The one way two different inputs assemble to the same hashed state is that padding:
an entropy of fewer than 4 words hashes as if zero-padded to 4 (so [seed, 2, j] is
[seed, 2, j, 0], trial 2's episode-0 reset stream, and [seed, 3, 1] is trial 3's noise:
the collisions of the evaluation streams before this module took them over). Here

    training       entropy [seed, trial, 0, episode], [seed, trial, 1]; no spawn key:
                   at most 5 words (seed < 2**64, trial, episode < 2**32)
    evaluation     entropy seed, spawn key (1, kind, j):            >= 7 words
    certification  entropy seed, spawn key (2, kind, trial, episode):  >= 8 words

with kind 0 for the reset seed, 1 for the noise generator. The assembled arrays of
different purposes differ in length or in the purpose word (word 4 after the padding;
training arrays are never that long), and within a purpose in kind or index, so two
streams could share a state only through a collision of the 128-bit hash pool itself.

Reset seeds are 31-bit hashes, so between purposes they could still coincide by chance
(a birthday collision of 2**31 values). They are kept apart as integers instead: training
uses [0, 2**31) (``& 0x7FFFFFFF``, unchanged), evaluation [2**31, 3 * 2**30),
certification [3 * 2**30, 2**32), each a 30-bit hash in its range. Every seed is an int
below 2**32. The training streams are exactly those of every shipped result.
"""

import numpy as np

__all__ = ['action_rng', 'certification_rng', 'certification_seed', 'episode_seed',
           'evaluation_rng', 'evaluation_seed']

_EVALUATION, _CERTIFICATION = 1, 2          # purpose words of the spawn key
_RESET, _NOISE = 0, 1                       # kind words: reset seed, noise generator
_BASE = {_EVALUATION: 1 << 31, _CERTIFICATION: 3 << 30}    # reset-seed ranges (doc)


def episode_seed(seed: int, trial: int, episode: int) -> int:
    """Return the simulator seed of episode `episode` of trial `trial` (an int < 2**31)."""
    ss = np.random.SeedSequence([int(seed), int(trial), 0, int(episode)])
    return int(ss.generate_state(1)[0] & 0x7FFFFFFF)


def action_rng(seed: int, trial: int) -> np.random.Generator:
    """Return the exploration-noise generator of trial `trial`."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(trial), 1]))


def _stream(seed: int, purpose: int, kind: int, *index: int) -> np.random.SeedSequence:
    """Return the SeedSequence of entropy seed, spawn key (purpose, kind, *index) (doc)."""
    return np.random.SeedSequence(int(seed), spawn_key=(purpose, kind, *map(int, index)))


def _reset_seed(seed: int, purpose: int, *index: int) -> int:
    """Return a reset seed of `purpose` in its own range of [2**31, 2**32) (module doc)."""
    word = int(_stream(seed, purpose, _RESET, *index).generate_state(1)[0])
    return _BASE[purpose] + (word & 0x3FFFFFFF)


def evaluation_seed(seed: int, episode: int) -> int:
    """Return the simulator seed of evaluation episode `episode` (in [2**31, 3 * 2**30))."""
    return _reset_seed(seed, _EVALUATION, episode)


def evaluation_rng(seed: int, episode: int) -> np.random.Generator:
    """Return the exploration-noise generator of evaluation episode `episode`."""
    return np.random.default_rng(_stream(seed, _EVALUATION, _NOISE, episode))


def certification_seed(seed: int, trial: int, episode: int) -> int:
    """Return the simulator seed of certification episode `episode` of trial `trial`."""
    return _reset_seed(seed, _CERTIFICATION, trial, episode)


def certification_rng(seed: int, trial: int, episode: int) -> np.random.Generator:
    """Return the noise generator of certification episode `episode` of trial `trial`."""
    return np.random.default_rng(_stream(seed, _CERTIFICATION, _NOISE, trial, episode))
