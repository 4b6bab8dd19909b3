"""Tests for the Fisher estimate G (paper section 9; notes section 3)."""

from hypothesis import given, settings, strategies as st
import numpy as np
from pnac_ros.core.fisher import FisherEstimate
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import DecayingSchedule
import pytest


def assert_spd(fe):
    G = fe.G
    assert np.all(np.isfinite(G))
    assert np.array_equal(G, G.T)                    # exactly symmetric
    np.linalg.cholesky(G)                            # numerically positive definite
    lam = np.linalg.eigvalsh(G)
    floor = max(fe.min_eig, lam[-1] / fe.max_cond)
    assert lam[0] >= floor * (1 - 1e-6), (lam[0], floor)


def test_recursion_matches_paper_formula():
    rng = np.random.default_rng(0)
    fe = FisherEstimate(3, beta=2.0, mu=0.1)
    np.testing.assert_array_equal(fe.G, 2.0 * np.eye(3))
    G = 2.0 * np.eye(3)
    for _ in range(20):
        psi = rng.normal(size=3)
        fe.update(psi)
        G = 0.9 * G + 0.1 * np.outer(psi, psi)
    np.testing.assert_allclose(fe.G, G, rtol=1e-13)
    assert fe.k == 20 and fe.n_regularised == 0


def test_gamma_weighting_scales_each_step_by_gamma_to_the_t():
    rng = np.random.default_rng(1)
    fe = FisherEstimate(2, beta=1.0, mu=0.2, gamma=0.5)
    G = np.eye(2)
    for t in (0, 1, 2, 0, 1):
        psi = rng.normal(size=2)
        fe.update(psi, t=t)
        m = 0.2 * 0.5 ** t
        G = (1 - m) * G + m * np.outer(psi, psi)
    np.testing.assert_allclose(fe.G, G, rtol=1e-13)


def test_converges_to_expected_outer_product():
    rng = np.random.default_rng(2)
    pol = GaussianLinearPolicy(2, 3, [0.5, 1.0])
    theta = rng.normal(size=6)
    M = np.array([[1.0, 0.2, 0.0], [0.0, 0.7, 0.3], [0.0, 0.0, 1.5]])
    F = pol.fisher_closed_form(M.T @ M)
    # mu_k = 1/(k+2): G_k is the plain average of beta I and the first k samples.
    fe = FisherEstimate(6, beta=1.0, mu=DecayingSchedule(0.5, 2.0))
    n_samples = 40000
    E = rng.normal(size=(n_samples, 3)) @ M
    for e in E:
        fe.update(pol.score(theta, e, pol.sample(theta, e, rng)))
    rel = np.linalg.norm(fe.G - F) / np.linalg.norm(F)
    assert rel < 0.03, rel
    assert fe.n_regularised == 0


def test_discounted_weighting_converges_to_normalised_G_gamma():
    """psi_t ~ N(0, C_t) in episodes of length 3: target sum gamma^t C_t / sum gamma^t."""
    rng = np.random.default_rng(3)
    gamma = 0.5
    C = [np.diag([4.0, 0.1]), np.diag([1.0, 1.0]), np.diag([0.1, 4.0])]
    target = sum(gamma ** t * C[t] for t in range(3)) / sum(gamma ** t for t in range(3))
    unweighted = sum(C) / 3
    fe = FisherEstimate(2, mu=DecayingSchedule(0.5, 6.0), gamma=gamma)
    for _ in range(20000):
        for t in range(3):
            fe.update(np.sqrt(np.diag(C[t])) * rng.normal(size=2), t=t)
    err = np.linalg.norm(fe.G - target) / np.linalg.norm(target)
    err_unweighted = np.linalg.norm(fe.G - unweighted) / np.linalg.norm(unweighted)
    assert err < 0.05, err
    assert err_unweighted > 0.4 and err_unweighted > 5 * err, (err, err_unweighted)


def test_closed_form_mode_maps_running_average_of_eeT():
    rng = np.random.default_rng(4)
    pol = GaussianLinearPolicy(2, 2, [0.5, 2.0])
    fe = FisherEstimate(4, beta=1.5, mu=0.05, policy=pol)
    # The Gaussian linear policy's Fisher for E[e e^T] = S, written out independently:
    # theta = K row-major, psi_ij = (a_i - mu_i) e_j / sigma_i^2, so F = diag(1/sigma^2) (x) S.
    inv_var = np.diag(1.0 / np.array([0.5, 2.0]) ** 2)
    G = 1.5 * np.eye(4)
    S = np.zeros((2, 2))
    for _ in range(30):
        e = rng.normal(size=2)
        fe.update(e=e)
        G = 0.95 * G + 0.05 * np.kron(inv_var, np.outer(e, e))
        S = 0.95 * S + 0.05 * np.outer(e, e)
    np.testing.assert_allclose(fe.G, G, rtol=1e-12)
    np.testing.assert_allclose(fe.S, S, rtol=1e-12)
    c = 0.95 ** 30       # weight left on G_0: G = c beta I + F(S)
    np.testing.assert_allclose(fe.G, c * 1.5 * np.eye(4) + np.kron(inv_var, S),
                               rtol=1e-10, atol=1e-14)
    # and F(S) is the policy's own E[psi psi^T], by Monte Carlo over its actions
    k = rng.normal(size=4)
    es = rng.multivariate_normal(np.zeros(2), S, size=40000)
    scores = [pol.score(k, e_, pol.sample(k, e_, rng)) for e_ in es]
    mc = np.mean([np.outer(p_, p_) for p_ in scores], axis=0)
    np.testing.assert_allclose(mc, np.kron(inv_var, S), atol=0.05 * np.abs(
        np.kron(inv_var, S)).max())
    with pytest.raises(ValueError, match='e is required'):
        fe.update(psi=np.zeros(4))


def test_regularisation_is_applied_and_reported():
    fe = FisherEstimate(3, beta=1.0, mu=1.0, min_eig=1e-6)
    assert fe.update(np.array([1.0, 2.0, 3.0])) is True       # G would be rank one
    assert fe.last_regularised and fe.n_regularised == 1
    assert_spd(fe)
    assert np.linalg.eigvalsh(fe.G)[0] >= 1e-6
    # A stream confined to a subspace: the orthogonal eigenvalue decays to the floor.
    fe = FisherEstimate(2, beta=1.0, mu=0.5, min_eig=1e-4)
    flags = [fe.update(np.array([1.0, 0.0])) for _ in range(40)]
    assert flags[0] is False and any(flags)
    assert fe.n_regularised == sum(flags) > 0
    assert_spd(fe)
    # Relative floor: condition number stays below max_cond.
    fe = FisherEstimate(2, beta=1.0, mu=1.0, max_cond=1e6)
    fe.update(np.array([1e4, 0.0]))
    lam = np.linalg.eigvalsh(fe.G)
    assert lam[-1] / lam[0] <= 1e6 and fe.last_regularised
    # An update that would overflow is refused with G untouched.
    before = fe.G.copy()
    with pytest.raises(ValueError, match='overflow'):
        fe.update(np.array([1e200, 1.0]))
    np.testing.assert_array_equal(fe.G, before)
    assert_spd(fe)


psi_values = st.one_of(st.just(0.0), st.floats(-10, 10),
                       st.sampled_from([1e-300, -1e-200, 1e100, -1e150, 1e160, 1e200, 1e308]),
                       st.floats(-1e30, 1e30))


@settings(max_examples=400)
@given(st.integers(1, 4).flatmap(lambda n: st.tuples(
    st.just(n),
    st.lists(st.tuples(st.lists(psi_values, min_size=n, max_size=n), st.integers(0, 50)),
             min_size=1, max_size=30),
    st.sampled_from([1.0, 0.5, 1e-3, 1e-9]),
    st.sampled_from([None, 0.9, 1.0]),
    st.sampled_from([1e-8, 1e3]))))
def test_fuzz_G_always_symmetric_positive_definite(args):
    n, stream, mu, gamma, beta = args
    fe = FisherEstimate(n, beta=beta, mu=mu, gamma=gamma)
    assert_spd(fe)
    for psi, t in stream:
        before = fe.G.copy()
        try:
            fe.update(np.array(psi), t=t)
        except ValueError:
            # Only an overflowing outer product may be refused, and then G is unchanged.
            assert np.max(np.abs(psi)) > 1e150
            np.testing.assert_array_equal(fe.G, before)
        assert_spd(fe)


def test_reset_option_and_state_dict_round_trip():
    rng = np.random.default_rng(5)
    keep = FisherEstimate(2, beta=3.0, mu=0.3)
    reset = FisherEstimate(2, beta=3.0, mu=0.3, reset_on_update=True)
    for fe in (keep, reset):
        fe.update(rng.normal(size=2))
        fe.on_policy_update()
    np.testing.assert_array_equal(reset.G, 3.0 * np.eye(2))
    assert reset.k == 0 and keep.k == 1
    assert not np.array_equal(keep.G, 3.0 * np.eye(2))
    a = FisherEstimate(3, mu=DecayingSchedule(0.5, 2.0), gamma=0.9)
    stream = rng.normal(size=(20, 3))
    for i in range(10):
        a.update(stream[i], t=i)
    b = FisherEstimate(3, mu=DecayingSchedule(0.5, 2.0), gamma=0.9)
    b.load_state_dict(a.state_dict())
    for i in range(10, 20):
        a.update(stream[i], t=i)
        b.update(stream[i], t=i)
    np.testing.assert_array_equal(a.G, b.G)
    with pytest.raises(ValueError):
        a.G[0, 0] = 5.0      # read-only view


def test_bad_arguments():
    for kwargs, word in (({'beta': 0.0}, 'beta'), ({'beta': -1.0}, 'beta'),
                         ({'gamma': 1.5}, 'gamma'), ({'mu': 0.0}, 'mu'),
                         ({'min_eig': 0.0}, 'min_eig')):
        with pytest.raises(ValueError, match=word):
            FisherEstimate(2, **kwargs)
    with pytest.raises(ValueError, match='n must'):
        FisherEstimate(0)
    fe = FisherEstimate(2, mu=2.0)
    with pytest.raises(ValueError, match='mu'):
        fe.update(np.zeros(2))
    fe = FisherEstimate(2)
    with pytest.raises(ValueError, match='psi'):
        fe.update(np.zeros(3))
    with pytest.raises(ValueError, match='psi'):
        fe.update(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match='t must'):
        fe.update(np.zeros(2), t=-1)
    with pytest.raises(ValueError, match='policy'):
        FisherEstimate(3, policy=GaussianLinearPolicy(2, 2, 1.0))
