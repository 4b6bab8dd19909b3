"""Tests for the certified deployment: the paired t bound, its coverage and its spending."""

import math

import numpy as np
from pnac_ros.core.deployment import CertifiedDeployment, deployment_plan, paired_bounds
import pytest
from scipy import stats


def plant_returns(theta, seeds, noise_scale=1.0, skew=False):
    """
    Return the returns of gains theta on the episodes `seeds` of a plant of known returns.

    J(theta) = -|theta - 1|^2 exactly; each episode adds a disturbance common to every
    gains on the same episodes and a gains-specific part (common random numbers cut the
    first, not the second): Normal, or a centred exponential (skewed) when ``skew``.
    """
    theta = np.asarray(theta, dtype=float)
    seeds = np.asarray(list(seeds), dtype=np.int64)
    key = [int(round(1000 * x)) + 10**6 for x in theta]
    common = np.random.default_rng([int(seeds[0]), int(seeds.size)]).normal(0.0, 5.0, seeds.size)
    rng = np.random.default_rng([int(seeds[0]), int(seeds.size)] + key)
    own = (rng.exponential(noise_scale, seeds.size) - noise_scale) if skew else \
        rng.normal(0.0, noise_scale, seeds.size)
    return -float(np.sum((theta - 1.0) ** 2)) + common + own


def test_paired_bounds_match_the_t_interval():
    rng = np.random.default_rng(0)
    d = rng.normal(0.3, 1.0, size=12)
    mean, s, lcb, ucb = paired_bounds(d, 0.05)
    half = stats.t.ppf(0.95, 11) * d.std(ddof=1) / math.sqrt(12)
    assert mean == pytest.approx(d.mean())
    assert s == pytest.approx(d.std(ddof=1))
    assert lcb == pytest.approx(d.mean() - half)
    assert ucb == pytest.approx(d.mean() + half)
    # One pair: no evidence. Constant differences: the mean itself.
    assert paired_bounds([1.0], 0.05)[2] == -math.inf
    assert paired_bounds([0.5, 0.5, 0.5], 0.05)[2] == pytest.approx(0.5)
    with pytest.raises(ValueError, match='finite'):
        paired_bounds([1.0, math.nan], 0.05)
    with pytest.raises(ValueError, match='delta'):
        paired_bounds([1.0, 2.0], 1.0)


@pytest.mark.parametrize('skew', [False, True])
def test_wrong_deployments_at_most_delta(skew):
    """A candidate exactly as good as the incumbent is deployed in at most ~delta of tests."""
    delta, reps, n = 0.05, 4000, 8
    theta_d = np.array([0.0, 2.0])          # J = -2
    theta_c = np.array([2.0, 0.0])          # J = -2 too: no improvement
    wrong = 0
    for r in range(reps):
        seeds = range(r * n, (r + 1) * n)
        dep = CertifiedDeployment(theta_d, delta=delta, planned_tests=1)
        cert = dep.decide(theta_c, plant_returns(theta_c, seeds, skew=skew),
                          plant_returns(theta_d, seeds, skew=skew))
        assert cert.delta == delta and cert.episodes == n
        wrong += cert.deployed
    # binomial(reps, delta): mean 200, sd 13.8; allow 3 sd above delta
    assert wrong / reps <= delta + 3 * math.sqrt(delta * (1 - delta) / reps)
    assert wrong > 0                        # the test is not vacuously conservative


def test_a_true_improvement_is_deployed_and_kept():
    theta_d = np.array([0.0, 0.0])          # J = -2
    theta_c = np.array([1.0, 1.0])          # J = 0
    dep = CertifiedDeployment(theta_d, delta=0.05)
    cert = dep.decide(theta_c, plant_returns(theta_c, range(8)),
                      plant_returns(theta_d, range(8)))
    assert cert.deployed and not cert.worse and cert.lower_bound > 0.0
    np.testing.assert_array_equal(dep.deployed, theta_c)
    # A worse candidate afterwards: refused, flagged worse, the deployed gains stay.
    worse = np.array([3.0, 3.0])
    cert = dep.decide(worse, plant_returns(worse, range(8, 16)),
                      plant_returns(theta_c, range(8, 16)))
    assert not cert.deployed and cert.worse and cert.upper_bound < 0.0
    np.testing.assert_array_equal(dep.deployed, theta_c)
    assert [c.test for c in dep.certificates] == [0, 1]


@pytest.mark.parametrize('planned', [0, 5])
def test_run_level_error_at_most_delta(planned):
    """Over a run of many tests of equal candidates, P(any deployment) <= delta."""
    delta, reps, n, tests = 0.1, 1500, 6, 5
    theta = np.array([0.0, 2.0])
    other = np.array([2.0, 0.0])
    runs_with_wrong = 0
    seed = 0
    for _ in range(reps):
        dep = CertifiedDeployment(theta, delta=delta, planned_tests=planned)
        spent = 0.0
        for _ in range(tests):
            seeds = range(seed, seed + n)
            seed += n
            cand = other if np.array_equal(dep.deployed, theta) else theta
            spent += dep.next_delta()
            dep.decide(cand, plant_returns(cand, seeds), plant_returns(dep.deployed, seeds))
        assert spent <= delta + 1e-12
        runs_with_wrong += any(c.deployed for c in dep.certificates)
    assert runs_with_wrong / reps <= delta + 3 * math.sqrt(delta * (1 - delta) / reps)


def test_spending_and_state_round_trip():
    dep = CertifiedDeployment([1.0, 2.0], delta=0.08)
    assert [dep.next_delta()] == [0.04]
    dep.decide([1.5, 2.0], [1.0, 2.0, 3.0], [0.0, 1.0, 2.5])
    assert dep.next_delta() == pytest.approx(0.02)
    state = dep.state_dict()
    again = CertifiedDeployment([1.0, 2.0], delta=0.08)
    again.load_state_dict(state)
    np.testing.assert_array_equal(again.deployed, dep.deployed)
    assert again.tests == 1 and again.next_delta() == pytest.approx(0.02)
    bonferroni = CertifiedDeployment([1.0], delta=0.05, planned_tests=4)
    assert bonferroni.next_delta() == pytest.approx(0.0125)
    with pytest.raises(ValueError, match='shape'):
        dep.decide([1.0], [1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match='length'):
        dep.decide([1.0, 2.0], [1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match='delta'):
        CertifiedDeployment([1.0], delta=0.0)


@pytest.mark.parametrize('budget,pairs,every', [
    (200, 8, 40), (100, 8, 40), (17, 8, 40), (60, 4, 0), (33, 1, 1), (300, 10, 50)])
def test_plan_spends_the_budget_and_ends_with_a_test(budget, pairs, every):
    plan = deployment_plan(budget, pairs, every)
    tests = [i for i, slot in enumerate(plan) if slot == 'test']
    assert plan.count('train') + 2 * pairs * len(tests) == budget
    assert plan[-1] == 'test' and plan[0] == 'train'
    trained = [plan[:i].count('train') for i in tests]
    assert all(b - a >= 1 for a, b in zip(trained, trained[1:]))    # training between tests
    if every:
        assert all(t == every * (j + 1) for j, t in enumerate(trained[:-1]))
    else:
        assert len(tests) == 1


def test_plan_without_room_for_a_test_trains_only():
    assert deployment_plan(16, 8, 40) == ['train'] * 16
    assert deployment_plan(30, 0, 10) == ['train'] * 30


class _Learner:
    """A learner that records what a verdict asks of it."""

    def __init__(self):
        self.calls = []

    def grow_steps(self, factor, ceiling=1.0):
        self.calls.append(('grow', factor))
        return 1.0

    def shrink_steps(self, factor):
        self.calls.append(('shrink', factor))
        return factor

    def set_theta(self, theta):
        self.calls.append(('set_theta', list(theta)))


def test_settle_adjusts_the_learner_by_the_verdict():
    dep = CertifiedDeployment([0.0], delta=0.05)
    learner = _Learner()
    cert, restarted = dep.settle(learner, [1.0], [2.0, 2.1, 2.2], [1.0, 1.0, 1.1], 0.5)
    assert cert.deployed and not restarted and learner.calls == [('grow', 2.0)]
    learner.calls.clear()                   # worse with confidence: refused and restarted
    cert, restarted = dep.settle(learner, [3.0], [0.0, 0.1, 0.0], [2.0, 2.1, 2.2], 0.5)
    assert not cert.deployed and cert.worse and restarted
    assert learner.calls == [('shrink', 0.5), ('set_theta', [1.0])]
    learner.calls.clear()                   # no evidence either way: refused, not restarted
    cert, restarted = dep.settle(learner, [2.0], [1.0, 3.0], [2.0, 2.0], 0.5)
    assert not cert.deployed and not cert.worse and not restarted
    assert learner.calls == [('shrink', 0.5)]
