"""
``lstd``: NAC-LSTD-Q(lambda), one whole episode at a time (Peters and Schaal 2008).

Source: Peters & Schaal, "Natural Actor-Critic", Neurocomputing 2008, table 1.

With xhat_t = [phi(s_t); psi_t] and xtilde_t = [phi(s_{t+1}); 0] (E[psi_{t+1}] = 0):

    z_t = lambda z_{t-1} + xhat_t            (z_{-1} = 0 at each episode start)
    A  += z_t (xhat_t - gamma xtilde_t)^T,   b += z_t r_t,   [v; w] = A^-1 b

solved as ridge-regularised least squares, never by an inverse. The episode's end is the
end of the objective (xtilde = 0 there, also at the time limit): the critic estimates the
finite episode's return, which with gamma = 1 and lambda = 1 makes A, b the Monte Carlo
regression of the returns-to-go on [phi; psi] in expectation, and w -> F^-1 grad J. After
each actor step A, b (and the Fisher sums) are forgotten by ``forgetting`` (Peters' beta).
For a whole episode the trace is a linear filter, so the sums are two matrix products.
"""

from typing import Any

import numpy as np
from pnac_ros.core.array_types import State, StateIn
from pnac_ros.core.critics.base import Critic, Estimate, FisherSums, StateArrays
from pnac_ros.core.episode import Episode
from pnac_ros.core.least_squares import tikhonov_solve
from pnac_ros.core.policy import GaussianLinearPolicy
from scipy.signal import lfilter

__all__ = ['LSTDQNAC']


class LSTDQNAC(Critic):
    """
    NAC-LSTD-Q(lambda): least-squares TD on the compatible features.

    Shapes: A (n_phi + n, n_phi + n), b (n_phi + n,); w (n,), G (n, n).
    """

    name = 'lstd'

    def __init__(self, n_phi: int, n: int, gamma: float, lam: float, forgetting: float,
                 ridge: float, policy: GaussianLinearPolicy | None = None) -> None:
        self.n_phi, self.n = int(n_phi), int(n)
        self.gamma, self.lam = float(gamma), float(lam)
        self.forgetting, self.ridge = float(forgetting), float(ridge)
        m = self.n_phi + self.n
        self.A, self.b = np.zeros((m, m)), np.zeros(m)
        self.sums = FisherSums(self.n, policy)
        self.episodes = 0.0

    def _end_episode(self, episode: Episode) -> None:
        """Fold the episode into A, b and the Fisher sums."""
        X = np.hstack([episode.phi, episode.psi])
        Xt = np.zeros_like(X)
        Xt[:-1, :self.n_phi] = episode.phi[1:]
        if self.lam == 1.0:
            Z = np.cumsum(X, axis=0)
        else:
            Z = lfilter([1.0], [1.0, -self.lam], X, axis=0)
        self.A += Z.T @ (X - self.gamma * Xt)
        self.b += Z.T @ episode.r
        self.sums.add(*self.sums.of(episode))
        self.episodes += 1.0

    def _snapshot(self) -> tuple[Any, ...]:
        return self.A.copy(), self.b.copy(), self.sums.snapshot(), self.episodes

    def _restore(self, saved: Any) -> None:
        self.A, self.b, sums, self.episodes = saved
        self.sums.restore(sums)

    def _state(self) -> StateArrays:
        n = max(1.0, self.sums.N)           # sums over N steps: checked per step
        return (('A', self.A, n), ('b', self.b, n), ('fisher S', self.sums.S, n),
                ('N', self.sums.N, 1.0), ('episodes', self.episodes, 1.0))

    def estimate(self) -> Estimate | None:
        """Return (w, G) from the LSTD solve, or None before enough data."""
        if self.episodes <= 0.0:
            return None
        x = tikhonov_solve(self.A, self.b, self.ridge)
        G = self.sums.G()
        if x is None or G is None:
            return None
        return Estimate(x[self.n_phi:], G)

    def on_policy_update(self) -> None:
        """Forget: A, b, the Fisher sums <- forgetting times themselves."""
        beta = self.forgetting
        self.A *= beta
        self.b *= beta
        self.sums.scale(beta)
        self.episodes *= beta

    @property
    def n_regularised(self) -> int:
        """Return how often G was floored."""
        return self.sums.n_regularised

    def state_dict(self) -> State:
        """Return A, b, the Fisher sums and the (forgotten) episode count."""
        out = {'A': self.A.copy(), 'b': self.b.copy(), 'episodes': self.episodes}
        out.update({f'fisher.{k}': v for k, v in self.sums.state_dict().items()})
        return out

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output."""
        A, b = np.array(state['A'], dtype=float), np.array(state['b'], dtype=float)
        if A.shape != self.A.shape or b.shape != self.b.shape or not (
                np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ValueError(f'state A and b must be finite with shapes {self.A.shape}, '
                             f'{self.b.shape}')
        self.sums.load_state_dict({k[7:]: v for k, v in state.items()
                                   if k.startswith('fisher.')})
        self.A, self.b, self.episodes = A, b, float(state['episodes'])
