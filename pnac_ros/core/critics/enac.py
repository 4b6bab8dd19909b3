"""
``enac``: the episodic natural actor-critic, eNAC (Peters and Schaal 2008).

Sources: Peters & Schaal, "Natural Actor-Critic", Neurocomputing 2008, table 2;
"Reinforcement learning of motor skills with policy gradients", Neural Networks 2008.

Per episode i: the summed score Psi_i = sum_t gamma^t psi_t and return R_i = sum_t gamma^t
r_t. Over the window of the last ``window`` episodes, weighted c_i = forgetting^age_i,

    [w; v; J] = argmin sum_i c_i (R_i - Psi_i^T w - phi(s_0i)^T v - J)^2 (+ ridge),

solved centred (the intercept J drops out; features without spread are left out). The
start-state features phi(s_0) are the baseline of Peters & Schaal's eNAC with a state
feature: since E[Psi | s_0] = 0 they leave w unbiased and take out the spread of R that
the random start explains. With gamma = 1, E[Psi Psi^T] = sum_t E[psi_t psi_t^T] = F, the
trajectory Fisher (the cross terms vanish because E[psi_t | history] = 0), and E[Psi R] =
grad J, so w -> F^-1 grad J: the natural gradient of exactly the undiscounted episode
return. Fewer than n + 1 episodes, or a window without spread in Psi, give no estimate.
"""

from typing import Any, cast

import numpy as np
from pnac_ros.core.array_types import FloatArray, State, StateIn
from pnac_ros.core.critics.base import Critic, Estimate, FisherSums, StateArrays
from pnac_ros.core.episode import Episode
from pnac_ros.core.least_squares import ridge_solve
from pnac_ros.core.policy import GaussianLinearPolicy

__all__ = ['EpisodicNAC']


class EpisodicNAC(Critic):
    """
    eNAC: least squares of the episode returns on the summed scores.

    Shapes over a window of k episodes: Psi (k, n), R (k,), Phi0 (k, n_phi), S (k, m, m)
    with m the side of the Fisher sums, N (k,); w (n,), G (n, n).
    """

    name = 'enac'
    Phi0: FloatArray | None

    def __init__(self, n: int, gamma: float, window: int, forgetting: float, ridge: float,
                 policy: GaussianLinearPolicy | None = None) -> None:
        self.n, self.gamma = int(n), float(gamma)
        self.window = int(window) if window else self.n + 1
        if self.window < self.n + 1:
            raise ValueError(f'window must be >= n + 1 = {self.n + 1} episodes, got {window}')
        self.forgetting, self.ridge = float(forgetting), float(ridge)
        self.sums = FisherSums(self.n, policy)
        m = len(self.sums.S)
        self.Psi, self.R = np.zeros((0, self.n)), np.zeros(0)
        self.Phi0 = None                    # phi(s_0) of each episode, from the first one
        self.S, self.N = np.zeros((0, m, m)), np.zeros(0)

    def _end_episode(self, episode: Episode) -> None:
        """Add the episode's (Psi_i, R_i) and Fisher sums to the window."""
        disc = self.gamma ** np.arange(episode.steps)
        S_i, N_i = self.sums.of(episode, disc if self.gamma < 1.0 else None)
        old = max(0, len(self.R) + 1 - self.window)        # episodes leaving the window
        self.Psi = np.vstack([self.Psi[old:], disc @ episode.psi])
        phi0 = episode.phi[0][None]
        self.Phi0 = phi0 if self.Phi0 is None else np.vstack([self.Phi0[old:], phi0])
        self.R = np.append(self.R[old:], disc @ episode.r)
        self.S = np.concatenate([self.S[old:], S_i[None]])
        self.N = np.append(self.N[old:], N_i)

    def _snapshot(self) -> tuple[Any, ...]:
        # By reference: _end_episode rebinds the window arrays, it never writes into them.
        return self.Psi, self.R, self.Phi0, self.S, self.N

    def _restore(self, saved: Any) -> None:
        self.Psi, self.R, self.Phi0, self.S, self.N = saved

    def _state(self) -> StateArrays:
        n = max(1.0, float(np.max(self.N))) if len(self.N) else 1.0
        out = [('Psi', self.Psi, 1.0), ('R', self.R, 1.0), ('S', self.S, n),
               ('N', self.N, 1.0)]
        return out if self.Phi0 is None else out + [('Phi0', self.Phi0, 1.0)]

    def estimate(self) -> Estimate | None:
        """Return (w, G) from the weighted regression, or None (too few episodes)."""
        k = len(self.R)
        if k < self.n + 1:
            return None
        c = self.forgetting ** np.arange(k - 1, -1, -1.0)
        c /= c.sum()
        Phi0 = cast(FloatArray, self.Phi0)      # set by the first episode; k >= n + 1 here
        X = np.hstack([self.Psi, Phi0])
        Xc = X - c @ X
        spread = np.ones(X.shape[1], dtype=bool)
        spread[self.n:] = np.ptp(Phi0, axis=0) > 0.0
        Xc = Xc[:, spread]
        Rc = self.R - c @ self.R
        x = ridge_solve(Xc.T @ (Xc * c[:, None]), Xc.T @ (c * Rc), self.ridge)
        G = self.sums.G(np.tensordot(c, self.S, axes=1), float(c @ self.N))
        if x is None or G is None:
            return None
        return Estimate(x[:self.n], G)

    @property
    def n_regularised(self) -> int:
        """Return how often G was floored."""
        return self.sums.n_regularised

    def state_dict(self) -> State:
        """Return the window."""
        phi0 = np.zeros((0, 0)) if self.Phi0 is None else self.Phi0.copy()
        return {'Psi': self.Psi.copy(), 'R': self.R.copy(), 'Phi0': phi0, 'S': self.S.copy(),
                'N': self.N.copy(), 'n_regularised': self.sums.n_regularised}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the window."""
        Psi, R = np.array(state['Psi'], dtype=float), np.array(state['R'], dtype=float)
        S, N = np.array(state['S'], dtype=float), np.array(state['N'], dtype=float)
        k, m = len(R), len(self.sums.S)
        Psi, S = Psi.reshape(k, self.n), S.reshape(k, m, m)
        if N.shape != (k,) or k > self.window or not all(
                np.all(np.isfinite(x)) for x in (Psi, R, S, N)):
            raise ValueError('state window of the enac critic is malformed or too long')
        Phi0 = np.array(state['Phi0'], dtype=float)
        if k and (len(Phi0) != k or not np.all(np.isfinite(Phi0))):
            raise ValueError('state Phi0 of the enac critic does not match its window')
        self.Psi, self.R, self.S, self.N = Psi, R, S, N
        self.Phi0 = Phi0 if k else None
        self.sums.n_regularised = int(state['n_regularised'])
