"""
Tests for the transition-driven PNAC-Sarsa agent (paper sec. 9, notes sec. 3).

Problem: scalar linear-Gaussian regulation x' = a x + b u + noise, u ~ N(K x, sigma^2),
reward -(q x^2 + rho u^2), episodes of H steps.  J(K) has a closed form (second moments), so
learning progress is measured exactly rather than from noisy returns.
"""

import io

import numpy as np
from pnac_ros.core.agent import AgentConfig, NACAgent
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import DecayingSchedule
import pytest

A_SYS, B_SYS, NOISE, Q_COST, R_COST, H, GAMMA, SIGMA = 1.0, 0.5, 0.1, 1.0, 0.1, 20, 0.95, 0.3
BOX_A, BOX_B = np.array([[1.0], [-1.0]]), np.array([0.6, 0.6])     # |K| <= 0.6
POLICY = GaussianLinearPolicy(1, 1, SIGMA)


def exact_return(K):
    """J(K) = E[sum_t gamma^t r_t] with x_0 ~ N(0, 1), from m_{t+1} = E[x_{t+1}^2]."""
    m, total = 1.0, 0.0
    for t in range(H):
        total += GAMMA ** t * -(Q_COST * m + R_COST * (K * K * m + SIGMA ** 2))
        m = (A_SYS + B_SYS * K) ** 2 * m + B_SYS ** 2 * SIGMA ** 2 + NOISE ** 2
    return total


def make_agent(variant='pnac', **overrides):
    cfg = {'critic': 'sarsa', 'gamma': GAMMA, 'lam': 0.9, 'critic_alpha': 0.003,
           'actor_alpha': 0.02,
           'variant': variant, 'normalise': 'fisher', 'fisher_mu': 0.01, 'warmup_episodes': 10}
    cfg.update(overrides)
    return NACAgent(POLICY, [0.0], 2, AgentConfig(**cfg), A=BOX_A, b=BOX_B)


def run(agent, rng, n_episodes, stop_after_steps=None):
    """Drive the agent like a simulator loop would; the caller samples every action."""
    steps = 0
    for _ in range(n_episodes):
        x = rng.normal()
        agent.begin_episode()
        e = np.array([x])
        u = POLICY.sample(agent.theta, e, rng)
        for t in range(H):
            r = -(Q_COST * x * x + R_COST * u[0] ** 2)
            x_next = A_SYS * x + B_SYS * u[0] + NOISE * rng.normal()
            e_next = np.array([x_next])
            u_next = POLICY.sample(agent.theta, e_next, rng)
            agent.observe([x * x, 1.0], e, u, r, [x_next ** 2, 1.0], e_next, u_next,
                          t == H - 1)
            x, e, u = x_next, e_next, u_next
            steps += 1
            if stop_after_steps is not None and steps == stop_after_steps:
                return (x, e, u, t)
        agent.end_episode()
    return None


@pytest.mark.timeout(120)
def test_learning_improves_return_and_pnac_stays_in_the_box():
    J0 = exact_return(0.0)
    grid = np.linspace(-0.6, 0.6, 121)
    best_in_box = max(exact_return(k) for k in grid)
    results = {}
    for variant in ('nac', 'pnac', 'pnac-e'):
        agent = make_agent(variant)
        run(agent, np.random.default_rng(42), 300)
        thetas = np.array(agent.history['theta'])
        results[variant] = (agent, thetas)
        J_final = exact_return(agent.theta[0])
        assert J_final > J0 + 0.8 * (best_in_box - J0), (variant, J_final, J0)
        ret = np.array(agent.returns)
        assert ret[-50:].mean() > ret[:50].mean() + 3.0
    agent, thetas = results['nac']
    assert np.max(np.abs(thetas)) > 0.9              # unconstrained: leaves the box
    assert False in agent.history['feasible']
    for variant in ('pnac', 'pnac-e'):
        agent, thetas = results[variant]
        assert np.all(thetas @ BOX_A.T <= BOX_B)     # every iterate, exactly
        assert 'projected' in agent.history['status']
        assert exact_return(agent.theta[0]) > best_in_box - 0.05
        assert agent.theta[0] == pytest.approx(-0.6, abs=0.02)


def test_same_inputs_give_identical_theta_sequence():
    seqs = []
    for _ in range(2):
        agent = make_agent('pnac', update_every=7, normalise='l2', actor_alpha=0.05)
        run(agent, np.random.default_rng(3), 40)
        seqs.append((np.array(agent.history['theta']), agent.w, agent.G))
    assert len(seqs[0][0]) > 50
    for a, b in zip(*seqs):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('update_every, critic, steps', [
    ('episode', 'sarsa', {}), (5, 'sarsa', {}), ('episode', 'enac', {}), ('episode', 'lstd', {}),
    ('episode', 'npg', {}), ('episode', 'npg', {'kl_episode': 0.5, 'significance': 0.5}),
    ('episode', 'enac', {'kl_episode': 0.5, 'significance': 0.5})])
def test_state_dict_round_trip_gives_identical_continuation(update_every, critic, steps):
    schedules = {'update_every': update_every, 'warmup_episodes': 2,   # positions matter
                 'critic_alpha': DecayingSchedule(0.003, 500.0),
                 'actor_alpha': DecayingSchedule(0.05, 5.0),
                 'fisher_mu': DecayingSchedule(0.5, 10.0), 'critic': critic,
                 'forgetting': 0.7, 'window': 5, 'update_episodes': 2, **steps}
    agent = make_agent('pnac', **schedules)
    rng = np.random.default_rng(9)
    run(agent, rng, 12)
    mid = run(agent, rng, 1, stop_after_steps=11)     # snapshot in the middle of an episode
    buf = io.BytesIO()
    np.savez(buf, **agent.state_dict())               # checkpoint as plain arrays
    buf.seek(0)
    loaded = dict(np.load(buf, allow_pickle=False))
    clone = make_agent('pnac', **schedules)
    clone.load_state_dict(loaded)
    rng_clone = np.random.default_rng()
    rng_clone.bit_generator.state = rng.bit_generator.state
    for ag, g in ((agent, rng), (clone, rng_clone)):
        x, e, u, t = mid                               # finish the interrupted episode
        for t in range(t + 1, H):
            r = -(Q_COST * x * x + R_COST * u[0] ** 2)
            xn = A_SYS * x + B_SYS * u[0] + NOISE * g.normal()
            en = np.array([xn])
            un = POLICY.sample(ag.theta, en, g)
            ag.observe([x * x, 1.0], e, u, r, [xn ** 2, 1.0], en, un, t == H - 1)
            x, e, u = xn, en, un
        ag.end_episode()
        run(ag, g, 10)
    np.testing.assert_array_equal(np.array(agent.history['theta']),
                                  np.array(clone.history['theta']))
    np.testing.assert_array_equal(agent.theta, clone.theta)
    np.testing.assert_array_equal(agent.w, clone.w)
    np.testing.assert_array_equal(agent.G, clone.G)
    assert agent.returns == clone.returns
    assert agent.history['status'] == clone.history['status']
    assert {'inside', 'projected'} & set(agent.history['status'])     # theta really moved


def test_update_every_k_steps_and_warmup():
    agent = make_agent('nac', update_every=4, warmup_episodes=1)
    run(agent, np.random.default_rng(0), 3)
    # 60 steps in total, updates at steps 4, 8, ...; none during the first (warm-up) episode.
    assert len(agent.history['theta']) == (3 * H) // 4 - H // 4
    assert agent.history['episode'][0] == 1
    agent = make_agent('nac', warmup_episodes=0)
    run(agent, np.random.default_rng(0), 3)
    assert agent.history['episode'] == [1, 2, 3]


def test_bad_use_raises():
    with pytest.raises(ValueError, match='outside the safe region'):
        NACAgent(POLICY, [1.0], 2, AgentConfig(variant='pnac'), A=BOX_A, b=BOX_B)
    with pytest.raises(ValueError, match='variant'):
        NACAgent(POLICY, [0.0], 2, AgentConfig(variant='trpo'), A=BOX_A, b=BOX_B)
    with pytest.raises(ValueError, match='update_every'):
        NACAgent(POLICY, [0.0], 2, AgentConfig(critic='sarsa', update_every=0), A=BOX_A,
                 b=BOX_B)
    with pytest.raises(ValueError, match='theta0'):
        NACAgent(POLICY, [0.0, 1.0], 2, AgentConfig(), A=BOX_A, b=BOX_B)
    agent = make_agent()
    with pytest.raises(RuntimeError):
        agent.observe([0, 1], [0], [0], 0.0, [0, 1], [0], [0], False)
    agent.begin_episode()
    with pytest.raises(RuntimeError):
        agent.begin_episode()
    agent.observe([0, 1], [0], [0], 0.0, None, None, None, True)
    with pytest.raises(RuntimeError):
        agent.observe([0, 1], [0], [0], 0.0, [0, 1], [0], [0], False)
    agent.end_episode()
    other = make_agent(gamma=0.9)
    with pytest.raises(ValueError, match='config'):
        other.load_state_dict(agent.state_dict())


def test_set_theta_moves_inside_the_region_and_forgets_the_old_theta():
    rng = np.random.default_rng(3)
    agent = make_agent(warmup_episodes=0)
    run(agent, rng, 5, stop_after_steps=7)          # stopped in the middle of an episode
    assert agent.in_episode
    agent.set_theta([0.4])
    assert agent.theta.tolist() == [0.4] and not agent.in_episode
    assert agent.episodes_since_update == 0 and agent.since_update == 0
    with pytest.raises(ValueError, match='outside the safe region'):
        agent.set_theta([0.7])                      # |K| <= 0.6
    with pytest.raises(ValueError, match='finite vector'):
        agent.set_theta([np.nan])
    assert agent.theta.tolist() == [0.4]
    run(agent, rng, 3)                              # and learning goes on from there
    assert np.all(np.abs(agent.theta) <= 0.6)
