"""
NAC-Sarsa critic: Sarsa(lambda) on x = [phi(s); psi(s, a)] (paper sec. 9, notes sec. 3).

Q(s, a) ~ c^T x = v^T phi(s) + w^T psi(s, a); with compatible features psi, w estimates the
natural gradient.  Per transition (x_t, r_t, x_{t+1}), t the time within the episode:

    delta_t = r_t + gamma c^T x_{t+1} - c^T x_t        (c^T x_{t+1} := 0 if terminal)
    e_t     = gamma lambda e_{t-1} + rho_t x_t          (e_{-1} = 0, accumulating trace)
    c      <- c + alpha_k delta_t e_t
    rho_t   = gamma^t   (unbiased=True, t reset at each episode start)
    rho_t   = 1         (unbiased=False, the common biased form)

Why this trace form (the notes' inference, checked).  For c held fixed over an episode the
errors of the lambda-returns G^lambda_t (returns here, not the Fisher G) satisfy
    G^lambda_t - c^T x_t = sum_{k>=t} (gamma lambda)^(k-t) delta_k,
so the gamma^t-weighted forward view is
    sum_t gamma^t x_t (G^lambda_t - c^T x_t)
        = sum_k delta_k sum_{t<=k} (gamma lambda)^(k-t) gamma^t x_t = sum_k delta_k e_k,
with e_k exactly as above; test_critic checks this identity numerically.  The other
candidate, scaling delta_t e_t by gamma^t with an unweighted trace, equals the weighted
forward view with lambda replaced by gamma lambda, i.e. it bootstraps even at lambda = 1.

What it converges to.  With lambda = 1 the expected update vanishes where
sum_t gamma^t E[x_t (G_t - x_t^T c)] = 0 (G_t the discounted return from t).  Because
E[psi_t | s_t] = 0 for every t, the cross terms sum_t gamma^t E[psi_t phi_t^T] vanish for any
phi that depends on the state only, and the w block reads
    G_gamma w = sum_t gamma^t E[psi_t Q(s_t, a_t)] = grad J,   G_gamma = sum_t gamma^t E[psi psi^T]
(the policy gradient theorem), i.e. w = G_gamma^{-1} grad J, the natural gradient of the
discounted return.  The biased form gives (sum_t E[psi psi^T])^{-1} sum_t E[psi_t Q_t]
instead.  With lambda < 1 both also carry the bootstrapping bias of the approximate Q.
Truncated episodes: end with done=False (the last transition bootstraps from x_{t+1}).
"""

import math

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.checks import all_finite
from pnac_ros.core.schedules import as_schedule, ScheduleSpec

__all__ = ['SarsaCritic', 'W_AFTER_UPDATE']

W_AFTER_UPDATE = ('keep', 'decay', 'reset')


class SarsaCritic:
    """
    Sarsa(lambda) critic with compatible features (notes sec. 3).

    ``alpha`` is a number or schedule indexed by the total number of critic steps;
    ``w_after_update`` says what ``on_policy_update`` does to w: 'keep', 'decay'
    (w <- w_decay * w) or 'reset' (w <- 0). Shapes: phi (n_phi,), psi and w (n_psi,),
    v (n_phi,), the weights c and the trace (n_phi + n_psi,).
    """

    def __init__(self, n_phi: int, n_psi: int, gamma: float, lam: float, alpha: ScheduleSpec,
                 unbiased: bool = True, w_after_update: str = 'keep',
                 w_decay: float = 0.5) -> None:
        for name, value in (('n_phi', n_phi), ('n_psi', n_psi)):
            if isinstance(value, bool) or int(value) != value or value < 0:
                raise ValueError(f'{name} must be an integer >= 0, got {value!r}')
        if n_psi < 1:
            raise ValueError(f'n_psi must be >= 1, got {n_psi!r}')
        self.n_phi, self.n_psi = int(n_phi), int(n_psi)
        self.gamma, self.lam = float(gamma), float(lam)
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f'gamma must be in [0, 1], got {gamma!r}')
        if not 0.0 <= self.lam <= 1.0:
            raise ValueError(f'lam must be in [0, 1], got {lam!r}')
        self.alpha = as_schedule(alpha, 'alpha')
        self.unbiased = bool(unbiased)
        if w_after_update not in W_AFTER_UPDATE:
            raise ValueError(f'w_after_update must be one of {W_AFTER_UPDATE}, '
                             f'got {w_after_update!r}')
        self.w_after_update = w_after_update
        self.w_decay = float(w_decay)
        if not 0.0 <= self.w_decay <= 1.0:
            raise ValueError(f'w_decay must be in [0, 1], got {w_decay!r}')
        self.c = np.zeros(self.n_phi + self.n_psi)
        self.trace = np.zeros_like(self.c)
        self.t = 0
        self.rho = 1.0
        self.k = 0
        self.in_episode = False

    @property
    def v(self) -> FloatArray:
        """Return the value weights (a copy)."""
        return self.c[:self.n_phi].copy()

    @property
    def w(self) -> FloatArray:
        """Return the advantage weights w, the natural-gradient estimate (a copy)."""
        return self.c[self.n_phi:].copy()

    def begin_episode(self) -> None:
        """Zero the trace and restart the episode clock t (and gamma^t) at 0."""
        self.trace[:] = 0.0
        self.t = 0
        self.rho = 1.0
        self.in_episode = True

    def _x(self, name_phi: str, phi: ArrayLike | None, name_psi: str,
           psi: ArrayLike | None) -> FloatArray:
        phi = np.asarray(phi, dtype=float)
        psi = np.asarray(psi, dtype=float)
        if phi.shape != (self.n_phi,):
            raise ValueError(f'{name_phi} must have shape ({self.n_phi},), got {phi.shape}')
        if psi.shape != (self.n_psi,):
            raise ValueError(f'{name_psi} must have shape ({self.n_psi},), got {psi.shape}')
        x = np.concatenate([phi, psi])
        if not all_finite(x):
            raise ValueError(f'{name_phi} and {name_psi} must be finite')
        return x

    def step(self, phi: ArrayLike, psi: ArrayLike, r: float, phi_next: ArrayLike | None = None,
             psi_next: ArrayLike | None = None, done: bool = False) -> float:
        """
        Process (s_t, a_t, r_t, s_{t+1}, a_{t+1}); returns the TD error delta_t.

        ``phi_next`` and ``psi_next`` are ignored (may be None) when ``done`` is True.
        """
        if not self.in_episode:
            raise RuntimeError('call begin_episode() before step() (also after done=True)')
        x = self._x('phi', phi, 'psi', psi)
        r = float(r)
        if not math.isfinite(r):
            raise ValueError(f'r must be finite, got {r!r}')
        with np.errstate(over='ignore', invalid='ignore'):
            q_next = 0.0
            if not done:
                q_next = float(self.c @ self._x('phi_next', phi_next, 'psi_next', psi_next))
            delta = r + self.gamma * q_next - float(self.c @ x)
            rho = self.rho if self.unbiased else 1.0
            trace = self.gamma * self.lam * self.trace + rho * x
            c = self.c + self.alpha(self.k) * delta * trace
        if not (math.isfinite(delta) and all_finite(c)):
            # Nothing is changed: the weights stay finite, the step is refused.
            raise FloatingPointError('critic weights would diverge (non-finite); lower alpha')
        self.trace, self.c = trace, c
        self.k += 1
        self.t += 1
        self.rho *= self.gamma
        if done:
            self.in_episode = False
        return delta

    def on_policy_update(self) -> None:
        """Apply ``w_after_update`` after an actor step (keep / decay / reset w)."""
        if self.w_after_update == 'decay':
            self.c[self.n_phi:] *= self.w_decay
        elif self.w_after_update == 'reset':
            self.c[self.n_phi:] = 0.0

    def state_dict(self) -> State:
        """Return weights, trace, episode clock and step-schedule position."""
        return {'c': self.c.copy(), 'trace': self.trace.copy(), 't': self.t,
                'rho': self.rho, 'k': self.k, 'in_episode': self.in_episode}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output."""
        c = np.array(state['c'], dtype=float)
        trace = np.array(state['trace'], dtype=float)
        if c.shape != self.c.shape or trace.shape != self.c.shape:
            raise ValueError(f'state c and trace must have shape {self.c.shape}')
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(trace))):
            raise ValueError('state c and trace must be finite')
        self.c, self.trace = c, trace
        self.t, self.rho, self.k = int(state['t']), float(state['rho']), int(state['k'])
        self.in_episode = bool(state['in_episode'])
