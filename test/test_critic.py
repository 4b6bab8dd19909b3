"""Tests for the NAC-Sarsa critic (notes section 3), including the decisive bias test."""

import numpy as np
from pnac_ros.core.critic import SarsaCritic
from pnac_ros.core.schedules import DecayingSchedule
import pytest


def lambda_return_forward_view(c, X, r, gamma, lam, rho):
    """
    sum_t rho_t x_t (G^lambda_t - c.x_t) for one terminating episode, c held fixed.

    G^lambda_t = r_t + gamma ((1 - lam) c.x_{t+1} + lam G^lambda_{t+1}), G^lambda_T = r_T at
    the terminal step T.  Computed from the recursion, independently of TD errors.
    """
    T = len(r)
    G = np.zeros(T)
    G[-1] = r[-1]
    for t in reversed(range(T - 1)):
        G[t] = r[t] + gamma * ((1 - lam) * (c @ X[t + 1]) + lam * G[t + 1])
    return sum(rho[t] * X[t] * (G[t] - c @ X[t]) for t in range(T))


@pytest.mark.parametrize('unbiased', [True, False])
@pytest.mark.parametrize('lam', [0.0, 0.6, 1.0])
def test_trace_update_equals_weighted_lambda_return_forward_view(unbiased, lam):
    rng = np.random.default_rng(int(10 * lam) + unbiased)
    n_phi, n_psi, T, gamma = 3, 2, 7, 0.8
    X = rng.normal(size=(T, n_phi + n_psi))
    r = rng.normal(size=T)
    c0 = rng.normal(size=n_phi + n_psi)
    eps = 1e-7                      # tiny step: online = offline up to O(eps^2)
    cr = SarsaCritic(n_phi, n_psi, gamma, lam, eps, unbiased=unbiased)
    cr.load_state_dict({**cr.state_dict(), 'c': c0})
    cr.begin_episode()
    for t in range(T):
        done = t == T - 1
        cr.step(X[t, :n_phi], X[t, n_phi:], r[t],
                None if done else X[t + 1, :n_phi], None if done else X[t + 1, n_phi:], done)
    rho = gamma ** np.arange(T) if unbiased else np.ones(T)
    expect = lambda_return_forward_view(c0, X, r, gamma, lam, rho)
    np.testing.assert_allclose((cr.c - c0) / eps, expect, rtol=1e-5, atol=1e-6)


def test_terminal_transition_does_not_bootstrap_and_episode_clock_resets():
    cr = SarsaCritic(1, 1, 0.5, 1.0, 0.1, unbiased=True)
    x0 = np.array([1.0, 2.0])
    cr.begin_episode()
    delta = cr.step(x0[:1], x0[1:], 3.0, None, None, done=True)
    assert delta == 3.0                              # no gamma Q(s') term
    np.testing.assert_allclose(cr.c, 0.1 * 3.0 * x0)
    assert not cr.in_episode
    with pytest.raises(RuntimeError):
        cr.step(x0[:1], x0[1:], 1.0, x0[:1], x0[1:])
    # A later episode starts again with weight gamma^0 = 1 and an empty trace.
    cr2 = SarsaCritic(1, 1, 0.5, 1.0, 0.1, unbiased=True)
    cr2.begin_episode()
    cr2.step([0.0], [0.0], 0.0, [0.0], [0.0])
    cr2.step([0.0], [0.0], 0.0, [0.0], [0.0])
    cr2.begin_episode()
    assert cr2.t == 0 and cr2.rho == 1.0
    cr2.step(x0[:1], x0[1:], 3.0, None, None, done=True)
    np.testing.assert_allclose(cr2.c, 0.1 * 3.0 * x0)


def test_w_after_update_options_and_state_dict():
    for mode, factor in (('keep', 1.0), ('decay', 0.25), ('reset', 0.0)):
        cr = SarsaCritic(2, 2, 0.9, 0.5, 0.1, w_after_update=mode, w_decay=0.25)
        cr.begin_episode()
        cr.step([1.0, 0.0], [1.0, -1.0], 1.0, [0.0, 1.0], [0.5, 0.5])
        v, w = cr.v, cr.w
        assert np.any(w != 0)
        cr.on_policy_update()
        np.testing.assert_array_equal(cr.w, factor * w)
        np.testing.assert_array_equal(cr.v, v)
    a = SarsaCritic(2, 1, 0.9, 0.7, DecayingSchedule(0.1, 5.0))
    rng = np.random.default_rng(0)
    data = rng.normal(size=(12, 7))
    a.begin_episode()
    for row in data[:6]:
        a.step(row[:2], row[2:3], row[3], row[4:6], row[6:7])
    b = SarsaCritic(2, 1, 0.9, 0.7, DecayingSchedule(0.1, 5.0))
    b.load_state_dict(a.state_dict())
    for row in data[6:]:
        for cr in (a, b):
            cr.step(row[:2], row[2:3], row[3], row[4:6], row[6:7])
    np.testing.assert_array_equal(a.c, b.c)
    np.testing.assert_array_equal(a.trace, b.trace)


def test_bad_arguments():
    with pytest.raises(ValueError, match='gamma'):
        SarsaCritic(1, 1, 1.5, 0.5, 0.1)
    with pytest.raises(ValueError, match='lam'):
        SarsaCritic(1, 1, 0.9, -0.1, 0.1)
    with pytest.raises(ValueError, match='w_after_update'):
        SarsaCritic(1, 1, 0.9, 0.5, 0.1, w_after_update='forget')
    with pytest.raises(ValueError, match='alpha'):
        SarsaCritic(1, 1, 0.9, 0.5, 0.0)
    cr = SarsaCritic(2, 1, 0.9, 0.5, 0.1)
    with pytest.raises(RuntimeError, match='begin_episode'):
        cr.step([0, 0], [0], 0.0, [0, 0], [0])
    cr.begin_episode()
    with pytest.raises(ValueError, match='phi must'):
        cr.step([0], [0], 0.0, [0, 0], [0])
    with pytest.raises(ValueError, match='psi_next'):
        cr.step([0, 0], [0], 0.0, [0, 0], [0, 0])
    with pytest.raises(ValueError, match='r must'):
        cr.step([0, 0], [0], np.nan, [0, 0], [0])
    with pytest.raises(ValueError, match='finite'):
        cr.step([0, np.inf], [0], 0.0, [0, 0], [0])


# ---------------------------------------------------------------------------------------
# The decisive test: a finite MDP where the natural gradient of the discounted return is
# known exactly.  States 0..3 on a line, start in 0, horizon H (the last step is terminal);
# action 1 moves right w.p. 0.8, action 0 moves left w.p. 0.8 (else stay).  Logistic policy
# pi(1|s) = sigmoid(theta . x(s)), x(s) = [1, s/3], so psi(s, a) = x(s) (a - pi(1|s)).  The
# state distribution drifts from s=0 towards the right during an episode, so the gamma^t
# weighting of time steps matters.
S, H, GAMMA = 4, 8, 0.7
P = np.zeros((S, 2, S))
for _s in range(S):
    P[_s, 1, min(_s + 1, S - 1)] += 0.8
    P[_s, 1, _s] += 0.2
    P[_s, 0, max(_s - 1, 0)] += 0.8
    P[_s, 0, _s] += 0.2
R = np.array([[0.0, -0.2], [0.0, -0.2], [0.5, 0.3], [1.0, 0.8]])
XPOL = np.stack([np.ones(S), np.arange(S) / (S - 1)], axis=1)
THETA = np.array([0.3, -0.5])


def policy_table(theta):
    p1 = 1.0 / (1.0 + np.exp(-XPOL @ theta))
    pi = np.stack([1.0 - p1, p1], axis=1)                               # S x A
    psi = np.stack([XPOL * (0.0 - p1[:, None]), XPOL * (1.0 - p1[:, None])], axis=1)
    return pi, psi                                                        # S x A x d


def exact_quantities(theta, gamma=GAMMA):
    """J, grad J, G_gamma, d_t and the exact fixed points of both critics, by enumeration."""
    pi, psi = policy_table(theta)
    d = np.zeros((H, S))
    d[0, 0] = 1.0
    for t in range(1, H):
        d[t] = np.einsum('s,sa,sap->p', d[t - 1], pi, P)
    Q = [None] * H
    V = np.zeros(S)
    for t in reversed(range(H)):
        Q[t] = R + (gamma * P @ V if t < H - 1 else 0.0)                  # time-dependent Q
        V = (pi * Q[t]).sum(axis=1)
    J = V[0]
    g_t = [np.einsum('s,sa,sad,sa->d', d[t], pi, psi, Q[t]) for t in range(H)]
    F_t = [np.einsum('s,sa,sad,sae->de', d[t], pi, psi, psi) for t in range(H)]
    grad = sum(gamma ** t * g_t[t] for t in range(H))
    G_gamma = sum(gamma ** t * F_t[t] for t in range(H))
    w_natural = np.linalg.solve(G_gamma, grad)
    w_biased_fixed_point = np.linalg.solve(sum(F_t), sum(g_t))
    return J, grad, G_gamma, d, w_natural, w_biased_fixed_point


def sample_episodes(theta, n, rng):
    pi, _ = policy_table(theta)
    s = np.zeros((n, H + 1), dtype=int)
    a = np.zeros((n, H + 1), dtype=int)
    u_a, u_s = rng.random((n, H + 1)), rng.random((n, H))
    for t in range(H + 1):
        a[:, t] = u_a[:, t] < pi[s[:, t], 1]
        if t < H:
            s[:, t + 1] = (u_s[:, t:t + 1] > P[s[:, t], a[:, t]].cumsum(axis=1)).sum(axis=1)
    return s, a, R[s, a]


def test_exact_gradient_of_the_test_mdp_matches_finite_differences():
    h = 1e-6
    J = lambda th: exact_quantities(th)[0]  # noqa: E731
    fd = np.array([(J(THETA + h * u) - J(THETA - h * u)) / (2 * h) for u in np.eye(2)])
    _, grad, G_gamma, d, w_nat, w_b = exact_quantities(THETA)
    np.testing.assert_allclose(grad, fd, rtol=1e-7)
    # Monte Carlo check of the sampler and of J.
    s, a, r = sample_episodes(THETA, 40000, np.random.default_rng(1))
    mc = (r[:, :H] * GAMMA ** np.arange(H)).sum(axis=1)
    assert abs(mc.mean() - J(THETA)) < 4 * mc.std() / np.sqrt(len(mc))
    # The problem really separates the two critics.
    assert 0.5 * np.abs(d[0] - d[-1]).sum() > 0.5          # state distribution drifts
    assert np.linalg.norm(w_b - w_nat) > 0.3 * np.linalg.norm(w_nat)


@pytest.mark.timeout(120)
def test_unbiased_critic_converges_to_exact_natural_gradient_and_biased_does_not():
    _, _, _, _, w_nat, w_b = exact_quantities(THETA)
    _, psi_tab = policy_table(THETA)
    n_episodes = 20000
    s, a, r = sample_episodes(THETA, n_episodes, np.random.default_rng(2013))
    phi_tab = np.eye(S)                                     # tabular baseline features
    critics = {unb: SarsaCritic(S, 2, GAMMA, 1.0, DecayingSchedule(0.05, 20000.0),
                                unbiased=unb) for unb in (True, False)}
    for n in range(n_episodes):            # both critics see the very same transitions
        for cr in critics.values():
            cr.begin_episode()
        for t in range(H):
            done = t == H - 1
            args = (phi_tab[s[n, t]], psi_tab[s[n, t], a[n, t]], r[n, t],
                    phi_tab[s[n, t + 1]], psi_tab[s[n, t + 1], a[n, t + 1]], done)
            for cr in critics.values():
                cr.step(*args)
    w_unbiased, w_biased = critics[True].w, critics[False].w
    err_unbiased = np.linalg.norm(w_unbiased - w_nat) / np.linalg.norm(w_nat)
    err_biased = np.linalg.norm(w_biased - w_nat) / np.linalg.norm(w_nat)
    print(f'w_natural={w_nat} w_unbiased={w_unbiased} w_biased={w_biased} '
          f'err_unbiased={err_unbiased:.4f} err_biased={err_biased:.4f}')
    assert err_unbiased < 0.08, err_unbiased
    assert err_biased > 0.3 and err_biased > 5 * err_unbiased, (err_biased, err_unbiased)
    # The biased critic is not merely noisy: it settles near its own (wrong) fixed point.
    assert np.linalg.norm(w_biased - w_b) < 0.5 * np.linalg.norm(w_nat - w_b)


def test_a_diverging_step_is_refused_and_leaves_the_weights_finite():
    import warnings
    cr = SarsaCritic(1, 1, 0.9, 1.0, 1.0)
    cr.begin_episode()
    cr.step([1e200], [1e200], 1.0, [1e200], [1e200])       # finite but astronomically large
    before = cr.c.copy()
    with warnings.catch_warnings():
        warnings.simplefilter('error')                      # no RuntimeWarning escapes
        with pytest.raises(FloatingPointError, match='diverge'):
            cr.step([1e200], [1e200], 1.0, [1e200], [1e200])
    assert np.array_equal(cr.c, before) and np.all(np.isfinite(cr.c))
