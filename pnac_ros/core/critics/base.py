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

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, cast, TypeAlias

import numpy as np
from numpy.typing import NDArray
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.episode import Episode
from pnac_ros.core.fisher import spd_floor
from pnac_ros.core.numerics import exceeds, NumericsError
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import Schedule

__all__ = ['Critic', 'Estimate', 'FisherSums', 'StateArrays']

# (name, array or scalar, scale) of every state entry an update can change (module doc).
StateArrays: TypeAlias = Sequence[tuple[str, FloatArray | float, float]]


@dataclass(frozen=True)
class Estimate:
    """The natural-gradient estimate w (n,) and the Fisher metric G (n, n) it goes with."""

    w: FloatArray
    G: FloatArray


class Critic:
    """
    Base class: no-op hooks, the update transaction; subclasses implement the rest.

    Shapes: phi, phi_next (n_phi,); psi, psi_next (n,); e (n_features,) of the policy.
    """

    name = ''
    incremental = False         # True: the agent calls step() at every transition
    bound = 1e12                # state_bound (module docstring); make_critic sets it

    def begin_episode(self) -> None:
        """Prepare for a new episode."""

    def step(self, phi: ArrayLike, psi: ArrayLike, r: float, phi_next: ArrayLike | None,
             psi_next: ArrayLike | None, done: bool, t: int, e: ArrayLike) -> None:
        """Learn from one transition (incremental critics only); NumericsError: undone."""
        if not self.incremental:
            raise NotImplementedError(f'{self.name} critic takes whole episodes')
        self._transaction(self._step, phi, psi, r, phi_next, psi_next, done, t, e)

    def end_episode(self, episode: Episode) -> None:
        """Learn from a finished ``Episode`` (episodic critics); NumericsError: undone."""
        if not self.incremental:
            self._transaction(self._end_episode, episode)

    def _transaction(self, update: Callable[..., None], *args: Any) -> None:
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

    def check(self) -> str | None:
        """Return why the state is unusable (non-finite, or above bound), or None."""
        for name, x, scale in self._state():
            reason = exceeds(name, x, self.bound * scale)
            if reason is not None:
                return reason
        return None

    def _step(self, phi: ArrayLike, psi: ArrayLike, r: float, phi_next: ArrayLike | None,
              psi_next: ArrayLike | None, done: bool, t: int, e: ArrayLike) -> None:
        raise NotImplementedError

    def _end_episode(self, episode: Episode) -> None:
        raise NotImplementedError

    def _snapshot(self) -> Any:
        """Return what ``_restore`` needs to undo one update (a tuple of its own)."""
        raise NotImplementedError

    def _restore(self, saved: Any) -> None:
        raise NotImplementedError

    def _state(self) -> StateArrays:
        """Return (name, array, scale) of every state array an update can change."""
        raise NotImplementedError

    def estimate(self) -> Estimate | None:
        """Return the Estimate (w, G), or None when the data do not define w yet."""
        raise NotImplementedError

    def on_policy_update(self) -> None:
        """Forget or drop the old policy's data after an actor step."""

    def after_step(self, step: ArrayLike) -> None:
        """
        Carry the data over an actor step: theta moved by ``step`` = theta_{k+1} - theta_k.

        By default ``on_policy_update``; a critic that can carry its data over to the new
        theta (eNAC: re-scored, importance-weighted episodes) overrides it.
        """
        self.on_policy_update()

    def set_alpha(self, alpha: Schedule) -> None:
        """Change the critic's own step size, if it has one (runtime parameters)."""

    @property
    def n_regularised(self) -> int:
        """Return how often G had to be floored to stay positive definite."""
        return 0

    def state_dict(self) -> State:
        """Return the critic's state as numpy arrays and Python scalars."""
        raise NotImplementedError

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output."""
        raise NotImplementedError


class FisherSums:
    """
    Weighted sums S = sum c_i (psi psi^T or e e^T) and N = sum c_i T_i (module doc).

    S is (n, n), or (n_features, n_features) of ``policy`` (closed form); G is (n, n).
    """

    def __init__(self, n: int, policy: GaussianLinearPolicy | None = None) -> None:
        self.n, self.policy = int(n), policy
        m = policy.n_features if policy is not None else self.n
        self.S, self.N = np.zeros((m, m)), 0.0
        self.n_regularised = 0

    def of(self, episode: Episode,
           weights: NDArray[np.floating[Any]] | None = None) -> tuple[FloatArray, float]:
        """Return the (S_i, N_i) of one episode, its steps weighted by ``weights`` (T,)."""
        # closed form: the episode's features e (an Episode of the agent always has them)
        x = cast(FloatArray, episode.e) if self.policy is not None else episode.psi
        if weights is None:
            return x.T @ x, float(len(x))
        return (x * weights[:, None]).T @ x, float(np.sum(weights))

    def add(self, S_i: FloatArray, N_i: float, c: float = 1.0) -> None:
        """Add one episode's sums with weight c."""
        self.S += c * S_i
        self.N += c * N_i

    def snapshot(self) -> tuple[FloatArray, float]:
        """Return a copy of (S, N)."""
        return self.S.copy(), self.N

    def restore(self, saved: tuple[FloatArray, float]) -> None:
        """Put back a ``snapshot``."""
        self.S, self.N = saved

    def scale(self, beta: float) -> None:
        """Forget: S, N <- beta (S, N)."""
        self.S *= beta
        self.N *= beta

    def G(self, S: FloatArray | None = None, N: float | None = None) -> FloatArray | None:
        """Return the floored per-step Fisher S / N (closed form if a policy is set)."""
        # S and N are given together (or neither)
        S, N = (self.S, self.N) if S is None else cast('tuple[FloatArray, float]', (S, N))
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

    def state_dict(self) -> State:
        """Return S, N and the floor count."""
        return {'S': self.S.copy(), 'N': self.N, 'n_regularised': self.n_regularised}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output."""
        S = np.array(state['S'], dtype=float)
        if S.shape != self.S.shape or not np.all(np.isfinite(S)):
            raise ValueError(f'state S must be finite with shape {self.S.shape}')
        self.S, self.N = S, float(state['N'])
        self.n_regularised = int(state['n_regularised'])
