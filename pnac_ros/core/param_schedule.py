"""
The episodes of a parameter-space run on a plant that is asked one episode at a time.

For a tuner that sets a running controller's gains (pnac_ros.nodes.param_tuner): it asks
``ask()`` for the gains of the next plant episode, runs them, and ``tell()``s their
return. The plan is pnac_ros.core.deployment.deployment_plan over the budget of plant
episodes, as in-process (pnac_ros.experiment.param_trial): a training slot is one episode
of a symmetric pair of the search (ParameterSpacePNAC.ask: mu + s eps, then mu - s eps;
both inside the region), a test slot is ``pairs`` interleaved pairs (candidate, deployed,
candidate, ...) of the learner's mean against the deployed gains, decided by
CertifiedDeployment.settle (the deployed gains change only on a lower confidence bound). A
test whose candidate equals the deployed gains is skipped and costs no episode; a verdict
that moves the mean drops a half-run pair. An episode that could not be run (the gains
were not confirmed on the plant) is not told: ``ask()`` returns the same gains again.
``abort()`` drops the pair and the test under way (the learner was moved by hand), and
``state_dict()`` holds everything else a resumed run needs (the deployed gains and the
test count are the rule's own state_dict): it goes on with the very gains asked last.
"""

from typing import Any

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.deployment import CertifiedDeployment, deployment_plan
from pnac_ros.core.param_space import ParameterSpacePNAC

__all__ = ['ParamSchedule']


class ParamSchedule:
    """Training pairs and deployment tests of one run (module docstring)."""

    def __init__(self, learner: ParameterSpacePNAC, theta0: ArrayLike, budget: int,
                 rng: np.random.Generator, pairs: int = 8, every: int = 0,
                 delta: float = 0.05, margin: float = 0.0, shrink: float = 0.5) -> None:
        self.learner, self.rng, self.pairs, self.shrink = learner, rng, int(pairs), shrink
        self.plan = deployment_plan(int(budget), self.pairs, int(every))
        self.rule = CertifiedDeployment(theta0, delta, margin,
                                        planned_tests=self.plan.count('test'))
        self.slot, self.episodes, self.trained = 0, 0, 0     # told: all, training
        self._pair: tuple[FloatArray, float | None] | None = None   # (other end, 1st return)
        self._asked: tuple[FloatArray, str] | None = None   # (theta, kind) asked last
        self._test: dict[str, Any] | None = None   # candidate, rc, rd of the test under way
        self.certificates: list[dict[str, Any]] = []
        self.statuses: list[str] = []

    @property
    def deployed(self) -> FloatArray:
        """Return the deployed gains (a copy)."""
        return self.rule.deployed

    def ask(self) -> tuple[FloatArray, str] | None:
        """Return (theta, kind: train or test) of the next episode, or None when done."""
        if self._asked is not None:
            return self._asked
        while self.slot < len(self.plan):
            if self.plan[self.slot] == 'train':
                if self._pair is None:
                    theta, other = self.learner.ask(self.rng)
                    self._pair = (other, None)
                else:
                    theta = self._pair[0]
                self._asked = (np.array(theta), 'train')
                return self._asked
            if self._test is None:
                candidate = self.learner.theta
                if np.array_equal(candidate, self.rule.deployed):
                    self.slot += 1              # nothing to test: the mean has not moved
                    continue
                self._test = {'candidate': candidate, 'rc': [], 'rd': []}
            t = self._test
            assert t is not None
            first = len(t['rc']) == len(t['rd'])
            self._asked = (t['candidate'] if first else self.rule.deployed, 'test')
            return self._asked
        return None

    def test_position(self) -> tuple[int, int, bool] | None:
        """Return (test, pair, is the candidate) of the test episode asked, else None."""
        t = self._test
        if t is None or self._asked is None or self._asked[1] != 'test':
            return None
        return self.rule.tests, len(t['rd']), len(t['rc']) == len(t['rd'])

    def abort(self) -> None:
        """Drop the half-run pair and the test under way (its slot is spent)."""
        if self._test is not None:
            self.slot += 1
        self._pair = self._asked = self._test = None

    def state_dict(self) -> dict[str, Any]:
        """Return the schedule's state, JSON-ready (the rule's is its own state_dict)."""
        def arrays(x: Any) -> Any:
            return x.tolist() if isinstance(x, np.ndarray) else x
        pair = None if self._pair is None else [self._pair[0].tolist(), self._pair[1]]
        asked = None if self._asked is None else [self._asked[0].tolist(), self._asked[1]]
        test = None if self._test is None else {k: arrays(v) for k, v in self._test.items()}
        return {'slot': self.slot, 'episodes': self.episodes, 'trained': self.trained,
                'pair': pair, 'asked': asked,
                'test': test, 'learner': self.learner.state_dict(),
                'rng': self.rng.bit_generator.state, 'statuses': list(self.statuses),
                'certificates': self.certificates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore state_dict()'s output."""
        if state['slot'] > len(self.plan):
            raise ValueError(f'slot {state["slot"]} beyond the plan of {len(self.plan)} slots')
        self.learner.load_state_dict(state['learner'])
        self.rng.bit_generator.state = state['rng']
        self.slot, self.episodes = int(state['slot']), int(state['episodes'])
        self.trained = int(state.get('trained', 0))
        pair, asked, test = state['pair'], state['asked'], state['test']
        self._pair = None if pair is None else (np.array(pair[0], dtype=float), pair[1])
        self._asked = None if asked is None else (np.array(asked[0], dtype=float),
                                                  str(asked[1]))
        self._test = None if test is None else dict(
            test, candidate=np.array(test['candidate'], dtype=float))
        self.statuses, self.certificates = list(state['statuses']), list(state['certificates'])

    def tell(self, ret: float) -> dict[str, Any] | None:
        """Take the return of the episode asked last; return a certificate after a test."""
        if self._asked is None:
            raise RuntimeError('tell() without an episode from ask()')
        _, kind = self._asked
        self._asked = None
        self.episodes += 1
        if kind == 'train':
            self.trained += 1
            assert self._pair is not None
            if self._pair[1] is None:
                self._pair = (self._pair[0], float(ret))
            else:
                status = self.learner.tell(self._pair[1], float(ret))
                if status is not None:
                    self.statuses.append(status)
                self._pair = None
            self.slot += 1
            return None
        t = self._test
        assert t is not None
        (t['rc'] if len(t['rc']) == len(t['rd']) else t['rd']).append(float(ret))
        if len(t['rd']) < self.pairs:
            return None
        mean = self.learner.theta
        cert, restarted = self.rule.settle(self.learner, t['candidate'], t['rc'], t['rd'],
                                           self.shrink)
        if not np.array_equal(self.learner.theta, mean):
            self._pair = None               # the verdict moved the mean: a fresh pair
        record = dict(cert.as_dict(), at_episode=self.episodes, candidate_returns=t['rc'],
                      deployed_returns=t['rd'], restarted=restarted)
        self.certificates.append(record)
        self._test = None
        self.slot += 1
        return record
