"""
Gaussian linear (PD) policy pi(a | s, theta) = N(K e(s), diag(sigma^2)).

Paper sections 8 and 10 (a PD controller with Gaussian exploration noise); notes section 3
(compatible features and the closed-form Fisher).  theta is the gain matrix K
(n_actions x n_features) flattened row-major: theta[i * n_features + j] = K[i, j].  The
feature vector e(s) (e.g. angle errors and velocities) is computed by the caller.

With u = a - K e the score is psi = d/dtheta log pi = vec_row(diag(sigma^-2) u e^T), and since
E[u u^T | s] = diag(sigma^2) the exact Fisher is
    E[psi psi^T] = kron(diag(sigma^-2), E[e e^T])        (row-major layout).
Action limits (``low``, ``high``, e.g. a joint's effort limits): the draws are clipped to
them, and the score of an action at a limit is the score of its tail's probability (Clipped
Action Policy Gradient, pnac_ros.core.clipped), so the clipped action, the one the plant
runs and reports, is all the learner needs.  The Fisher stays the unclipped Gaussian's, an
upper bound of the clipped one (clipping loses information), as the projection's metric.

A gain structure (``structure``: flat indices into K, row-major) keeps only some entries of
K as parameters (e.g. per-joint kp/kd: joint i's effort sees only its own error and rate):
theta[j] = K.flat[structure[j]], the other entries are 0; the score and the Fisher are the
full ones restricted to those entries (the rows and columns of ``structure``).
"""

from collections.abc import Callable
import math

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, IntArray, State, StateIn
from pnac_ros.core.checks import all_finite, finite_array
from pnac_ros.core.clipped import log_tail, tail_dlogpi

__all__ = ['GaussianLinearPolicy']

_LOG_2PI = math.log(2.0 * math.pi)


def _finite_vector(name: str, x: ArrayLike, size: int) -> FloatArray:
    return finite_array(name, x, (size,))


class GaussianLinearPolicy:
    """
    Gaussian policy with linear mean mu(s) = K e(s) (paper sec. 10, notes sec. 3).

    ``sigma`` is the exploration standard deviation: a scalar or one value per action,
    each finite and > 0. ``structure`` (optional): the flat row-major indices of K that are
    parameters, in the order of theta; None means every entry (theta = vec_row(K)).

    ``low`` and ``high`` (optional, scalars or one per action, low < high, infinite allowed):
    the action limits; every draw is clipped to them and scored as clipped (module doc).

    Shapes: theta (n_params,), e (n_features,), a (n_actions,), K (n_actions, n_features);
    sigma a scalar or (n_actions,), structure (n_params,).
    """

    sigma: FloatArray
    structure: IntArray | None
    low: FloatArray
    high: FloatArray

    def __init__(self, n_actions: int, n_features: int, sigma: ArrayLike,
                 structure: ArrayLike | None = None, low: ArrayLike | None = None,
                 high: ArrayLike | None = None) -> None:
        for name, value in (('n_actions', n_actions), ('n_features', n_features)):
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f'{name} must be a positive integer, got {value!r}')
        self.n_actions = int(n_actions)
        self.n_features = int(n_features)
        sigma = np.asarray(sigma, dtype=float)
        if sigma.ndim == 0:
            sigma = np.full(self.n_actions, float(sigma))
        if sigma.shape != (self.n_actions,):
            raise ValueError(f'sigma must be a scalar or have shape ({self.n_actions},), '
                             f'got {sigma.shape}')
        if not np.all(np.isfinite(sigma)) or np.any(sigma <= 0.0):
            raise ValueError(f'sigma must be finite and > 0, got {sigma}')
        self.sigma = sigma
        self._inv_var = 1.0 / sigma ** 2
        self._log_norm = float(np.sum(np.log(sigma)) + 0.5 * self.n_actions * _LOG_2PI)
        self.structure = None if structure is None else self._structure(structure)
        self.low = self._limit('low', -math.inf if low is None else low)
        self.high = self._limit('high', math.inf if high is None else high)
        if np.any(self.low >= self.high) or np.any(self.low == math.inf) \
                or np.any(self.high == -math.inf):
            raise ValueError(f'action limits must have low < high, got low {self.low}, '
                             f'high {self.high}')
        self.bounded = bool(np.isfinite(self.low).any() or np.isfinite(self.high).any())

    def _limit(self, name: str, value: ArrayLike) -> FloatArray:
        x = np.asarray(value, dtype=float)
        x = np.full(self.n_actions, float(x)) if x.ndim == 0 else x
        if x.shape != (self.n_actions,) or np.isnan(x).any():
            raise ValueError(f'{name} must be a scalar or {self.n_actions} numbers (no NaN), '
                             f'got {value!r}')
        return x.copy()

    def clip(self, a: ArrayLike) -> FloatArray:
        """Return the action a clipped to [low, high] (a new array)."""
        out: FloatArray = np.minimum(np.maximum(np.asarray(a, dtype=float), self.low),
                                     self.high)
        return out

    def _structure(self, structure: ArrayLike) -> IntArray:
        idx = np.asarray(structure)
        size = self.n_actions * self.n_features
        if (idx.ndim != 1 or len(idx) == 0 or idx.dtype.kind not in 'iu'
                or np.any(idx < 0) or np.any(idx >= size) or len(np.unique(idx)) != len(idx)):
            raise ValueError(f'structure must be distinct indices in [0, {size}), got '
                             f'{structure!r}')
        return idx.astype(np.intp)

    def _K(self, theta: FloatArray) -> FloatArray:
        """Return K (n_actions x n_features) for a checked theta."""
        if self.structure is None:
            return theta.reshape(self.n_actions, self.n_features)
        K = np.zeros(self.n_actions * self.n_features)
        K[self.structure] = theta
        return K.reshape(self.n_actions, self.n_features)

    @property
    def n_params(self) -> int:
        """Return the number of policy parameters: n_actions * n_features, or len(structure)."""
        if self.structure is not None:
            return len(self.structure)
        return self.n_actions * self.n_features

    def gains(self, theta: ArrayLike) -> FloatArray:
        """Return K (n_actions x n_features) for the flattened theta (a reshaped copy)."""
        theta = _finite_vector('theta', theta, self.n_params)
        return self._K(theta).copy()

    def mean(self, theta: ArrayLike, e: ArrayLike) -> FloatArray:
        """Return mu(s) = K e(s)."""
        theta = _finite_vector('theta', theta, self.n_params)
        e = _finite_vector('e', e, self.n_features)
        return self._K(theta) @ e

    def sample(self, theta: ArrayLike, e: ArrayLike, rng: np.random.Generator) -> FloatArray:
        """Draw a ~ N(K e, diag(sigma^2)), clipped to the limits, with the Generator ``rng``."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng)!r}')
        a = self.mean(theta, e) + self.sigma * rng.standard_normal(self.n_actions)
        return self.clip(a) if self.bounded else a

    def sampler(self, theta: ArrayLike,
                rng: np.random.Generator) -> Callable[[ArrayLike], FloatArray]:
        """
        Return draw(e): sample(theta, e, rng) for a fixed theta, checked once, not per call.

        The same arithmetic as ``sample`` (K e + sigma z, z from ``rng``), so the draws are
        identical; for a loop that keeps theta for many steps (an episode).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng)!r}')
        K = self._K(_finite_vector('theta', theta, self.n_params)).copy()
        sigma, n, shape, normal = self.sigma, self.n_actions, (self.n_features,), \
            rng.standard_normal
        clip, bounded = self.clip, self.bounded

        def draw(e: ArrayLike) -> FloatArray:
            x = np.asarray(e, dtype=float)
            if x.shape != shape or not all_finite(x):
                x = finite_array('e', e, shape)         # raises, naming what is wrong
            a: FloatArray = K @ x + sigma * normal(n)
            return clip(a) if bounded else a
        return draw

    def log_prob(self, theta: ArrayLike, e: ArrayLike, a: ArrayLike) -> float:
        """Return log pi(a | s, theta); an action at a limit: the log of its tail's mass."""
        a = _finite_vector('a', a, self.n_actions)
        mu = self.mean(theta, e)
        z = (a - mu) / self.sigma
        hi, lo = a >= self.high, a <= self.low
        if not (hi.any() or lo.any()):
            return float(-0.5 * z @ z - self._log_norm)
        tail, inside = hi | lo, ~(hi | lo)
        z_tail = np.where(hi, self.high - mu, mu - self.low)[tail] / self.sigma[tail]
        return float(-0.5 * z[inside] @ z[inside] - np.sum(np.log(self.sigma[inside]))
                     - 0.5 * int(inside.sum()) * _LOG_2PI + np.sum(log_tail(z_tail)))

    def score(self, theta: ArrayLike, e: ArrayLike, a: ArrayLike) -> FloatArray:
        """
        Return psi = d/dtheta log pi(a | s, theta), laid out like theta (notes sec. 3).

        An action at a limit gets its tail's score (pnac_ros.core.clipped).
        """
        a = _finite_vector('a', a, self.n_actions)
        e = np.asarray(e, dtype=float)
        mu = self.mean(theta, e)
        u = (a - mu) * self._inv_var
        if self.bounded:
            u = tail_dlogpi(u, a, mu, self.sigma, self.low, self.high)
        psi = np.outer(u, e).ravel()
        return psi if self.structure is None else psi[self.structure]

    def scores(self, theta: ArrayLike, E: ArrayLike, A: ArrayLike) -> FloatArray:
        """
        Return the scores psi_t of a whole episode at once: row t is score(theta, E[t], A[t]).

        ``E`` is (T, n_features), ``A`` (T, n_actions), the result (T, n_params); one
        vectorised pass (notes sec. 3).
        """
        K = self._K(_finite_vector('theta', theta, self.n_params))
        E, A = np.asarray(E, dtype=float), np.asarray(A, dtype=float)
        M = E @ K.T                                             # (T, n_actions): mu_t
        U = (A - M) * self._inv_var
        if self.bounded:
            U = tail_dlogpi(U, A, M, self.sigma, self.low, self.high)
        if self.structure is not None:          # only the structure's (action, feature) pairs
            rows, cols = np.divmod(self.structure, self.n_features)
            psi: FloatArray = U[:, rows] * E[:, cols]       # numpy types the product Any
            return psi
        psi = (U[:, :, None] * E[:, None, :]).reshape(len(E), self.n_params)
        return psi

    def fisher_closed_form(self, E_eeT: ArrayLike) -> FloatArray:
        """
        Return E[psi psi^T] = kron(diag(sigma^-2), E[e e^T]) for a given E[e e^T].

        ``E_eeT`` must be a finite symmetric (n_features x n_features) matrix; the result is
        (n_params, n_params).
        """
        S = np.asarray(E_eeT, dtype=float)
        n = self.n_features
        if S.shape != (n, n):
            raise ValueError(f'E_eeT must have shape ({n}, {n}), got {S.shape}')
        if not np.all(np.isfinite(S)):
            raise ValueError('E_eeT must be finite')
        if np.max(np.abs(S - S.T)) > 1e-12 * np.max(np.abs(S)):
            raise ValueError('E_eeT must be symmetric')
        F = np.kron(np.diag(self._inv_var), 0.5 * (S + S.T))
        return F if self.structure is None else F[np.ix_(self.structure, self.structure)]

    def state_dict(self) -> State:
        """Return the policy's configuration as plain numpy arrays and scalars."""
        state = {'n_actions': self.n_actions, 'n_features': self.n_features,
                 'sigma': self.sigma.copy()}
        if self.structure is not None:
            state['structure'] = self.structure.copy()
        if self.bounded:
            state['low'], state['high'] = self.low.copy(), self.high.copy()
        return state

    def load_state_dict(self, state: StateIn) -> None:
        """Check that ``state`` matches this policy (the policy itself is immutable)."""
        if (int(state['n_actions']) != self.n_actions
                or int(state['n_features']) != self.n_features
                or not np.array_equal(np.asarray(state['sigma'], float), self.sigma)
                or not np.array_equal(state.get('structure', np.arange(0)),
                                      self.structure if self.structure is not None
                                      else np.arange(0))
                or not np.array_equal(np.asarray(state.get('low', -np.inf), float)
                                      * np.ones(self.n_actions), self.low)
                or not np.array_equal(np.asarray(state.get('high', np.inf), float)
                                      * np.ones(self.n_actions), self.high)):
            raise ValueError('state does not match this policy (n_actions, n_features, sigma, '
                             'structure, action limits low and high)')
