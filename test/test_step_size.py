"""
Tests for the steps sized by the data (pnac_ros.core.step_size).

The episode trust region's KL bound, the sign-flip significance test and its scaling,
step_scale and the checkpoint.

Plant: a contextual Gaussian bandit run for T steps per episode. Features e_t = (1, z_t),
z_t ~ N(0, I_2),
actions a_t ~ pi(. | e_t, theta) = N(K e_t, diag sigma^2); the reward is either noise alone
(independent of the actions: grad J = 0) or c^T a_t (a strong true gradient: grad_K J =
T c E[e]^T = T c (1, 0, 0), its per-step score terms psi_t r_t about as large as their
noise).
"""

import io

import numpy as np
from pnac_ros.core.agent import AgentConfig, NACAgent
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.step_size import sign_flip_pvalue, significance_scale, trust_length
import pytest

SIGMA = np.array([0.5, 2.0])
POLICY = GaussianLinearPolicy(2, 3, SIGMA)          # n = 6 gains, full K
C = np.array([2.0, 0.5])


def make_agent(variant='nac', box=None, **overrides):
    cfg = {'critic': 'npg', 'gamma': 1.0, 'update_episodes': 1, 'normalise': 'fisher',
           'actor_alpha': 100.0, 'variant': variant}
    cfg.update(overrides)
    A = b = None
    if box is not None:
        A, b = np.vstack([np.eye(6), -np.eye(6)]), np.full(12, box)
    return NACAgent(POLICY, np.zeros(6), 1, AgentConfig(**cfg), A=A, b=b)


def run_episode(agent, rng, T, noise_only=False):
    """Run one episode; return its features E (T, 3) and the ActorStep (or None)."""
    E = np.hstack([np.ones((T, 1)), rng.normal(size=(T, 2))])
    agent.begin_episode()
    a = POLICY.sample(agent.theta, E[0], rng)
    for t in range(T):
        r = rng.normal() if noise_only else float(C @ a)
        done = t == T - 1
        e_next = None if done else E[t + 1]
        a_next = None if done else POLICY.sample(agent.theta, e_next, rng)
        agent.observe([1.0], E[t], a, r, [1.0], e_next, a_next, done)
        a = a_next
    return E, agent.end_episode()


def gaussian_kl(m0, S0, m1, S1):
    """KL(N(m0, S0) || N(m1, S1)), the textbook formula for multivariate Gaussians."""
    S1_inv = np.linalg.inv(S1)
    d = m1 - m0
    return 0.5 * (np.trace(S1_inv @ S0) + d @ S1_inv @ d - len(m0) +
                  np.log(np.linalg.det(S1) / np.linalg.det(S0)))


def episode_kl(theta0, theta1, E):
    """Sum over the episode's features of KL(pi(. | e, theta0) || pi(. | e, theta1))."""
    S = np.diag(SIGMA ** 2)
    return sum(gaussian_kl(POLICY.mean(theta0, e), S, POLICY.mean(theta1, e), S) for e in E)


@pytest.mark.parametrize('T, closed_form', [
    (20, True), (150, True), (700, True), (150, False), (700, False)])
def test_the_episode_kl_of_a_step_is_at_most_epsilon(T, closed_form):
    eps = 2.0
    agent = make_agent(kl_episode=eps, fisher_closed_form=closed_form)
    theta0 = agent.theta
    E, res = run_episode(agent, np.random.default_rng(T), T)
    assert res is not None and res.status == 'unconstrained'
    kl = episode_kl(theta0, res.theta, E)
    if closed_form:         # G is exactly the episode's average Fisher: KL = epsilon
        assert kl <= eps * (1 + 1e-9)
        assert kl == pytest.approx(eps, rel=1e-6)       # alpha 100: the cap binds
    else:                   # the sample Fisher of T >> n steps: within its sampling error
        assert 0.75 * eps <= kl <= 1.25 * eps       # (at T = 20, n = 6 it was 1.45 eps)


def test_a_projected_step_keeps_the_kl_bound():
    eps = 4.0
    agent = make_agent('pnac', box=0.05, kl_episode=eps, fisher_closed_form=True)
    E, res = run_episode(agent, np.random.default_rng(3), 300)
    assert res.status == 'projected'
    assert episode_kl(np.zeros(6), res.theta, E) <= eps * (1 + 1e-9)


def test_trust_length():
    assert trust_length(2.0, 700) == pytest.approx(np.sqrt(4.0 / 700))
    with pytest.raises(ValueError, match='kl_episode'):
        trust_length(0.0, 10)


@pytest.mark.parametrize('k', [8, 16])
def test_sign_flip_pvalue_is_valid_under_noise(k):
    rng = np.random.default_rng(k)
    L = rng.normal(size=(3, 3))
    G = L @ L.T + np.eye(3)
    ps = np.array([sign_flip_pvalue(rng.normal(size=(k, 3)) * [1.0, 5.0, 0.2], G)
                   for _ in range(400)])
    for level in (0.1, 0.3):                  # P(p <= level) <= level (+ 3 binomial sd)
        assert np.mean(ps <= level) <= level + 3 * np.sqrt(level * (1 - level) / 400)
    assert 0.4 < np.mean(ps) < 0.6             # about uniform
    strong = sign_flip_pvalue(np.ones((k, 3)) + 0.01 * rng.normal(size=(k, 3)), G)
    assert strong <= 2.0 ** (1 - k) + 1 / 4096 + 1e-12
    assert sign_flip_pvalue(np.zeros((1, 3)), G) == 1.0


def test_significance_scale():
    assert significance_scale(0.5, 0.0) == 1.0
    assert significance_scale(0.3, 0.3) == 0.0
    assert significance_scale(0.075, 0.3) == 1.0
    assert significance_scale(0.1875, 0.3) == pytest.approx(0.5)


def _scales(noise_only, reps):
    out = []
    for seed in range(reps):
        agent = make_agent(update_episodes=8, significance=0.3, kl_episode=1.0)
        rng = np.random.default_rng(1000 + seed)
        for _ in range(8):
            _, res = run_episode(agent, rng, 50, noise_only)
        out.append(0.0 if res.status == 'not_significant' else res.scale)
    return np.array(out)


def test_pure_noise_gives_no_step_in_most_repetitions():
    scales = _scales(True, 40)
    assert np.mean(scales < 0.05) >= 0.55        # expected about 0.7 at level 0.3
    assert np.mean(scales == 1.0) <= 0.2        # expected about 0.075


def test_a_strong_gradient_gives_a_full_step():
    scales = _scales(False, 20)
    assert np.sum(scales == 1.0) >= 19


def test_not_significant_keeps_theta_and_the_batch():
    agent = make_agent(update_episodes=2, significance=0.3, kl_episode=1.0)
    rng = np.random.default_rng(5)
    statuses = []
    for _ in range(8):
        _, res = run_episode(agent, rng, 30)
        if res is not None:
            statuses.append(res.status)
    # 2 episodes can never be significant (p >= 1/2); the batch grows until it is
    assert statuses[0] == 'not_significant'
    assert 'unconstrained' in statuses
    first = statuses.index('unconstrained')
    assert len(agent.history['theta']) == 4 and first >= 1


def test_shrink_and_grow_steps_scale_the_step():
    lengths = []
    for shrink in (1.0, 0.25):
        agent = make_agent(kl_episode=2.0, fisher_closed_form=True)
        agent.shrink_steps(shrink)
        E, res = run_episode(agent, np.random.default_rng(2), 100)
        lengths.append(episode_kl(np.zeros(6), res.theta, E))
        assert res.scale == shrink
    assert lengths[1] == pytest.approx(lengths[0] * 0.25 ** 2)
    agent = make_agent()
    assert agent.shrink_steps(0.5) == 0.5 and agent.shrink_steps(0.5) == 0.25
    assert agent.grow_steps(2.0) == 0.5 and agent.grow_steps(10.0) == 1.0
    with pytest.raises(ValueError, match='shrink factor'):
        agent.shrink_steps(0.0)
    with pytest.raises(ValueError, match='factor >= 1'):
        agent.grow_steps(0.5)


@pytest.mark.parametrize('critic', ['npg', 'enac'])
def test_checkpoint_round_trip_keeps_step_scale_and_the_step_data(critic):
    cfg = {'critic': critic, 'update_episodes': 3 if critic == 'npg' else 1,
           'significance': 0.3, 'kl_episode': 1.0, 'window': 8}
    agent = make_agent(**cfg)
    rng = np.random.default_rng(11)
    for _ in range(10):
        run_episode(agent, rng, 20)
    agent.shrink_steps(0.5)
    run_episode(agent, rng, 20)
    buf = io.BytesIO()
    np.savez(buf, **agent.state_dict())
    buf.seek(0)
    clone = make_agent(**cfg)
    clone.load_state_dict(dict(np.load(buf, allow_pickle=False)))
    assert clone.actor.step_scale == 0.5
    np.testing.assert_array_equal(clone.step_data.contributions(),
                                  agent.step_data.contributions())
    rng_clone = np.random.default_rng()
    rng_clone.bit_generator.state = rng.bit_generator.state
    for ag, g in ((agent, rng), (clone, rng_clone)):
        for _ in range(6):
            run_episode(ag, g, 20)
    np.testing.assert_array_equal(agent.theta, clone.theta)
    assert agent.history['status'] == clone.history['status']
    assert {'unconstrained'} & set(agent.history['status'])


def test_a_checkpoint_without_the_step_fields_still_loads():
    agent = make_agent()
    rng = np.random.default_rng(4)
    for _ in range(3):
        run_episode(agent, rng, 20)
    state = agent.state_dict()
    old = {k: v for k, v in state.items()
           if not k.startswith('step_data.') and k != 'actor.step_scale'}
    old['config'] = old['config'].replace(", 'kl_episode': 0.0, 'significance': 0.0", '')
    assert old['config'] != state['config']
    clone = make_agent()
    clone.shrink_steps(0.5)
    clone.load_state_dict(old)
    assert clone.actor.step_scale == 1.0
    np.testing.assert_array_equal(clone.theta, agent.theta)


def test_the_incremental_critic_tells_the_actor_t_from_its_finished_episodes():
    agent = make_agent(critic='sarsa', update_every=7, kl_episode=1.0, critic_alpha=0.01)
    seen = []
    step = agent.actor.step

    def spy(theta, w, G, steps=1.0, scale=1.0):
        seen.append((agent.episode, steps, scale))
        return step(theta, w, G, steps, scale)

    agent.actor.step = spy
    rng = np.random.default_rng(8)
    for T in (10, 30, 20):
        run_episode(agent, rng, T)
    # updates at steps 7, 14, ..., 56: during episode 0 its clock t (7); then the mean
    # length of the finished episodes (10; from step 42 on, (10 + 30) / 2)
    assert [s for _, s, _ in seen] == [7.0, 10.0, 10.0, 10.0, 10.0, 20.0, 20.0, 20.0]
    assert all(scale == 1.0 for _, _, scale in seen)     # sarsa's steps are not scaled
