"""
``npg``: the natural policy gradient with the per-step (GPOMDP) estimator.

Sources: Peters & Schaal, Neural Networks 2008, sec. 3; Kakade 2002. Over the episodes
since the last actor step:

    G_t = sum_{k>=t} gamma^(k-t) r_k              (reward-to-go; never weighted by gamma^t)
    b(s) = phi(s)^T beta, beta by least squares of G_t on phi_t (a state baseline)
    g = mean_t psi_t (G_t - b(s_t)),   F = mean_t psi_t psi_t^T (or its closed form)
    w = F^-1 g                                    (Cholesky with a relative ridge)

Each score meets only the rewards after it. With gamma = 1, g = grad J / T for episodes of
T steps and F = (trajectory Fisher) / T, so w -> F^-1 grad J, the natural gradient of the
undiscounted episode return. With gamma < 1, w -> (sum_t F_t)^-1 sum_t E[psi_t G_t] (F_t the
per-step Fisher): it cuts the variance of the score's credit (rewards long after step t
count less) but also biases the direction, towards effects within about 1 / (1 - gamma)
steps: the natural gradient of neither J nor the discounted J_gamma (which would weight
step t by gamma^t; test/test_critics_discounted.py, docs/tuning.md "The objective"). The
batch is dropped after every actor step (on-policy).
"""

from typing import Any

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.critics.base import Critic, Estimate, FisherSums, StateArrays
from pnac_ros.core.episode import Episode
from pnac_ros.core.least_squares import ridge_solve
from pnac_ros.core.policy import GaussianLinearPolicy
from scipy.signal import lfilter

__all__ = ['NaturalPolicyGradient', 'reward_to_go']


def reward_to_go(r: ArrayLike, gamma: float) -> FloatArray:
    """Return G_t = sum_{k>=t} gamma^(k-t) r_k for one episode (a reversed linear filter); (T,)."""
    r = np.asarray(r, dtype=float)
    if gamma == 1.0:
        return np.cumsum(r[::-1])[::-1]
    G_t: FloatArray = lfilter([1.0], [1.0, -gamma], r[::-1])[::-1]
    return G_t


class NaturalPolicyGradient(Critic):
    """
    Natural policy gradient, GPOMDP estimator with a least-squares state baseline.

    Shapes: the batch sums PP (n_phi, n_phi), PG (n_phi,), YP (n, n_phi), YG (n,); w (n,),
    G (n, n).
    """

    name = 'npg'

    def __init__(self, n_phi: int, n: int, gamma: float, ridge: float,
                 policy: GaussianLinearPolicy | None = None) -> None:
        self.n_phi, self.n = int(n_phi), int(n)
        self.gamma, self.ridge = float(gamma), float(ridge)
        self.sums = FisherSums(self.n, policy)
        self._clear()

    def _clear(self) -> None:
        self.PP = np.zeros((self.n_phi, self.n_phi))     # sum phi phi^T
        self.PG = np.zeros(self.n_phi)                    # sum phi G_t
        self.YP = np.zeros((self.n, self.n_phi))          # sum psi phi^T
        self.YG = np.zeros(self.n)                        # sum psi G_t
        self.sums.scale(0.0)

    def _end_episode(self, episode: Episode) -> None:
        """Fold the episode's sums into the batch (one product per sum)."""
        G_t = reward_to_go(episode.r, self.gamma)
        phi, psi = episode.phi, episode.psi
        self.PP += phi.T @ phi
        self.PG += phi.T @ G_t
        self.YP += psi.T @ phi
        self.YG += psi.T @ G_t
        self.sums.add(*self.sums.of(episode))

    def _snapshot(self) -> tuple[Any, ...]:
        return (self.PP.copy(), self.PG.copy(), self.YP.copy(), self.YG.copy(),
                self.sums.snapshot())

    def _restore(self, saved: Any) -> None:
        self.PP, self.PG, self.YP, self.YG, sums = saved
        self.sums.restore(sums)

    def _state(self) -> StateArrays:
        n = max(1.0, self.sums.N)           # sums over N steps: checked per step
        return (('PP', self.PP, n), ('PG', self.PG, n), ('YP', self.YP, n),
                ('YG', self.YG, n), ('fisher S', self.sums.S, n), ('N', self.sums.N, 1.0))

    def estimate(self) -> Estimate | None:
        """Return (w, G) of the batch, or None for an empty or uninformative one."""
        N = self.sums.N
        if not N > 0.0:
            return None
        beta = ridge_solve(self.PP, self.PG, self.ridge) if self.n_phi else None
        g = self.YG - (self.YP @ beta if beta is not None else 0.0)
        G = self.sums.G()
        if G is None:
            return None
        w = ridge_solve(G, g / N, self.ridge)
        return None if w is None else Estimate(w, G)

    def on_policy_update(self) -> None:
        """Drop the batch: its episodes belong to the old policy."""
        self._clear()

    @property
    def n_regularised(self) -> int:
        """Return how often G was floored."""
        return self.sums.n_regularised

    def state_dict(self) -> State:
        """Return the batch sums."""
        out = {'PP': self.PP.copy(), 'PG': self.PG.copy(), 'YP': self.YP.copy(),
               'YG': self.YG.copy()}
        out.update({f'fisher.{k}': v for k, v in self.sums.state_dict().items()})
        return out

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the batch sums."""
        arrays = {k: np.array(state[k], dtype=float) for k in ('PP', 'PG', 'YP', 'YG')}
        for k, v in arrays.items():
            if v.shape != getattr(self, k).shape or not np.all(np.isfinite(v)):
                raise ValueError(f'state {k} must be finite with shape {getattr(self, k).shape}')
        self.sums.load_state_dict({k[7:]: v for k, v in state.items()
                                   if k.startswith('fisher.')})
        for k, v in arrays.items():
            setattr(self, k, v)
