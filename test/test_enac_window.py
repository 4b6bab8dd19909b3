"""
eNAC across policy updates (re-scored, importance-weighted window) and its rank check.

On the linear plant of lq_plant.py (exact natural gradients): episodes of theta_a, then an
actor step to theta_b. The window made theta_b's by importance weights gives theta_b's
natural gradient; the old window, kept as it was, gives theta_a's. A step far beyond what
the old episodes can say about empties the window; and the regression counts the
regressors it fits (2 gains + 3 start-state features with spread), not n + 1 episodes.
"""

import lq_plant as P
import numpy as np
from pnac_ros.core import AgentConfig, make_critic, NACAgent, SafeRegionBuilder
from pnac_ros.core.critics.enac import DROP
import pytest

THETA_A = P.THETA
BATCHES, PER_BATCH = 16, 1000


def _critic(window=100000, **kw):
    """Return an eNAC critic on the plant (gamma 1, window episodes)."""
    return make_critic(AgentConfig(critic='enac', gamma=1.0, window=window, **kw),
                       P.N_PHI, P.POLICY)


def _step(q):
    """Return d along a fixed direction with d^T F_a d = q (trajectory KL about q / 2)."""
    _, F, _ = P.natural_gradient(THETA_A)
    u = np.array([1.0, 0.5])
    return u * np.sqrt(q / (u @ F @ u))


@pytest.mark.timeout(240)
def test_after_a_step_the_window_estimates_the_new_policys_natural_gradient():
    # BATCHES independent windows of PER_BATCH episodes of theta_a, each then stepped by d
    # (trajectory KL about 0.25 nats): the mean of the re-weighted estimates, within 4 of
    # its standard errors of theta_b's natural gradient; the windows as the old critic kept
    # them, beyond 8 of theirs (they estimate theta_a's).
    d = _step(0.5)
    w_a, w_b = P.natural_gradient(THETA_A)[2], P.natural_gradient(THETA_A + d)[2]
    rng = np.random.default_rng(11)
    kept, moved = [], []
    for _ in range(BATCHES):
        critic = _critic()
        for episode in P.episodes(THETA_A, PER_BATCH, rng):
            critic.end_episode(episode)
        kept.append(critic.estimate().w)
        critic.after_step(d)
        moved.append(critic.estimate().w)
        rho = np.minimum(np.exp(critic.win.logw), np.sqrt(PER_BATCH))   # truncated
        np.testing.assert_allclose(critic.weights(), rho / rho.sum(), rtol=1e-12)
    for w, target, other in ((moved, w_b, None), (kept, w_a, w_b)):
        mean, se = np.mean(w, axis=0), np.std(w, axis=0, ddof=1) / np.sqrt(BATCHES)
        assert np.all(np.abs(mean - target) <= 4 * se), (mean, target, se)
        if other is not None:
            assert np.max(np.abs(mean - other) / se) > 8, (mean, other, se)


def test_the_importance_weight_is_the_exact_likelihood_ratio_of_the_episode():
    d = _step(0.3)
    critic = _critic()
    x, u, r = P.sample(THETA_A, 3, np.random.default_rng(2))
    for episode in P.episodes(THETA_A, 3, np.random.default_rng(2)):
        critic.end_episode(episode)
    critic.after_step(d)
    for i in range(3):
        ratio = sum(P.POLICY.log_prob(THETA_A + d, x[i, t], u[i, t:t + 1]) -
                    P.POLICY.log_prob(THETA_A, x[i, t], u[i, t:t + 1]) for t in range(P.H))
        assert critic.win.logw[i] == pytest.approx(ratio, rel=1e-9, abs=1e-9)
        rescored = P.POLICY.scores(THETA_A + d, x[i, :P.H], u[i, :, None]).sum(axis=0)
        np.testing.assert_allclose(critic.win.Psi[i], rescored, rtol=1e-9, atol=1e-9)


def test_a_step_the_old_episodes_cannot_follow_empties_the_window():
    d = _step(400.0)                        # log rho ~ N(-200, 400): every rho << DROP
    critic = _critic()
    for episode in P.episodes(THETA_A, 10, np.random.default_rng(3)):
        critic.end_episode(episode)
    assert critic.estimate() is not None
    critic.after_step(d)
    assert len(critic.win.R) == 0 and critic.estimate() is None
    for episode in P.episodes(THETA_A + d, 5, np.random.default_rng(4)):
        critic.end_episode(episode)
    assert critic.estimate() is None        # 5 fresh episodes: 5 regressors need 6
    assert np.all(critic.win.logw == 0.0) and DROP < 1.0
    critic.on_policy_update()               # a roll-back: theta moved, unknown by how much
    assert len(critic.win.R) == 0


def test_the_rank_check_counts_the_regressors_it_fits():
    episodes = list(P.episodes(THETA_A, 8, np.random.default_rng(5)))
    critic = _critic(ridge=0.0)             # window 100000: baseline fitted, p = 2 + 3
    for i, episode in enumerate(episodes[:6]):
        critic.end_episode(episode)
        assert (critic.estimate() is None) == (i + 1 < 6), i     # n + 1 = 3 is too few
    win = critic.win
    X = np.hstack([win.Psi, win.Phi0[:, 1:]])            # the constant feature: no spread
    Xc, Rc = X - X.mean(axis=0), win.R - win.R.mean()
    assert np.linalg.matrix_rank(Xc) == 5
    np.testing.assert_allclose(critic.estimate().w, np.linalg.lstsq(Xc, Rc)[0][:2],
                               rtol=1e-4)
    short = _critic(window=5, ridge=0.0)    # too short for the baseline: the scores alone
    for i, episode in enumerate(episodes):
        short.end_episode(episode)
        assert (short.estimate() is None) == (i + 1 < 3)
    win = short.win
    Xc, Rc = win.Psi - win.Psi.mean(axis=0), win.R - win.R.mean()
    np.testing.assert_allclose(short.estimate().w, np.linalg.lstsq(Xc, Rc)[0], rtol=1e-4)


@pytest.mark.timeout(120)
def test_the_agent_hands_its_steps_to_the_critic():
    region = SafeRegionBuilder(['kp', 'kd']).bounds('kp', -6, 0).bounds('kd', -3, 0).build()
    config = AgentConfig(critic='enac', gamma=1.0, window=12, actor_alpha=0.05,
                         normalise='fisher')
    agent = NACAgent(P.POLICY, P.THETA, P.N_PHI, config, region.A, region.b)
    P.drive(agent, np.random.default_rng(6), 8)
    assert agent.actor.k >= 1
    thetas = [THETA_A] + agent.history['theta']
    # every stored episode's Psi is its score sum at the current theta: E[Psi] = 0 there
    win = agent.critic.win
    assert len(win.R) > 0 and np.all(np.isfinite(win.logw)) and np.any(win.logw != 0.0)
    assert not np.array_equal(thetas[-1], THETA_A)
