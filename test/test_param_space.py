"""Parameter-space PNAC (pnac_ros.core.param_space) against exact objectives."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
from pnac_ros.core.param_space import (pair_estimate, pair_scale, ParameterSpacePNAC,
                                       region_sigma)
import pytest


def polytope(rng, n=3, m=8):
    """Return a random bounded polytope {A x <= b} about 0 (a box and unit-normal cuts)."""
    A = np.vstack([np.eye(n), -np.eye(n), rng.normal(size=(m, n))])
    A[2 * n:] /= np.linalg.norm(A[2 * n:], axis=1, keepdims=True)
    b = np.concatenate([np.full(2 * n, 2.0), rng.uniform(1.0, 1.5, m)])
    return A, b


def test_pair_scale_keeps_both_ends_inside_and_is_the_largest():
    rng = np.random.default_rng(0)
    A, b = polytope(rng)
    for _ in range(500):
        mu = rng.uniform(-0.9, 0.9, 3) * 0.5
        eps = rng.normal(size=3) * rng.choice([0.1, 1.0, 5.0])
        s = pair_scale(A, b, mu, eps)
        assert 0.0 < s <= 1.0
        assert np.all(A @ (mu + s * eps) <= b) and np.all(A @ (mu - s * eps) <= b)
        if s < 1.0:                 # a row is tight at one end: a larger s leaves
            slack = np.minimum(b - A @ (mu + s * eps), b - A @ (mu - s * eps))
            assert slack.min() < 1e-9
    with pytest.raises(ValueError, match='outside'):
        pair_scale(A, b, np.full(3, 5.0), np.ones(3))


def test_pair_estimate_is_the_natural_gradient_on_a_quadratic_return():
    # R(theta) = c - (theta - t*)' H (theta - t*): R(mu + d) - R(mu - d) = 2 grad J(mu)' d
    # exactly, so w = mean(eps eps') grad J whatever the scales, and E[w] = Sigma grad J.
    rng = np.random.default_rng(1)
    n = 4
    H = np.diag([1.0, 2.0, 0.5, 3.0])
    target = np.array([0.3, -0.2, 0.1, 0.4])
    ret = lambda th: 5.0 - (th - target) @ H @ (th - target)       # noqa: E731
    mu = np.zeros(n)
    grad = 2.0 * H @ (target - mu)
    sigma = np.array([0.1, 0.2, 0.05, 0.15])
    eps = sigma * rng.standard_normal((4000, n))
    s = rng.uniform(0.2, 1.0, 4000)                 # any scales: the estimate ignores them
    delta = np.array([(ret(mu + si * e) - ret(mu - si * e)) / 2 for e, si in zip(eps, s)])
    w, g = pair_estimate(eps, s, delta)
    assert np.allclose(w, (eps.T @ eps / len(eps)) @ grad, rtol=1e-9, atol=1e-12)
    se = g.std(axis=0) / math.sqrt(len(g))
    assert np.all(np.abs(w - sigma ** 2 * grad) < 4.0 * se)


def _search(learner, ret, A, b, pairs, seed):
    """Run `pairs` pairs on the return `ret`, each asked gain checked inside; return mu."""
    draws = np.random.default_rng(seed)
    for _ in range(pairs):
        plus, minus = learner.ask(draws)
        assert np.all(A @ plus <= b) and np.all(A @ minus <= b)
        learner.tell(ret(plus), ret(minus))
    return learner.theta


def test_every_asked_gain_is_inside_and_the_mean_reaches_the_projected_optimum():
    # the return's optimum t* lies outside the region: the mean must end at the best point
    # of Theta_kappa (kappa deviations inside every face), no asked gains ever outside
    rng = np.random.default_rng(2)
    A, b = polytope(rng, n=2, m=4)
    target = np.array([3.0, 3.0])
    ret = lambda th: -float((th - target) @ (th - target))            # noqa: E731
    theta0 = np.zeros(2)
    sigma = region_sigma(A, b, theta0, 0.05)
    learner = ParameterSpacePNAC(theta0, A, b, sigma, kl=0.5, pairs=2, kappa=1.0)
    mu = _search(learner, ret, A, b, 400, seed=3)
    assert np.all(A @ mu <= b)
    # the best point of a fine grid of Theta_kappa (kappa deviations from every face)
    c = np.sqrt((A ** 2) @ sigma ** 2)
    grid = np.stack(np.meshgrid(np.linspace(-2, 2, 801), np.linspace(-2, 2, 801)), -1)
    pts = grid.reshape(-1, 2)
    pts = pts[np.all(pts @ A.T <= b - learner.kappa * c, axis=1)]
    best = max(ret(p) for p in pts)
    assert ret(theta0) < best - 5.0                 # far to go: the test is not trivial
    assert ret(mu) >= best - 0.05
    assert 'projected' in learner.history['status']


def test_the_step_has_the_trust_region_length():
    rng = np.random.default_rng(4)
    A, b = polytope(rng, n=3)
    sigma = np.full(3, 0.01)
    learner = ParameterSpacePNAC(np.zeros(3), A, b, sigma, kl=0.02, pairs=3)
    before = learner.theta
    for _ in range(3):
        plus, minus = learner.ask(rng)
        learner.tell(float(plus[0]), float(minus[0]))     # R = theta_0: grad along gain 0
    step = learner.theta - before
    assert learner.history['status'] == ['inside']
    assert math.isclose(math.sqrt(step @ learner.G @ step), math.sqrt(2 * 0.02), rel_tol=1e-9)
    w = learner.last_w                  # mean of eps_i eps_i0: gain 0 leads
    assert step[0] > 0.0 and np.allclose(step / np.linalg.norm(step), w / np.linalg.norm(w))
    learner.shrink_steps(0.5)
    assert learner.step_scale == 0.5 and learner.grow_steps(4.0) == 1.0


def test_theta0_on_a_face_starts_the_search_inside_and_state_round_trips():
    A = np.vstack([np.eye(2), -np.eye(2)])
    b = np.array([1.0, 1.0, 0.0, 1.0])          # theta0 = 0 sits on the face -x0 <= 0
    learner = ParameterSpacePNAC(np.zeros(2), A, b, np.full(2, 0.1), kappa=1.0)
    assert learner.theta[0] >= 0.1 - 1e-9               # one deviation inside
    rng = np.random.default_rng(5)
    plus, minus = learner.ask(rng)
    assert pair_scale(A, b, learner.theta, plus - learner.theta) > 0.0
    learner.tell(1.0, 0.0)
    copy = ParameterSpacePNAC(np.zeros(2), A, b, np.full(2, 0.1), kappa=1.0)
    copy.load_state_dict(learner.state_dict())
    assert np.array_equal(copy.theta, learner.theta) and len(copy.batch) == 1
    with pytest.raises(ValueError, match='region'):
        learner.set_theta([2.0, 0.0])
    learner.set_theta([0.0, 0.5])               # a restart onto the face: moved inside
    assert learner.theta[0] >= 0.1 - 1e-9 and learner.batch == []
    plus, minus = learner.ask(rng)
    assert pair_scale(A, b, learner.theta, plus - learner.theta) > 0.0


def test_an_empty_margin_band_halves_kappa_and_bad_input_is_refused():
    A = np.vstack([np.eye(1), -np.eye(1)])
    b = np.array([0.1, 0.1])                    # width 0.2 against sigma 0.5
    learner = ParameterSpacePNAC(np.zeros(1), A, b, np.full(1, 0.5), kappa=1.0)
    assert learner.kappa < 0.2
    with pytest.raises(ValueError, match='sigma'):
        ParameterSpacePNAC(np.zeros(1), A, b, np.zeros(1))
    with pytest.raises(ValueError, match='outside'):
        ParameterSpacePNAC(np.ones(1), A, b, np.full(1, 0.01))
    with pytest.raises(RuntimeError, match='ask'):
        learner.tell(0.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6),
       thin=st.sampled_from([0.0, 1e-9, 1e-4]), on_face=st.booleans())
def test_no_sampled_gain_ever_leaves_a_random_polytope(seed, n, thin, on_face):
    # random polytopes, a slab as thin as 1e-9 (thin > 0), and means on a face (on_face)
    from polytopes import random_problem
    A, b, _, _, c = random_problem(seed, n)
    rng = np.random.default_rng(seed)
    if thin:
        a = rng.normal(size=n)
        A = np.vstack([A, a, -a])
        b = np.concatenate([b, (A[-2:] @ c) + [thin, 0.0]])   # c on the slab's face
    mu = c.copy()
    if on_face:         # walk from c to the boundary along a random direction
        d = rng.normal(size=n)
        reach = A @ d
        mu = c + min(((b - A @ c)[reach > 0] / reach[reach > 0]), default=0.0) * d
        mu = mu if np.all(A @ mu <= b) else c
    for _ in range(20):
        eps = rng.normal(size=n) * rng.choice([1e-3, 1.0, 100.0])
        s = pair_scale(A, b, mu, eps)
        assert 0.0 <= s <= 1.0
        assert np.all(A @ (mu + s * eps) <= b) and np.all(A @ (mu - s * eps) <= b)
    try:                # the product's sigma: a tenth of the region's chord per gain
        sigma = region_sigma(A, b, mu, 0.1)
    except ValueError:
        return          # no width along a gain at mu (pinned by two faces): refused
    learner = ParameterSpacePNAC(mu, A, b, sigma, kl=0.5, pairs=2)
    for _ in range(10):
        plus, minus = learner.ask(rng)
        assert np.all(A @ plus <= b) and np.all(A @ minus <= b)
        learner.tell(float(rng.normal()), float(rng.normal()))
        assert np.all(A @ learner.theta <= b)


@pytest.mark.parametrize('face_shrink', [1.0, 0.7])
def test_near_a_face_the_search_narrows_along_the_pressing_gain_only(face_shrink):
    # 0 <= theta <= 2, the optimum at (3, 1): gain 0 presses on its upper face
    A, b = np.vstack([np.eye(2), -np.eye(2)]), np.array([2.0, 2.0, 0.0, 0.0])
    ret = lambda th: -float((th[0] - 3.0) ** 2 + (th[1] - 1.0) ** 2)     # noqa: E731
    sigma0 = np.array([0.2, 0.2])
    learner = ParameterSpacePNAC([0.5, 0.5], A, b, sigma0, kl=0.5, pairs=2,
                                 face_shrink=face_shrink, sigma_floor=0.1)
    mu = _search(learner, ret, A, b, 300, seed=4)
    if face_shrink == 1.0:          # held kappa sigma_0 = 0.2 from the face
        assert learner.sigma.tolist() == sigma0.tolist()
        assert 2.0 - 0.2 - 1e-6 <= mu[0] <= 2.0 - 0.2 + 1e-6
    else:                           # narrowed to its floor: 0.02 from the face
        assert np.allclose(learner.sigma, [0.02, 0.2], rtol=1e-12)  # gain 1: on no face
        assert 2.0 - 0.02 - 1e-6 <= mu[0] <= 2.0 - 0.02 + 1e-6
    assert abs(mu[1] - 1.0) < 0.05
    state = learner.state_dict()            # a resumed learner has the narrowed search
    again = ParameterSpacePNAC([0.5, 0.5], A, b, sigma0, face_shrink=face_shrink)
    again.load_state_dict(state)
    assert again.sigma.tolist() == learner.sigma.tolist() and np.array_equal(again.theta, mu)
    with pytest.raises(ValueError, match='face_shrink'):
        ParameterSpacePNAC([0.5, 0.5], A, b, sigma0, face_shrink=0.0)
