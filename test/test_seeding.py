"""
Every purpose draws from streams of its own: training, evaluation, certification.

Over 20 trials x 1,000 episodes: the reset seeds of evaluation and certification are
disjoint from every training reset seed (and from each other), their generators' first
draws are disjoint from every training generator's, and no two streams of different
purposes hash the same SeedSequence input (entropy and spawn key, after numpy's padding).
The training streams are exactly the ones every shipped result was drawn from.
"""

import numpy as np
from pnac_ros.config import seeding
from pnac_ros.experiment import evaluate

SEED, TRIALS, EPISODES = 7, 20, 1000


def _assembled(ss):
    """Return the words a SeedSequence hashes (numpy >= 1.19: zero-padded before a key)."""
    words = []
    for x in np.atleast_1d(ss.entropy):
        x = int(x)
        words += [x & 0xFFFFFFFF] + ([x >> 32] if x >> 32 else [])
    if ss.spawn_key:
        words += [0] * (4 - len(words))
        words += list(ss.spawn_key)
    return tuple(words + [0] * (4 - len(words)))    # short entropy hashes as if padded


def test_training_streams_are_the_shipped_ones():
    ss = np.random.SeedSequence([SEED, 3, 0, 12])
    assert seeding.episode_seed(SEED, 3, 12) == int(ss.generate_state(1)[0] & 0x7FFFFFFF)
    expect = np.random.default_rng(np.random.SeedSequence([SEED, 3, 1])).standard_normal(3)
    assert np.array_equal(seeding.action_rng(SEED, 3).standard_normal(3), expect)


def test_evaluation_and_certification_are_disjoint_from_training_by_construction():
    training = {seeding.episode_seed(SEED, t, k) for t in range(TRIALS) for k in range(EPISODES)}
    evaluation = [seeding.evaluation_seed(SEED, j) for j in range(EPISODES)]
    certification = {seeding.certification_seed(SEED, t, k) for t in range(TRIALS)
                     for k in range(EPISODES)}
    assert len(set(evaluation)) == EPISODES and len(certification) == TRIALS * EPISODES
    assert max(training) < 2 ** 31 <= min(evaluation) <= max(evaluation) < 3 * 2 ** 30
    assert 3 * 2 ** 30 <= min(certification) <= max(certification) < 2 ** 32
    assert not training & set(evaluation) and not training & certification
    assert not set(evaluation) & certification
    # The generators: first draws of every stream, all distinct across purposes.
    first = {'training': {seeding.action_rng(SEED, t).integers(2 ** 63) for t in range(TRIALS)},
             'evaluation': {seeding.evaluation_rng(SEED, j).integers(2 ** 63)
                            for j in range(EPISODES)},
             'certification': {seeding.certification_rng(SEED, t, k).integers(2 ** 63)
                               for t in range(TRIALS) for k in range(EPISODES)}}
    assert sum(map(len, first.values())) == len(set().union(*first.values()))


def test_no_two_purposes_hash_the_same_seed_sequence_input():
    def ss_of(rng):
        return rng.bit_generator.seed_seq
    inputs = {
        'training': {_assembled(np.random.SeedSequence([SEED, t, 0, k]))
                     for t in range(TRIALS) for k in range(EPISODES)}
        | {_assembled(ss_of(seeding.action_rng(SEED, t))) for t in range(TRIALS)},
        'evaluation': {_assembled(ss_of(seeding.evaluation_rng(SEED, j)))
                       for j in range(EPISODES)},
        'certification': {_assembled(ss_of(seeding.certification_rng(SEED, t, k)))
                          for t in range(TRIALS) for k in range(EPISODES)}}
    assert sum(map(len, inputs.values())) == len(set().union(*inputs.values()))
    # The collision this replaces: [seed, 2, j] hashed as trial 2's episode-0 reset stream.
    old = np.random.SeedSequence([SEED, 2, 5]).generate_state(1)
    assert np.array_equal(old, np.random.SeedSequence([SEED, 2, 5, 0]).generate_state(1))
    assert _assembled(np.random.SeedSequence([SEED, 2, 5])) == (SEED, 2, 5, 0)


def test_the_assembled_words_are_what_numpy_hashes():
    for ss in (seeding.evaluation_rng(SEED, 3).bit_generator.seed_seq,
               seeding.certification_rng(SEED, 2, 9).bit_generator.seed_seq,
               np.random.SeedSequence([SEED, 1, 1])):
        same = np.random.SeedSequence(list(_assembled(ss)))
        assert np.array_equal(ss.generate_state(4), same.generate_state(4))


def test_evaluate_re_exports_the_evaluation_streams():
    assert evaluate.evaluation_seed is seeding.evaluation_seed
    assert evaluate.evaluation_rng is seeding.evaluation_rng
