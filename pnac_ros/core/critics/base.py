"""
The interface every natural actor-critic's critic has, and the Fisher metric it reports.

A critic consumes transitions (``incremental`` critics: ``step`` per transition) or whole
episodes (``end_episode``) and, when the agent asks at an update point, returns an
``Estimate``: w, its estimate of the natural gradient G^-1 grad J (paper sec. 8), and G,
the Fisher metric that the projection Pi_Theta^G uses (paper sec. 9), or None when its data
do not yet define w (too few episodes, no information): a defined "no step" answer.

The episodic critics report the per-step Fisher of the data they used,
    G = sum_i c_i sum_t psi_it psi_it^T / sum_i c_i T_i            (sample form)
    G = kron(diag(sigma^-2), the same average of e e^T)             (closed form),
c_i the episode's weight; a positive multiple of the trajectory Fisher E[Psi Psi^T] for
episodes of equal length, so the projection (invariant to a scale of G) is the same.

Every update is a transaction (``step`` and ``end_episode``, pnac_ros.core.numerics): the
state it can change is saved (``_snapshot``: a few small arrays), the update runs, and
if it raised an arithmetic error or left any state array non-finite or above ``bound``
(``_state``: (name, array, scale) with |x_i| <= bound * scale), the saved state is put
back and ``NumericsError`` raised. Subclasses implement ``_step`` / ``_end_episode``.
"""

from dataclasses import dataclass

import numpy as np
from pnac_ros.core.fisher import spd_floor
from pnac_ros.core.numerics import exceeds, NumericsError

__all__ = ['Critic', 'Estimate', 'FisherSums']


@dataclass(frozen=True)
class Estimate:
    """The natural-gradient estimate w (n,) and the Fisher metric G (n, n) it goes with."""

    w: np.ndarray
    G: np.ndarray


class Critic:
    """Base class: no-op hooks, the update transaction; subclasses implement the rest."""

    name = ''
    incremental = False         # True: the agent calls step() at every transition
    bound = 1e12                # state_bound (module docstring); make_critic sets it

    def begin_episode(self):
        """Prepare for a new episode."""

    def step(self, phi, psi, r, phi_next, psi_next, done, t, e):
        """Learn from one transition (incremental critics only); NumericsError: undone."""
        if not self.incremental:
            raise NotImplementedError(f'{self.name} critic takes whole episodes')
        self._transaction(self._step, phi, psi, r, phi_next, psi_next, done, t, e)

    def end_episode(self, episode):
        """Learn from a finished ``Episode`` (episodic critics); NumericsError: undone."""
        if not self.incremental:
            self._transaction(self._end_episode, episode)

    def _transaction(self, update, *args):
        saved = self._snapshot()
        try:
            with np.errstate(over='ignore', invalid='ignore'):
                update(*args)
            reason = self.check()
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            reason = f'{type(exc).__name__}: {exc}'
        if reason is not None:
            self._restore(saved)
            raise NumericsError(f'{self.name} critic update undone: {reason}')

    def check(self):
        """Return why the state is unusable (non-finite, or above bound), or None."""
        for name, x, scale in self._state():
            reason = exceeds(name, x, self.bound * scale)
            if reason is not None:
                return reason
        return None

    def _step(self, phi, psi, r, phi_next, psi_next, done, t, e):
        raise NotImplementedError

    def _end_episode(self, episode):
        raise NotImplementedError

    def _snapshot(self):
        """Return what ``_restore`` needs to undo one update."""
        raise NotImplementedError

    def _restore(self, saved):
        raise NotImplementedError

    def _state(self):
        """Return (name, array, scale) of every state array an update can change."""
        raise NotImplementedError

    def estimate(self):
        """Return the Estimate (w, G), or None when the data do not define w yet."""
        raise NotImplementedError

    def on_policy_update(self):
        """Forget or drop the old policy's data after an actor step."""

    def set_alpha(self, alpha):
        """Change the critic's own step size, if it has one (runtime parameters)."""

    @property
    def n_regularised(self):
        """Return how often G had to be floored to stay positive definite."""
        return 0

    def state_dict(self):
        """Return the critic's state as numpy arrays and Python scalars."""
        raise NotImplementedError

    def load_state_dict(self, state):
        """Restore from ``state_dict`` output."""
        raise NotImplementedError


class FisherSums:
    """Weighted sums S = sum c_i (psi psi^T or e e^T) and N = sum c_i T_i (module doc)."""

    def __init__(self, n, policy=None):
        self.n, self.policy = int(n), policy
        m = policy.n_features if policy is not None else self.n
        self.S, self.N = np.zeros((m, m)), 0.0
        self.n_regularised = 0

    def of(self, episode, weights=None):
        """Return the (S_i, N_i) of one episode, its steps weighted by ``weights``."""
        x = episode.e if self.policy is not None else episode.psi
        if weights is None:
            return x.T @ x, float(len(x))
        return (x * weights[:, None]).T @ x, float(np.sum(weights))

    def add(self, S_i, N_i, c=1.0):
        """Add one episode's sums with weight c."""
        self.S += c * S_i
        self.N += c * N_i

    def snapshot(self):
        """Return a copy of (S, N)."""
        return self.S.copy(), self.N

    def restore(self, saved):
        """Put back a ``snapshot``."""
        self.S, self.N = saved

    def scale(self, beta):
        """Forget: S, N <- beta (S, N)."""
        self.S *= beta
        self.N *= beta

    def G(self, S=None, N=None):
        """Return the floored per-step Fisher S / N (closed form if a policy is set)."""
        S, N = (self.S, self.N) if S is None else (S, N)
        if not N > 0.0:
            return None
        avg = S / N
        avg = 0.5 * (avg + avg.T)
        G = self.policy.fisher_closed_form(avg) if self.policy is not None else avg
        if not np.all(np.isfinite(G)):
            return None
        G, shifted, _, _ = spd_floor(G)
        self.n_regularised += int(shifted)
        return G

    def state_dict(self):
        """Return S, N and the floor count."""
        return {'S': self.S.copy(), 'N': self.N, 'n_regularised': self.n_regularised}

    def load_state_dict(self, state):
        """Restore from ``state_dict`` output."""
        S = np.array(state['S'], dtype=float)
        if S.shape != self.S.shape or not np.all(np.isfinite(S)):
            raise ValueError(f'state S must be finite with shape {self.S.shape}')
        self.S, self.N = S, float(state['N'])
        self.n_regularised = int(state['n_regularised'])
