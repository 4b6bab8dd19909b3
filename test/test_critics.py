"""
The critic family against exact answers, and every critic learning on the plant.

Each w converges to the natural gradient of the objective it claims (test/lq_plant.py: a
linear plant under the Gaussian PD policy whose return, gradient and Fisher are exact);
eNAC and LSTD also on the finite MDP of test_critic.py.
"""

import lq_plant as P
import numpy as np
from pnac_ros.core import AgentConfig, DecayingSchedule, Episode, make_critic, NACAgent
from pnac_ros.core import SafeRegionBuilder
import pytest
from test_critic import exact_quantities, policy_table, sample_episodes
from test_critic import H as MDP_H
from test_critic import S as MDP_S
from test_critic import THETA as MDP_THETA


def cosine(a, b):
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


# theta where the discounted (gamma 0.7) and the undiscounted natural gradients part ways.
THETA_APART, GAMMA_APART = np.array([-4.0, -0.5]), 0.7
EPISODIC = {'enac': {'critic': 'enac', 'gamma': 1.0, 'window': 100000},
            'npg': {'critic': 'npg', 'gamma': 1.0},
            'lstd': {'critic': 'lstd', 'gamma': 1.0, 'lam': 1.0}}


def test_the_plant_separates_the_two_objectives():
    _, _, w_return = P.natural_gradient(THETA_APART)
    _, _, w_discounted = P.natural_gradient(THETA_APART, GAMMA_APART)
    assert cosine(w_return, w_discounted) < 0.7
    # The exact return is right: Monte Carlo agrees within four standard errors.
    _, _, r = P.sample(THETA_APART, 20000, np.random.default_rng(0))
    R = r.sum(axis=1)
    assert abs(R.mean() - P.exact_return(THETA_APART)) < 4 * R.std() / np.sqrt(len(R))


@pytest.mark.parametrize('name', sorted(EPISODIC))
def test_episodic_critics_converge_to_the_natural_gradient_of_the_episode_return(name):
    _, _, w_return = P.natural_gradient(THETA_APART)
    _, _, w_discounted = P.natural_gradient(THETA_APART, GAMMA_APART)
    critic = make_critic(AgentConfig(**EPISODIC[name]), P.N_PHI, P.POLICY)
    for episode in P.episodes(THETA_APART, 4000, np.random.default_rng(1)):
        critic.end_episode(episode)
    w = critic.estimate().w
    assert cosine(w, w_return) >= 0.95, (name, w, w_return)       # within 4000 episodes
    assert cosine(w, w_discounted) < 0.8


@pytest.mark.timeout(120)
def test_unbiased_sarsa_converges_to_the_discounted_natural_gradient_instead():
    _, _, w_return = P.natural_gradient(THETA_APART)
    _, _, w_discounted = P.natural_gradient(THETA_APART, GAMMA_APART)
    config = AgentConfig(critic='sarsa', gamma=GAMMA_APART, lam=1.0, unbiased=True,
                         critic_alpha=DecayingSchedule(0.01, 20000.0))
    critic = make_critic(config, P.N_PHI, P.POLICY)
    x, u, r = P.sample(THETA_APART, 1500, np.random.default_rng(1))
    phi = P.features(x)
    for i in range(len(x)):
        critic.begin_episode()
        for t in range(P.H):
            done = t == P.H - 1
            psi = P.POLICY.score(THETA_APART, x[i, t], u[i, t:t + 1])
            psi_next = None if done else P.POLICY.score(THETA_APART, x[i, t + 1],
                                                        u[i, t + 1:t + 2])
            critic.step(phi[i, t], psi, r[i, t], phi[i, t + 1], psi_next, done, t, x[i, t])
    w = critic.estimate().w
    assert cosine(w, w_discounted) >= 0.95, (w, w_discounted)       # within 1500 episodes
    assert cosine(w, w_return) < 0.8


def _mdp_episodes(n, rng):
    """Episodes of the finite MDP of test_critic.py (logistic policy, tabular phi)."""
    _, psi_tab = policy_table(MDP_THETA)
    s, a, r = sample_episodes(MDP_THETA, n, rng)
    for i in range(n):
        yield Episode(psi_tab[s[i, :MDP_H], a[i, :MDP_H]], None, np.eye(MDP_S)[s[i, :MDP_H]],
                      r[i, :MDP_H], terminal=True)


@pytest.mark.parametrize('name', ['enac', 'lstd'])
def test_enac_and_lstd_on_the_finite_mdp_reach_its_exact_natural_gradient(name):
    _, _, _, _, w_natural, _ = exact_quantities(MDP_THETA, gamma=1.0)
    config = AgentConfig(**EPISODIC[name])
    critic = make_critic(config, MDP_S, _Scores(len(MDP_THETA)))
    for episode in _mdp_episodes(20000, np.random.default_rng(7)):
        critic.end_episode(episode)
    w = critic.estimate().w
    err = np.linalg.norm(w - w_natural) / np.linalg.norm(w_natural)
    assert err < 0.05, (name, w, w_natural, err)


class _Scores:
    """What make_critic needs of a policy for critics fed whole Episode objects."""

    def __init__(self, n):
        self.n_params = n


def _identical(n, T=30):
    psi = np.tile([[1.0, -0.5]], (T, 1))
    e = np.tile([[0.3, 0.1]], (T, 1))
    return [Episode(psi, e, P.features(e), -np.ones(T)) for _ in range(n)]


def test_enac_with_fewer_than_n_plus_one_or_identical_episodes_gives_no_estimate():
    critic = make_critic(AgentConfig(critic='enac', gamma=1.0), P.N_PHI, P.POLICY)
    assert critic.estimate() is None
    episodes = list(P.episodes(P.THETA, 3, np.random.default_rng(0)))
    for episode in episodes[:2]:                        # n = 2 gains: 3 episodes needed
        critic.end_episode(episode)
        assert critic.estimate() is None
    critic.end_episode(episodes[2])
    assert critic.estimate() is not None
    same = make_critic(AgentConfig(critic='enac', gamma=1.0, window=8), P.N_PHI, P.POLICY)
    for episode in _identical(8):
        same.end_episode(episode)
    assert same.estimate() is None                      # no spread in Psi: nothing to fit


@pytest.mark.parametrize('name', ['lstd', 'npg'])
def test_least_squares_critics_without_data_give_no_estimate_and_never_raise(name):
    critic = make_critic(AgentConfig(critic=name, gamma=1.0), P.N_PHI, P.POLICY)
    assert critic.estimate() is None
    for episode in _identical(3):
        critic.end_episode(episode)
    est = critic.estimate()                             # rank deficient: ridge-defined
    assert est is not None and np.all(np.isfinite(est.w))
    assert np.all(np.linalg.eigvalsh(est.G) > 0)


def test_an_agent_whose_critic_has_no_estimate_keeps_theta_and_says_so():
    region = SafeRegionBuilder(['kp', 'kd']).bounds('kp', -6, 0).bounds('kd', -3, 0).build()
    agent = NACAgent(P.POLICY, P.THETA, P.N_PHI, AgentConfig(critic='enac', gamma=1.0,
                                                             normalise='fisher'),
                     region.A, region.b)
    P.drive(agent, np.random.default_rng(0), 3)
    assert agent.history['status'][:2] == ['no_estimate', 'no_estimate']
    assert [list(t) for t in agent.history['theta'][:2]] == [list(P.THETA)] * 2
    assert agent.history['status'][2] in ('inside', 'projected')
    assert agent.actor.k == 1                           # only the real step counted


LEARNING = {
    'sarsa': {'critic': 'sarsa', 'gamma': 0.95, 'lam': 1.0, 'critic_alpha': 0.01,
              'warmup_episodes': 2},
    'enac': {'critic': 'enac', 'gamma': 1.0, 'window': 10},
    'lstd': {'critic': 'lstd', 'gamma': 1.0, 'lam': 1.0, 'forgetting': 0.5,
             'update_episodes': 2},
    'npg': {'critic': 'npg', 'gamma': 1.0, 'update_episodes': 2},
}


@pytest.mark.timeout(120)
@pytest.mark.parametrize('name', sorted(LEARNING))
def test_every_critic_improves_the_exact_return_on_the_plant(name):
    region = SafeRegionBuilder(['kp', 'kd']).bounds('kp', -6, 0).bounds('kd', -3, 0).build()
    grid = [np.array([a, b]) for a in np.linspace(-6, 0, 31) for b in np.linspace(-3, 0, 16)]
    J0, best = P.exact_return(P.THETA), max(P.exact_return(k) for k in grid)
    fractions = []
    for seed in range(5):
        config = AgentConfig(actor_alpha=0.1, normalise='fisher', **LEARNING[name])
        agent = NACAgent(P.POLICY, P.THETA, P.N_PHI, config, region.A, region.b)
        P.drive(agent, np.random.default_rng(seed), 60)     # 60 episodes of 40 steps
        assert region.contains(agent.theta)
        fractions.append((P.exact_return(agent.theta) - J0) / (best - J0))
    assert np.median(fractions) >= 0.7, (name, fractions)


def test_settle_angle_lets_the_actor_step_only_once_successive_w_agree():
    region = SafeRegionBuilder(['kp', 'kd']).bounds('kp', -6, 0).bounds('kd', -3, 0).build()

    def statuses(angle):
        config = AgentConfig(critic='lstd', gamma=1.0, forgetting=1.0, settle_angle=angle,
                             normalise='fisher')
        agent = NACAgent(P.POLICY, P.THETA, P.N_PHI, config, region.A, region.b)
        P.drive(agent, np.random.default_rng(3), 8)
        return agent.history['status']

    loose, never = statuses(180.0), statuses(1e-9)
    assert loose[0] == 'not_settled'                    # no earlier w to compare with
    assert all(s in ('inside', 'projected') for s in loose[1:])
    assert never == ['not_settled'] * 8                 # w never repeats to 1e-9 degrees
