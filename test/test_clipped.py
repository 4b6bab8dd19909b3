"""The clipped-action score (pnac_ros.core.clipped) and the policy's action limits."""

import numpy as np
from pnac_ros.config.builtin_tasks import ARM_TASK, UBOT_TASK
from pnac_ros.config.task_file import load_task_file
from pnac_ros.core.clipped import log_tail, mills
from pnac_ros.core.policy import GaussianLinearPolicy
import pytest
from scipy import integrate
from scipy.stats import norm


def test_mills_ratio_and_log_tail_match_the_normal_distribution():
    z = np.linspace(-8.0, 8.0, 33)
    np.testing.assert_allclose(mills(z), norm.pdf(z) / norm.sf(z), rtol=1e-12)
    np.testing.assert_allclose(log_tail(z), np.log(norm.sf(z)), rtol=1e-12, atol=1e-14)
    # far in the tail Q underflows; M(z) = z + 1/z - 2/z^3 + 10/z^5 + O(z^-7) (Laplace)
    big = np.array([40.0, 100.0, 1e3, 1e4])
    ratio = mills(big) / (big + 1 / big - 2 / big ** 3 + 10 / big ** 5) - 1
    assert np.all(np.abs(ratio) < [1e-10, 1e-10, 1e-10, 1e-7])    # z^2 / 2 ~ 5e7: 1e-8
    assert np.all(np.isfinite(log_tail(big)))


def _policy(low=(-1.0, 0.0), high=(1.0, 0.5)):
    return GaussianLinearPolicy(2, 3, (0.4, 0.3), low=low, high=high)


def test_draws_are_clipped_and_identical_inside_the_limits():
    rng = np.random.default_rng(3)
    theta, free, bounded = rng.normal(size=6), GaussianLinearPolicy(2, 3, (0.4, 0.3)), \
        _policy()
    E = rng.normal(size=(400, 3))
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    draw = bounded.sampler(theta, np.random.default_rng(7))
    A_free = np.array([free.sample(theta, e, r1) for e in E])
    A = np.array([bounded.sample(theta, e, r2) for e in E])
    np.testing.assert_array_equal(A, np.array([draw(e) for e in E]))
    np.testing.assert_array_equal(A, np.clip(A_free, bounded.low, bounded.high))
    at_limit = (A <= bounded.low) | (A >= bounded.high)
    assert 0.1 < at_limit.mean() < 0.9         # both kinds of entry are exercised


@pytest.mark.parametrize('seed', range(4))
def test_score_is_the_derivative_of_the_clipped_log_likelihood(seed):
    rng = np.random.default_rng(seed)
    pol, theta = _policy(), rng.normal(size=6)
    e = rng.normal(size=3)
    for a in (np.array([1.0, 0.0]), np.array([-1.0, 0.5]), np.array([0.2, 0.5]),
              np.array([0.3, 0.1])):
        h, grad = 1e-6, np.zeros(6)
        for j in range(6):
            d = np.zeros(6)
            d[j] = h
            grad[j] = (pol.log_prob(theta + d, e, a) - pol.log_prob(theta - d, e, a)) / (2 * h)
        np.testing.assert_allclose(pol.score(theta, e, a), grad, rtol=1e-6, atol=1e-7)


def test_clipped_likelihood_integrates_to_one():
    """The density inside plus the two tails' masses at the limits sum to 1."""
    pol, theta, e = GaussianLinearPolicy(1, 1, 0.5, low=-0.2, high=0.7), np.array([0.8]), \
        np.array([0.5])             # mu = 0.4
    inside, _ = integrate.quad(lambda a: np.exp(pol.log_prob(theta, e, np.array([a]))),
                               -0.2, 0.7, epsabs=1e-13)
    tails = sum(np.exp(pol.log_prob(theta, e, np.array([a]))) for a in (-0.2, 0.7))
    assert inside + tails == pytest.approx(1.0, abs=1e-10)


def test_scores_of_an_episode_equal_the_per_step_scores():
    rng = np.random.default_rng(11)
    pol = GaussianLinearPolicy(2, 3, (0.4, 0.3), structure=[0, 2, 4, 5], low=(-1.0, 0.0),
                               high=(1.0, 0.5))
    theta, E = rng.normal(size=4), rng.normal(size=(50, 3))
    A = np.array([pol.sample(theta, e, rng) for e in E])
    assert np.any(A == pol.high) and np.any(A == pol.low)
    np.testing.assert_allclose(pol.scores(theta, E, A),
                               np.array([pol.score(theta, e, a) for e, a in zip(E, A)]),
                               rtol=1e-12, atol=1e-12)


def test_clipped_score_gives_the_unbiased_gradient_the_unclipped_formula_misses():
    """
    E[r(a) psi] = d/dmu E[r(clip(mu + s z))] (Fujita and Maeda 2018, theorem 1).

    One action, mu = theta * 1 = 0.3, s = 0.5, limits [0, 1], r(a) = -(a - 0.8)^2. The exact
    gradient is a one-dimensional integral; the clipped score's Monte Carlo estimate lies
    within 4 standard errors of it, the plain Gaussian score of the clipped action does not.
    """
    pol = GaussianLinearPolicy(1, 1, 0.5, low=0.0, high=1.0)
    theta, e, s = np.array([0.3]), np.array([1.0]), 0.5

    def expected(mu):
        def f(z):
            return -(np.clip(mu + s * z, 0.0, 1.0) - 0.8) ** 2 * norm.pdf(z)
        return integrate.quad(f, -12, 12, points=[-mu / s, (1 - mu) / s], epsabs=1e-13)[0]
    h = 1e-5
    exact = (expected(0.3 + h) - expected(0.3 - h)) / (2 * h)
    rng = np.random.default_rng(0)
    A = np.array([pol.sample(theta, e, rng) for _ in range(200_000)])
    r = -(A[:, 0] - 0.8) ** 2
    E = np.ones((len(A), 1))
    capg = r * pol.scores(theta, E, A)[:, 0]
    naive = r * ((A[:, 0] - 0.3) / s ** 2)
    se = capg.std() / np.sqrt(len(A))
    assert abs(capg.mean() - exact) < 4 * se
    assert abs(naive.mean() - exact) > 20 * naive.std() / np.sqrt(len(A))


def test_limits_are_checked_and_kept_in_the_policy_state():
    with pytest.raises(ValueError, match='low < high'):
        GaussianLinearPolicy(1, 2, 1.0, low=1.0, high=1.0)
    with pytest.raises(ValueError, match='low must be'):
        GaussianLinearPolicy(2, 2, 1.0, low=(0.0, 1.0, 2.0))
    pol = _policy()
    state = pol.state_dict()
    _policy().load_state_dict(state)
    with pytest.raises(ValueError, match='action limits'):
        _policy(high=(1.0, 0.6)).load_state_dict(state)
    with pytest.raises(ValueError, match='action limits'):   # a state from before limits
        pol.load_state_dict({k: v for k, v in state.items() if k not in ('low', 'high')})
    free = GaussianLinearPolicy(2, 3, (0.4, 0.3))
    free.load_state_dict(free.state_dict())
    assert not free.bounded and 'low' not in free.state_dict()


def test_task_limits_are_the_simulators_action_spaces():
    from pnac_ros.sims import make_env
    for spec in (UBOT_TASK, ARM_TASK, load_task_file('two_joint_task.yaml').spec()):
        env = make_env(spec)
        try:
            pol = spec.make_policy(spec.sigma)
            np.testing.assert_array_equal(pol.low, env.action_space.low, err_msg=spec.name)
            np.testing.assert_array_equal(pol.high, env.action_space.high, err_msg=spec.name)
        finally:
            env.close()
