"""
The random search of the safe region as a tuner's schedule (ParamSchedule's interface).

The baseline a tuner must beat at the same number of plant episodes (bench/peer/
random_search.py in-process): of a budget of E episodes, 2 P certify (P = max(2, E // 10)
pairs) and N = E - 2 P judge points of {theta : A theta <= b} drawn by hit-and-run
(pnac_ros.core.hit_and_run, from the initial gains when strictly inside), one episode
each; the point of the best single return is then tested against the initial gains on P
interleaved pairs (candidate, initial, ...) and deployed only if the paired one-sided
Student t lower bound clears zero (CertifiedDeployment, one planned test at level delta).
"""

from typing import Any

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.deployment import CertifiedDeployment
from pnac_ros.core.hit_and_run import hit_and_run

__all__ = ['RandomSchedule', 'split']


def split(budget: int) -> tuple[int, int]:
    """Return (judged points N, certification pairs P), N + 2 P = budget; ValueError if N < 1."""
    pairs = max(2, int(budget) // 10)
    if int(budget) - 2 * pairs < 1:
        raise ValueError(f'random search: {budget} episodes cannot hold {pairs} '
                         'certification pairs (at least 2) and one judged point')
    return int(budget) - 2 * pairs, pairs


class RandomSchedule:
    """Judged hit-and-run points, then one certified test of the best (module docstring)."""

    def __init__(self, A: ArrayLike, b: ArrayLike, theta0: ArrayLike, budget: int,
                 rng: np.random.Generator, delta: float = 0.05) -> None:
        A_, b_, theta = (np.asarray(x, dtype=float) for x in (A, b, theta0))
        self.n_points, self.pairs = split(budget)
        inside = bool(np.all(A_ @ theta < b_))
        self.points = hit_and_run(A_, b_, self.n_points, rng, start=theta if inside else None)
        self.rule = CertifiedDeployment(theta, delta, 0.0, planned_tests=1)
        self.returns: list[float] = []
        self.rc: list[float] = []
        self.rd: list[float] = []
        self.episodes = 0
        self.certificates: list[dict[str, Any]] = []
        self.statuses: list[str] = []
        self._candidate: FloatArray | None = None

    @property
    def deployed(self) -> FloatArray:
        """Return the deployed gains (a copy)."""
        return self.rule.deployed

    def ask(self) -> tuple[FloatArray, str] | None:
        """Return (theta, kind: train or test) of the next episode, or None when done."""
        if len(self.returns) < self.n_points:
            return self.points[len(self.returns)].copy(), 'train'
        if self._candidate is None:
            self._candidate = self.points[int(np.argmax(self.returns))].copy()
        if len(self.rd) >= self.pairs:
            return None
        first = len(self.rc) == len(self.rd)
        return (self._candidate.copy() if first else self.rule.deployed), 'test'

    def tell(self, ret: float) -> dict[str, Any] | None:
        """Take the return of the episode asked last; return the certificate at the end."""
        self.episodes += 1
        if len(self.returns) < self.n_points:
            self.returns.append(float(ret))
            return None
        (self.rc if len(self.rc) == len(self.rd) else self.rd).append(float(ret))
        if len(self.rd) < self.pairs:
            return None
        assert self._candidate is not None
        cert = self.rule.decide(self._candidate, self.rc, self.rd)
        record = dict(cert.as_dict(), at_episode=self.episodes, candidate_returns=self.rc,
                      deployed_returns=self.rd, restarted=False)
        self.certificates.append(record)
        return record
