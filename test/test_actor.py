"""Tests for the actor step theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k) (paper eq. 6)."""

import numpy as np
from pnac_ros.core import actor as actor_module
from pnac_ros.core.actor import Actor
from pnac_ros.core.projection import InfeasibleRegionError, ProjectionError
from pnac_ros.core.schedules import DecayingSchedule
from polytopes import enumerate_projection
import pytest
from scipy.optimize import nnls

VARIANTS = ('nac', 'pnac', 'pnac-e')


def box(n, half_width=1.0):
    """Return the box |theta_i| <= half_width as A theta <= b."""
    return np.vstack([np.eye(n), -np.eye(n)]), np.full(2 * n, half_width)


def random_case(seed, n=4):
    rng = np.random.default_rng(seed)
    m = 2 * n + 2
    A = rng.normal(size=(m, n))
    centre = rng.normal(size=n)
    b = A @ centre + rng.uniform(0.2, 1.0, size=m)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    G = (Q * np.exp(rng.uniform(-3, 3, size=n))) @ Q.T
    G = 0.5 * (G + G.T)
    return A, b, G, centre, 3.0 * rng.normal(size=n)


def kkt_residual(x, y, G, A, b):
    """|G (x - y) + A_act^T lam| with the best lam >= 0 on the rows active at x."""
    grad = G @ (x - y)
    act = np.flatnonzero(b - A @ x <= 1e-7 * (1 + np.abs(b)))
    if act.size == 0:
        return np.linalg.norm(grad) / (1 + np.linalg.norm(grad))
    return nnls(A[act].T, -grad)[1] / (1 + np.linalg.norm(grad))


@pytest.mark.parametrize('seed', range(30))
def test_variants_differ_only_in_the_projection(seed):
    A, b, G, theta, w = random_case(seed)
    steps = {v: Actor(4, v, 0.7, A, b).step(theta, w, G) for v in VARIANTS}
    y = theta + 0.7 * w
    for v, res in steps.items():
        np.testing.assert_array_equal(res.y, y)                 # identical pre-projection
    np.testing.assert_array_equal(steps['nac'].theta, y)
    inside = bool(np.all(A @ y <= b))
    assert steps['nac'].feasible is inside
    for v, metric in (('pnac', G), ('pnac-e', np.eye(4))):
        res = steps[v]
        assert np.all(A @ res.theta <= b)                       # exactly, in floating point
        assert res.feasible is True and not res.kept
        # the optimum, found by brute force over active sets (not by the code under test)
        np.testing.assert_allclose(res.theta, enumerate_projection(y, metric, A, b),
                                   atol=1e-7)
        assert kkt_residual(res.theta, y, metric, A, b) < 1e-6
        assert res.status == ('inside' if inside else 'projected')


def test_a_step_that_stays_inside_is_taken_unchanged_by_every_variant():
    A, b, G, theta, w = random_case(0)
    w = 1e-3 * w / np.linalg.norm(w)                # tiny step from an interior point
    for v in VARIANTS:
        res = Actor(4, v, 1.0, A, b).step(theta, w, G)
        np.testing.assert_array_equal(res.theta, theta + w)
        assert res.feasible is True
        assert res.status == ('unconstrained' if v == 'nac' else 'inside')


def test_pnac_and_pnac_e_give_different_points_for_a_non_euclidean_metric():
    A, b = box(2)
    G = np.array([[1.0, 0.0], [0.0, 0.01]])          # the Figure 1 metric
    theta = np.array([0.5, 0.0])
    w = np.array([1.0, 1.0])
    r_g = Actor(2, 'pnac', 1.0, A, b).step(theta, w, G)
    r_e = Actor(2, 'pnac-e', 1.0, A, b).step(theta, w, G)
    np.testing.assert_allclose(r_e.theta, [1.0, 1.0], atol=1e-9)   # Euclidean: clip per axis
    np.testing.assert_allclose(r_g.theta, [1.0, 1.0], atol=1e-9)   # box: same for diagonal G
    G = np.array([[1.0, 0.9], [0.9, 1.0]])
    r_g = Actor(2, 'pnac', 1.0, A, b).step(theta, np.array([1.5, -0.2]), G)
    r_e = Actor(2, 'pnac-e', 1.0, A, b).step(theta, np.array([1.5, -0.2]), G)
    assert np.linalg.norm(r_g.theta - r_e.theta) > 0.1
    y = theta + np.array([1.5, -0.2])
    for res, metric in ((r_g, G), (r_e, np.eye(2))):
        assert np.all(A @ res.theta <= b)
        np.testing.assert_allclose(res.theta, enumerate_projection(y, metric, A, b), atol=1e-9)


@pytest.mark.parametrize('variant', ['pnac', 'pnac-e'])
@pytest.mark.parametrize('failure', [ProjectionError('solver said no'),
                                     InfeasibleRegionError('empty')])
def test_projection_error_keeps_theta(monkeypatch, variant, failure):
    class Failing:
        def __init__(self, A, b, solver='auto'):
            pass

        def __call__(self, y, G, certificate=False):
            raise failure

    monkeypatch.setattr(actor_module, 'Projector', Failing)
    A, b = box(3)
    theta = np.array([0.9, -0.2, 0.1])
    res = Actor(3, variant, 1.0, A, b).step(theta, np.array([1.0, 0.0, 0.0]), np.eye(3))
    np.testing.assert_array_equal(res.theta, theta)
    assert res.status == 'projection_failed' and res.kept and res.feasible is True
    assert type(failure).__name__ in res.message


def test_unverified_projection_result_is_rejected(monkeypatch):
    class Sloppy:                                       # answers like a loose solver tolerance
        def __init__(self, A, b, solver='auto'):
            pass

        def __call__(self, y, G, certificate=False):
            return np.array([1.0 + 1e-9, 0.0])

    monkeypatch.setattr(actor_module, 'Projector', Sloppy)
    A, b = box(2)
    theta = np.array([0.5, 0.0])
    res = Actor(2, 'pnac', 1.0, A, b).step(theta, np.array([2.0, 0.0]), np.eye(2))
    np.testing.assert_array_equal(res.theta, theta)
    assert res.status == 'verification_failed' and res.kept


def test_empty_region_with_the_real_projection_keeps_theta():
    A, b = np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])     # x <= -1 and x >= 1
    theta = np.array([0.0])
    res = Actor(1, 'pnac', 1.0, A, b).step(theta, np.array([1.0]), np.eye(1))
    np.testing.assert_array_equal(res.theta, theta)
    assert res.status == 'projection_failed' and res.feasible is False


def test_normalisation_options():
    theta, w = np.zeros(2), np.array([3.0, 4.0])
    G = np.diag([4.0, 1.0])
    d_l2 = Actor(2, 'nac', 0.5, normalise='l2').step(theta, w, G).theta / 0.5
    assert np.linalg.norm(d_l2) == pytest.approx(1.0)
    np.testing.assert_allclose(d_l2, w / 5.0)
    d_f = Actor(2, 'nac', 0.5, normalise='fisher').step(theta, w, G).theta / 0.5
    assert d_f @ G @ d_f == pytest.approx(1.0)
    for mode in ('none', 'l2', 'fisher'):
        res = Actor(2, 'nac', 0.5, normalise=mode).step(theta, np.zeros(2), G)
        np.testing.assert_array_equal(res.theta, theta)
    A, b = box(2, 0.1)                  # normalisation is shared by all variants
    ys = [Actor(2, v, 0.5, A, b, normalise='fisher').step(theta, w, G).y for v in VARIANTS]
    for y in ys[1:]:
        np.testing.assert_array_equal(y, ys[0])


def test_step_schedule_position_and_state():
    A, b = box(1, 10.0)
    act = Actor(1, 'pnac', DecayingSchedule(1.0, 1.0), A, b)
    alphas = [act.step(np.zeros(1), np.ones(1), np.eye(1)).alpha for _ in range(3)]
    assert alphas == [1.0, 0.5, pytest.approx(1 / 3)]
    other = Actor(1, 'pnac', DecayingSchedule(1.0, 1.0), A, b)
    other.load_state_dict(act.state_dict())
    assert other.step(np.zeros(1), np.ones(1), np.eye(1)).alpha == pytest.approx(0.25)


def test_bad_arguments():
    A, b = box(2)
    with pytest.raises(ValueError, match='variant'):
        Actor(2, 'png', 0.1, A, b)
    with pytest.raises(ValueError, match='needs the safe region'):
        Actor(2, 'pnac', 0.1)
    with pytest.raises(ValueError, match='normalise'):
        Actor(2, 'nac', 0.1, normalise='max')
    with pytest.raises(ValueError, match='A must'):
        Actor(3, 'pnac', 0.1, A, b)
    with pytest.raises(ValueError, match='alpha'):
        Actor(2, 'nac', -1.0)
    act = Actor(2, 'pnac', 0.1, A, b)
    with pytest.raises(ValueError, match='w must'):
        act.step(np.zeros(2), np.array([np.nan, 0.0]), np.eye(2))
    with pytest.raises(ValueError, match='G must'):
        act.step(np.zeros(2), np.zeros(2), np.eye(3))
    with pytest.raises(ValueError, match='theta must'):
        act.step(np.zeros(3), np.zeros(2), np.eye(2))


def test_episode_trust_region_caps_the_g_length_at_sqrt_2_epsilon_over_t():
    theta, w = np.zeros(2), np.array([3.0, 4.0])
    G = np.array([[4.0, 1.0], [1.0, 2.0]])
    for T, alpha in ((700.0, 1.0), (10.0, 1.0), (700.0, 1e-3)):
        act = Actor(2, 'nac', alpha, normalise='fisher', kl_episode=2.0)
        s = act.step(theta, w, G, T).theta
        cap = np.sqrt(2 * 2.0 / T)
        assert np.sqrt(s @ G @ s) == pytest.approx(min(alpha, cap))   # capped, or alpha
        np.testing.assert_allclose(s / np.linalg.norm(s), w / np.linalg.norm(w))
    act = Actor(2, 'nac', 1.0, normalise='fisher', kl_episode=2.0)
    act.step_scale = 0.5
    res = act.step(theta, w, G, 700.0, scale=0.4)
    assert res.scale == pytest.approx(0.2)
    assert np.sqrt(res.theta @ G @ res.theta) == pytest.approx(0.2 * np.sqrt(4.0 / 700))
    other = Actor(2, 'nac', 1.0)
    other.load_state_dict(act.state_dict())
    assert other.step_scale == 0.5 and other.k == 1
    other.load_state_dict({'k': 3})                    # an older checkpoint
    assert other.step_scale == 1.0
    with pytest.raises(ValueError, match='kl_episode'):
        Actor(2, 'nac', 1.0, kl_episode=-1.0)
    with pytest.raises(ValueError, match='steps'):
        act.step(theta, w, G, 0.0)
    with pytest.raises(ValueError, match='scale'):
        act.step(theta, w, G, 10.0, scale=1.5)
    with pytest.raises(ValueError, match='step_scale'):
        other.load_state_dict({'k': 0, 'step_scale': 0.0})
