"""Tests for the Gaussian linear policy (score, Fisher, sampling) and the step schedules."""

import numpy as np
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import as_schedule, ConstantSchedule, DecayingSchedule
import pytest


def _setup(seed=0, n_actions=3, n_features=4, vector_sigma=True):
    rng = np.random.default_rng(seed)
    sigma = rng.uniform(0.3, 1.5, n_actions) if vector_sigma else 0.7
    pol = GaussianLinearPolicy(n_actions, n_features, sigma)
    theta = rng.normal(size=n_actions * n_features)
    return pol, theta, rng


def test_mean_uses_row_major_gain_layout():
    pol = GaussianLinearPolicy(2, 3, 1.0)
    theta = np.arange(6.0)        # K = [[0, 1, 2], [3, 4, 5]]
    e = np.array([1.0, -1.0, 2.0])
    np.testing.assert_array_equal(pol.mean(theta, e), [0 - 1 + 4, 3 - 4 + 10])
    np.testing.assert_array_equal(pol.gains(theta), [[0, 1, 2], [3, 4, 5]])


@pytest.mark.parametrize('vector_sigma', [True, False])
def test_log_prob_matches_scipy_density(vector_sigma):
    from scipy.stats import multivariate_normal
    pol, theta, rng = _setup(1, vector_sigma=vector_sigma)
    e = rng.normal(size=4)
    a = rng.normal(size=3)
    ref = multivariate_normal(pol.mean(theta, e), np.diag(pol.sigma ** 2)).logpdf(a)
    assert pol.log_prob(theta, e, a) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize('seed', range(5))
def test_score_equals_finite_difference_of_log_prob(seed):
    pol, theta, rng = _setup(seed)
    e = rng.normal(size=4)
    a = pol.sample(theta, e, rng)
    psi = pol.score(theta, e, a)
    h = 1e-6
    fd = np.array([(pol.log_prob(theta + h * d, e, a) - pol.log_prob(theta - h * d, e, a))
                   / (2 * h) for d in np.eye(theta.size)])
    np.testing.assert_allclose(psi, fd, rtol=1e-6, atol=1e-7)


def test_expected_score_is_zero_and_fisher_matches_monte_carlo():
    pol, theta, rng = _setup(3)
    n_samples = 200_000
    M = np.array([[1.0, 0.3, 0, 0], [0, 1.0, 0.5, 0], [0, 0, 0.5, 0.2], [0, 0, 0, 2.0]])
    E = rng.normal(size=(n_samples, 4)) @ M         # E[e e^T] = M^T M exactly
    K = theta.reshape(3, 4)
    A = E @ K.T + pol.sigma * rng.standard_normal((n_samples, 3))
    # Vectorised score, checked against the method on a few rows.
    Psi = (((A - E @ K.T) / pol.sigma ** 2)[:, :, None] * E[:, None, :]).reshape(n_samples, -1)
    for i in range(5):
        np.testing.assert_allclose(Psi[i], pol.score(theta, E[i], A[i]), rtol=1e-12)
    mean_psi = Psi.mean(axis=0)
    se = Psi.std(axis=0) / np.sqrt(n_samples)
    assert np.all(np.abs(mean_psi) < 5 * se)            # E[psi] = 0 within 5 s.e.
    F_mc = Psi.T @ Psi / n_samples
    F_cf = pol.fisher_closed_form(E.T @ E / n_samples)
    assert F_cf.shape == (12, 12)
    rel = np.linalg.norm(F_mc - F_cf) / np.linalg.norm(F_cf)
    assert rel < 0.02, rel
    F_exact = pol.fisher_closed_form(M.T @ M)
    rel = np.linalg.norm(F_mc - F_exact) / np.linalg.norm(F_exact)
    assert rel < 0.03, rel
    # The closed form has the block structure kron(diag(sigma^-2), E[e e^T]).
    np.testing.assert_allclose(F_cf[:4, 4:8], 0.0)
    np.testing.assert_allclose(F_cf[4:8, 4:8] * pol.sigma[1] ** 2, E.T @ E / n_samples)


def test_fisher_closed_form_exact_for_known_second_moment():
    pol = GaussianLinearPolicy(2, 2, [0.5, 2.0])
    S = np.array([[2.0, 0.5], [0.5, 1.0]])
    expect = np.block([[4.0 * S, np.zeros((2, 2))], [np.zeros((2, 2)), 0.25 * S]])
    np.testing.assert_allclose(pol.fisher_closed_form(S), expect)


def test_sampling_is_deterministic_for_a_seed_and_has_right_moments():
    pol, theta, _ = _setup(4)
    e = np.array([0.5, -1.0, 0.2, 1.0])
    a1 = [pol.sample(theta, e, np.random.default_rng(7)) for _ in range(3)]
    np.testing.assert_array_equal(a1[0], a1[1])
    rng1, rng2 = np.random.default_rng(11), np.random.default_rng(11)
    seq1 = np.array([pol.sample(theta, e, rng1) for _ in range(50)])
    seq2 = np.array([pol.sample(theta, e, rng2) for _ in range(50)])
    np.testing.assert_array_equal(seq1, seq2)
    assert not np.array_equal(seq1[0], pol.sample(theta, e, np.random.default_rng(12)))
    rng = np.random.default_rng(5)
    draws = np.array([pol.sample(theta, e, rng) for _ in range(20000)])
    np.testing.assert_allclose(draws.mean(0), pol.mean(theta, e), atol=4 * pol.sigma.max()
                               / np.sqrt(20000))
    np.testing.assert_allclose(draws.std(0), pol.sigma, rtol=0.03)


def test_bad_arguments_raise_value_errors_naming_the_argument():
    with pytest.raises(ValueError, match='sigma'):
        GaussianLinearPolicy(2, 2, 0.0)
    with pytest.raises(ValueError, match='sigma'):
        GaussianLinearPolicy(2, 2, [1.0, -1.0])
    with pytest.raises(ValueError, match='sigma'):
        GaussianLinearPolicy(2, 2, [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match='n_features'):
        GaussianLinearPolicy(2, 0, 1.0)
    pol = GaussianLinearPolicy(2, 3, 1.0)
    with pytest.raises(ValueError, match='theta'):
        pol.mean(np.zeros(5), np.zeros(3))
    with pytest.raises(ValueError, match='theta'):
        pol.mean(np.full(6, np.nan), np.zeros(3))
    with pytest.raises(ValueError, match='e must'):
        pol.score(np.zeros(6), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match='a must'):
        pol.log_prob(np.zeros(6), np.zeros(3), np.array([np.inf, 0.0]))
    with pytest.raises(ValueError, match='rng'):
        pol.sample(np.zeros(6), np.zeros(3), 42)
    with pytest.raises(ValueError, match='E_eeT'):
        pol.fisher_closed_form(np.array([[1.0, 2.0, 0], [0, 1.0, 0], [0, 0, 1.0]]))


def test_policy_state_dict_round_trip_and_mismatch(tmp_path):
    pol = GaussianLinearPolicy(2, 3, [0.5, 1.0])
    state = pol.state_dict()
    assert (state['n_actions'], state['n_features']) == (2, 3)
    np.testing.assert_array_equal(state['sigma'], [0.5, 1.0])
    state['sigma'][0] = 9.0                     # a copy: the policy's sigma stays
    np.testing.assert_array_equal(pol.sigma, [0.5, 1.0])
    # Through a file, as in a checkpoint: an equal policy takes it, silently.
    np.savez(tmp_path / 'policy.npz', **pol.state_dict())
    with np.load(tmp_path / 'policy.npz') as saved:
        GaussianLinearPolicy(2, 3, [0.5, 1.0]).load_state_dict(dict(saved))
    # Each field that differs is refused.
    for other in (GaussianLinearPolicy(2, 3, 0.5), GaussianLinearPolicy(2, 3, [1.0, 0.5]),
                  GaussianLinearPolicy(1, 3, 0.5), GaussianLinearPolicy(2, 4, [0.5, 1.0]),
                  GaussianLinearPolicy(3, 2, [0.5, 1.0, 1.0])):
        with pytest.raises(ValueError, match='does not match'):
            other.load_state_dict(pol.state_dict())


def test_schedules():
    c = ConstantSchedule(0.1)
    assert c(0) == c(10 ** 6) == 0.1
    d = DecayingSchedule(0.5, 10.0)
    assert d(0) == 0.5 and d(10) == pytest.approx(0.25) and d(30) == pytest.approx(0.125)
    assert DecayingSchedule(1.0, 1.0, power=0.5)(3) == pytest.approx(0.5)
    assert DecayingSchedule(1.0, 1.0, floor=0.1)(10 ** 6) == 0.1
    assert as_schedule(0.2)(5) == 0.2
    assert as_schedule(d.to_dict())(10) == d(10)
    assert as_schedule(c) is c
    for bad in (0.0, -1.0, float('nan'), {'kind': 'cosine'}, 'fast'):
        with pytest.raises(ValueError):
            as_schedule(bad, 'alpha')
    with pytest.raises(ValueError, match='position'):
        d(-1)
    d2 = DecayingSchedule(1.0, 1.0)
    d2.load_state_dict(d.state_dict())
    assert d2(7) == d(7) and d2.to_dict() == d.to_dict()
    with pytest.raises(ValueError):
        c.load_state_dict(d.state_dict())


def _structured(seed=0):
    """Per-joint PD on 3 joints: action i sees error i (kp_i) and rate i (kd_i) only."""
    rng = np.random.default_rng(seed)
    n = 3
    structure = [idx for i in range(n) for idx in (i * 2 * n + i, i * 2 * n + n + i)]
    sigma = rng.uniform(0.3, 1.5, n)
    return (GaussianLinearPolicy(n, 2 * n, sigma, structure=structure),
            GaussianLinearPolicy(n, 2 * n, sigma), np.array(structure), rng)


def test_structured_policy_is_the_full_policy_with_the_other_gains_zero():
    pol, full, structure, rng = _structured(4)
    theta = rng.uniform(1.0, 5.0, pol.n_params)
    theta_full = np.zeros(full.n_params)
    theta_full[structure] = theta
    assert pol.n_params == 6 and full.n_params == 18
    K = pol.gains(theta)
    assert np.count_nonzero(K) == 6 and K[1, 1] == theta[2] and K[1, 4] == theta[3]
    E = rng.normal(size=(50, 6))
    A = np.array([full.sample(theta_full, e, rng) for e in E])
    for e, a in zip(E[:5], A[:5]):
        np.testing.assert_array_equal(pol.mean(theta, e), full.mean(theta_full, e))
        assert pol.log_prob(theta, e, a) == pytest.approx(full.log_prob(theta_full, e, a))
        np.testing.assert_allclose(pol.score(theta, e, a),
                                   full.score(theta_full, e, a)[structure], rtol=1e-12)
    np.testing.assert_allclose(pol.scores(theta, E, A),
                               np.array([pol.score(theta, e, a) for e, a in zip(E, A)]),
                               rtol=1e-12, atol=1e-15)
    S = E.T @ E / len(E)
    np.testing.assert_allclose(pol.fisher_closed_form(S),
                               full.fisher_closed_form(S)[np.ix_(structure, structure)])
    # The closed form is E[psi psi^T] of the structured scores (exact in expectation):
    h = 1e-6
    fd = np.array([(pol.log_prob(theta + h * d, E[0], A[0])
                    - pol.log_prob(theta - h * d, E[0], A[0])) / (2 * h) for d in np.eye(6)])
    np.testing.assert_allclose(pol.score(theta, E[0], A[0]), fd, rtol=1e-6, atol=1e-7)


def test_structured_policy_checks_its_structure_and_state():
    for bad in ([], [0, 0], [-1], [18], [0.5], [[0, 1]]):
        with pytest.raises(ValueError, match='structure'):
            GaussianLinearPolicy(3, 6, 1.0, structure=bad)
    pol, full, structure, _ = _structured()
    twin = GaussianLinearPolicy(3, 6, pol.sigma.copy(), structure=list(structure))
    twin.load_state_dict(pol.state_dict())          # an equal policy, built apart: taken
    moved = GaussianLinearPolicy(3, 6, pol.sigma.copy(), structure=list(structure[::-1]))
    with pytest.raises(ValueError, match='structure'):     # the same gains, another order
        moved.load_state_dict(pol.state_dict())
    other = GaussianLinearPolicy(3, 6, pol.sigma * 1.5, structure=list(structure))
    with pytest.raises(ValueError, match='sigma'):
        other.load_state_dict(pol.state_dict())
    with pytest.raises(ValueError, match='structure'):
        pol.load_state_dict(full.state_dict())
    with pytest.raises(ValueError, match='structure'):
        full.load_state_dict(pol.state_dict())


@pytest.mark.parametrize('structure', [None, [0, 3, 5]])
def test_sampler_draws_exactly_what_sample_draws(structure):
    policy = GaussianLinearPolicy(2, 3, [0.3, 0.7], structure=structure)
    theta = np.arange(policy.n_params, dtype=float) / 7.0 - 0.4
    E = np.random.default_rng(1).normal(size=(50, 3))
    one, two = np.random.default_rng(9), np.random.default_rng(9)
    draw = policy.sampler(theta, two)
    assert all(np.array_equal(policy.sample(theta, e, one), draw(e)) for e in E)
    with pytest.raises(ValueError, match='e must have shape'):
        draw(np.zeros(2))
    with pytest.raises(ValueError, match='theta must be finite'):
        policy.sampler(np.full(policy.n_params, np.nan), two)
