"""
One episode's transitions as arrays: what the episodic critics consume (notes sec. 3).

The agent appends (phi_t, e_t, a_t, r_t) at every step into preallocated arrays (doubling
when full, no per-step allocation); at the episode's end ``Episode`` holds views of them
and the scores psi_t are computed for the whole episode in one vectorised call
(``GaussianLinearPolicy.scores``). Critics see only ``Episode``, so a test can hand them
scores of any policy (e.g. a logistic one on a finite MDP).
"""

from dataclasses import dataclass

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.policy import GaussianLinearPolicy

__all__ = ['Episode', 'EpisodeBuffer']


@dataclass(frozen=True)
class Episode:
    """
    A finished episode of T transitions.

    ``psi`` (T, n), ``e`` (T, n_features) or None, ``phi`` (T, n_phi), ``r`` (T,), and
    ``terminal`` (True: ended in a terminal state, False: at the time limit).

    The episodic critics treat both ends alike, as the end of the objective: the return
    that a user is shown is the finite episode's sum of rewards.
    """

    psi: FloatArray
    e: FloatArray | None
    phi: FloatArray
    r: FloatArray
    terminal: bool = False

    @property
    def steps(self) -> int:
        """Return the number of transitions T."""
        return len(self.r)


class EpisodeBuffer:
    """Growing per-episode arrays of phi_t, e_t, a_t and r_t (notes sec. 3)."""

    def __init__(self, n_phi: int, n_features: int, n_actions: int,
                 capacity: int = 256) -> None:
        self.n_phi, self.n_features, self.n_actions = int(n_phi), int(n_features), \
            int(n_actions)
        self._alloc(max(1, int(capacity)))
        self.t = 0

    def _alloc(self, capacity: int) -> None:
        self.phi = np.zeros((capacity, self.n_phi))
        self.e = np.zeros((capacity, self.n_features))
        self.a = np.zeros((capacity, self.n_actions))
        self.r = np.zeros(capacity)

    def clear(self) -> None:
        """Start a new episode (the arrays are kept for reuse)."""
        self.t = 0

    def append(self, phi: ArrayLike, e: ArrayLike, a: ArrayLike, r: float) -> None:
        """
        Store transition t (shapes are checked by numpy's assignment).

        Shapes: phi (n_phi,), e (n_features,), a (n_actions,).
        """
        t = self.t
        if t == len(self.r):
            old = (self.phi, self.e, self.a, self.r)
            self._alloc(2 * t)
            for new, arr in zip((self.phi, self.e, self.a, self.r), old):
                new[:t] = arr
        self.phi[t], self.e[t], self.a[t], self.r[t] = phi, e, a, r
        self.t = t + 1

    def episode(self, policy: GaussianLinearPolicy, theta: ArrayLike,
                terminal: bool) -> Episode:
        """Return the Episode of the stored steps, scored under ``theta`` (n,) in one pass."""
        t = self.t
        e, a = self.e[:t], self.a[:t]
        return Episode(policy.scores(theta, e, a), e, self.phi[:t], self.r[:t], terminal)

    def state_dict(self) -> State:
        """Return the stored steps (for a checkpoint taken in the middle of an episode)."""
        t = self.t
        return {'phi': self.phi[:t].copy(), 'e': self.e[:t].copy(), 'a': self.a[:t].copy(),
                'r': self.r[:t].copy()}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the stored steps from ``state_dict`` output."""
        arrays = [np.asarray(state[k], dtype=float) for k in ('phi', 'e', 'a', 'r')]
        t = len(arrays[3])
        shapes = ((t, self.n_phi), (t, self.n_features), (t, self.n_actions), (t,))
        for arr, shape, key in zip(arrays, shapes, ('phi', 'e', 'a', 'r')):
            arr = arr.reshape(shape) if arr.size == 0 else arr
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                raise ValueError(f'state buffer {key} must be finite with shape {shape}')
        self._alloc(max(256, t))
        self.t = t
        if t:
            self.phi[:t], self.e[:t], self.a[:t], self.r[:t] = (
                a.reshape(s) for a, s in zip(arrays, shapes))
