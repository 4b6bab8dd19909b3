"""
The episodic critics at gamma < 1 converge to their own, exactly computed targets.

On the finite MDP of test_critic.py (gamma 0.7, where the targets part ways; they all
coincide at gamma = 1, checked below) each critic's w is compared with what it converges
to (test/mdp_targets.py derives each): eNAC to (sum_t gamma^2t F_t)^-1 sum_t gamma^2t g_t,
npg to (sum_t F_t)^-1 sum_t g_t, LSTD(1) to its TD fixed point; none of them to the natural
gradient of J_gamma. The tolerance is the sample's own: the standard error SE of w from B
independent batches (std over batches / sqrt(B), for the estimate from all of them), w
within 4 SE of its target (component-wise) and every other critic's target beyond 6 SE, so
that the test can tell the targets apart at this sample size.
"""

from mdp_targets import targets
import numpy as np
from pnac_ros.core import AgentConfig, Episode, make_critic
import pytest
from test_critic import H, policy_table, S, sample_episodes, THETA

GAMMA = 0.7
SETTINGS = {'enac': {'critic': 'enac', 'window': 100000},
            'npg': {'critic': 'npg'},
            'lstd': {'critic': 'lstd', 'lam': 1.0}}
BATCHES, PER_BATCH = 8, 2500


class _Scores:
    """What make_critic needs of a policy for critics fed whole Episode objects."""

    def __init__(self, n):
        self.n_params = n


def _episodes(n, rng):
    _, psi_tab = policy_table(THETA)
    s, a, r = sample_episodes(THETA, n, rng)
    return [Episode(psi_tab[s[i, :H], a[i, :H]], None, np.eye(S)[s[i, :H]], r[i, :H],
                    terminal=True) for i in range(n)]


def _estimate(name, episodes, gamma):
    critic = make_critic(AgentConfig(gamma=gamma, **SETTINGS[name]), S, _Scores(len(THETA)))
    for episode in episodes:
        critic.end_episode(episode)
    return critic.estimate().w


def test_the_targets_coincide_at_gamma_one_and_part_at_gamma_below():
    at_one = targets(THETA, 1.0)
    for w in at_one.values():
        np.testing.assert_allclose(w, at_one['natural'], rtol=1e-10)
    apart = targets(THETA, GAMMA)
    names = sorted(apart)
    gaps = [np.linalg.norm(apart[a] - apart[b]) for a in names for b in names if a < b]
    assert min(gaps) > 0.03, apart


@pytest.mark.timeout(240)
@pytest.mark.parametrize('name', sorted(SETTINGS))
def test_each_critic_converges_at_gamma_below_one_to_its_own_target(name):
    rng = np.random.default_rng(70 + sorted(SETTINGS).index(name))
    batches = [_episodes(PER_BATCH, rng) for _ in range(BATCHES)]
    per_batch = np.array([_estimate(name, b, GAMMA) for b in batches])
    se = per_batch.std(axis=0, ddof=1) / np.sqrt(BATCHES)
    w = _estimate(name, [e for b in batches for e in b], GAMMA)
    goal = targets(THETA, GAMMA)
    assert np.all(np.abs(w - goal[name]) <= 4 * se), (name, w, goal[name], se)
    for other, target in goal.items():
        if other != name:
            assert np.max(np.abs(w - target) / se) > 6, (name, other, w, target, se)
