"""
Certified deployment: gains replace the deployed ones only on a lower confidence bound.

The learner keeps the *deployed* gains theta_D (the incumbent; at first the initial gains)
apart from the gains it explores with. A candidate theta_C is tested on n paired episodes
(episode i of each on the same reset seed and, in simulation, the same noise draws;
interleaved on a robot) with differences d_i = R_C,i - R_D,i, and deployed only if the
one-sided Student t lower confidence bound at level 1 - delta_j clears the margin
(High Confidence Policy Improvement, Thomas, Theocharous & Ghavamzadeh, ICML 2015):

    LCB = mean(d) - t_{1 - delta_j, n - 1} s / sqrt(n) > margin,  s^2 = sum (d_i - mean)^2 / (n-1)

For normally distributed d with true mean <= margin the test deploys with probability at
most delta_j; for other distributions approximately (the coverage is checked on plants of
known returns in test/test_deployment.py). Over a run, test j (0, 1, ...) spends
delta_j = delta / planned (Bonferroni over a planned number of tests) or, with no plan,
delta_j = delta / 2^(j + 1); both sum to at most delta, so the probability that *any*
deployment of the run is wrong, and hence that the finally deployed gains are worse than the
initial ones by more than the margin, is at most delta (the union bound; it holds whatever
the candidates are, since each test uses fresh episodes).
"""

from dataclasses import asdict, dataclass
import math
from typing import Any, Protocol

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from scipy import stats

__all__ = ['Certificate', 'CertifiedDeployment', 'deployment_plan', 'Learner', 'paired_bounds',
           'TEST_NAME']

TEST_NAME = 'paired one-sided Student t'


def paired_bounds(differences: ArrayLike, delta: float) -> tuple[float, float, float, float]:
    """
    Return (mean, s, LCB, UCB) of paired differences d at one-sided level 1 - delta.

    LCB = mean - t_{1-delta, n-1} s / sqrt(n) and UCB = mean + the same (each one-sided).
    n = 1 gives infinite bounds (no evidence either way); s = 0 gives LCB = UCB = mean.
    """
    d = np.asarray(differences, dtype=float).ravel()
    if d.size == 0 or not np.all(np.isfinite(d)):
        raise ValueError(f'paired differences must be finite and not empty, got {d!r}')
    if not 0.0 < delta < 1.0:
        raise ValueError(f'delta must be in (0, 1), got {delta!r}')
    mean = float(d.mean())
    if d.size == 1:
        return mean, math.nan, -math.inf, math.inf
    s = float(d.std(ddof=1))
    half = float(stats.t.ppf(1.0 - delta, d.size - 1)) * s / math.sqrt(d.size)
    return mean, s, mean - half, mean + half


@dataclass(frozen=True)
class Certificate:
    """
    One deployment test: its episodes, mean difference, bounds, level and verdict.

    ``episodes`` counts the pairs (2 x episodes plant episodes); ``delta`` is the level this
    test spent (delta_j); ``deployed`` is LCB > margin; ``worse`` is UCB < 0 (the candidate
    is worse than the deployed gains with confidence 1 - delta_j).
    """

    test: int
    episodes: int
    mean_difference: float
    std: float
    lower_bound: float
    upper_bound: float
    delta: float
    margin: float
    deployed: bool
    worse: bool
    candidate: list[float]
    incumbent: list[float]
    method: str = TEST_NAME

    def as_dict(self) -> dict[str, Any]:
        """Return the certificate as a JSON-ready dict."""
        return asdict(self)


class Learner(Protocol):
    """What a test's verdict adjusts: the learner's step scale and its gains (NACAgent)."""

    def grow_steps(self, factor: float, ceiling: float = 1.0) -> float:
        """Multiply the step scale by factor >= 1, up to ceiling."""

    def shrink_steps(self, factor: float) -> float:
        """Multiply the step scale by factor in (0, 1]."""

    def set_theta(self, theta: ArrayLike) -> None:
        """Move the learner to theta at once."""


class CertifiedDeployment:
    """
    The deployed gains theta_D and the record of every test (module docstring).

    ``planned_tests`` > 0 spends delta / planned_tests per test (Bonferroni); 0 spends
    delta / 2^(j + 1) on test j.
    """

    def __init__(self, theta0: ArrayLike, delta: float = 0.05, margin: float = 0.0,
                 planned_tests: int = 0) -> None:
        theta0 = np.array(theta0, dtype=float)
        if theta0.ndim != 1 or not np.all(np.isfinite(theta0)):
            raise ValueError('theta0 must be a finite vector')
        if not 0.0 < delta < 1.0:
            raise ValueError(f'delta must be in (0, 1), got {delta!r}')
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f'margin must be finite and >= 0, got {margin!r}')
        if isinstance(planned_tests, bool) or int(planned_tests) != planned_tests \
                or planned_tests < 0:
            raise ValueError(f'planned_tests must be an integer >= 0, got {planned_tests!r}')
        self._deployed = theta0
        self.initial = theta0.copy()
        self.delta, self.margin, self.planned_tests = float(delta), float(margin), \
            int(planned_tests)
        self.tests = 0
        self.certificates: list[Certificate] = []

    @property
    def deployed(self) -> FloatArray:
        """Return the deployed gains theta_D (a copy)."""
        return self._deployed.copy()

    def next_delta(self) -> float:
        """Return delta_j, the level the next test spends."""
        if self.planned_tests > 0:
            return self.delta / max(self.planned_tests, self.tests + 1)
        return self.delta / 2.0 ** (self.tests + 1)

    def decide(self, candidate: ArrayLike, candidate_returns: ArrayLike,
               incumbent_returns: ArrayLike) -> Certificate:
        """Test a candidate on paired returns; deploy it when LCB > margin."""
        candidate = np.array(candidate, dtype=float)
        if candidate.shape != self._deployed.shape or not np.all(np.isfinite(candidate)):
            raise ValueError(f'candidate must be a finite vector of shape '
                             f'{self._deployed.shape}')
        rc = np.asarray(candidate_returns, dtype=float).ravel()
        ri = np.asarray(incumbent_returns, dtype=float).ravel()
        if rc.shape != ri.shape:
            raise ValueError(f'paired returns differ in length: {rc.size} and {ri.size}')
        delta = self.next_delta()
        mean, s, lcb, ucb = paired_bounds(rc - ri, delta)
        deployed = bool(lcb > self.margin)
        cert = Certificate(self.tests, int(rc.size), mean, s, lcb, ucb, delta, self.margin,
                           deployed, bool(ucb < 0.0), candidate.tolist(),
                           self._deployed.tolist())
        self.tests += 1
        self.certificates.append(cert)
        if deployed:
            self._deployed = candidate
        return cert

    def settle(self, learner: Learner, candidate: ArrayLike, candidate_returns: ArrayLike,
               incumbent_returns: ArrayLike, shrink: float) -> tuple[Certificate, bool]:
        """
        Decide a test and adjust the learner; return (certificate, restarted).

        Deployed: the learner's steps grow by 1 / shrink (up to full length); refused: they
        shrink by ``shrink``, and when the candidate is worse with confidence (UCB < 0) the
        learner restarts from the deployed gains (``restarted``).
        """
        cert = self.decide(candidate, candidate_returns, incumbent_returns)
        if cert.deployed:
            learner.grow_steps(1.0 / shrink)
        else:
            learner.shrink_steps(shrink)
        restarted = bool(not cert.deployed and cert.worse)
        if restarted:
            learner.set_theta(self._deployed)
        return cert, restarted

    def state_dict(self) -> State:
        """Return the deployed gains and the test count (the certificates go to the record)."""
        return {'deployed': self._deployed.copy(), 'initial': self.initial.copy(),
                'tests': self.tests}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the deployed gains and the test count."""
        deployed = np.array(state['deployed'], dtype=float)
        if deployed.shape != self._deployed.shape or not np.all(np.isfinite(deployed)):
            raise ValueError(f'deployed gains must be a finite vector of shape '
                             f'{self._deployed.shape}')
        self._deployed = deployed
        self.initial = np.array(state['initial'], dtype=float)
        self.tests = int(state['tests'])


def deployment_plan(budget: int, pairs: int, every: int) -> list[str]:
    """
    Return the plan of a run's plant episodes: 'train' per training episode, 'test' per test.

    A test costs 2 pairs plant episodes. A test follows every ``every`` training episodes
    while room remains for at least one more training episode and the last test, which
    closes the run (``every`` = 0: that one only). With ``pairs`` = 0, or a budget too small
    for one training episode and one test (``budget`` < 2 pairs + 1), every episode trains
    and no test is planned: nothing is certified, and the deployed gains stay the initial
    ones.
    """
    cost = 2 * pairs
    if pairs == 0 or budget < cost + 1:
        return ['train'] * budget
    plan: list[str] = []
    used = 0
    while every > 0 and used + every + cost < budget - cost:
        plan += ['train'] * every + ['test']
        used += every + cost
    return plan + ['train'] * (budget - cost - used) + ['test']
