"""
Steps sized by the data: a trust region on the episode and the estimate's significance.

Trust region on the episode. For the Gaussian PD policy pi(a | s, theta) = N(K e, diag
sigma^2) with sigma fixed, the KL divergence between the policies before and after a step
dtheta (dK) at one state is, since both have the same covariance,

    KL_t = 1/2 (dK e_t)^T diag(sigma^-2) (dK e_t) = 1/2 dtheta^T F(e_t) dtheta,
    F(e) = kron(diag(sigma^-2), e e^T)            (pnac_ros.core.policy: E[psi psi^T | s])

exactly, not only to second order. Summed over an episode of T steps (the trajectory
distributions share the plant, so their KL is the sum of the per-state policy KLs, Kakade
2002 sec. 3; Peters & Schaal 2008 sec. 3.1; Schulman et al. 2015, TRPO, eq. 11-12):

    KL_episode = 1/2 dtheta^T (sum_t F(e_t)) dtheta = (T / 2) dtheta^T G dtheta,

G the per-step Fisher averaged over the episode's states (what every critic reports,
pnac_ros.core.critics.base). A bound KL_episode <= epsilon (``kl_episode``) is therefore
the G-length sqrt(dtheta^T G dtheta) <= sqrt(2 epsilon / T) (``trust_length``), one
epsilon for every task whatever its control rate and episode length. It is exact for the
closed-form G of the same episode's features and holds on average (in the sense of the
sample Fisher) for the sample form; T is the mean length of the episodes the estimate
used (``StepData.steps_per_episode``).

Significance. Per episode i of the estimate's batch (npg, lstd: the episodes since the
last actor step; enac: its regression window) the GPOMDP contribution to the gradient,

    u_i = sum_t psi_it (G_it - b(s_it)),  G_it = sum_{k>=t} gamma^(k-t) r_ik,
    b(s) = [phi(s), 1]^T beta, beta the least squares of G_it on [phi_it, 1] over the batch,

sums to N g (g the per-step gradient estimate, w = G^-1 g for npg), so the natural
gradient's statistic is w^T G w ~ |sum_i u_i|^2_M / N^2, M = G^-1. Noise alone (grad J =
0) makes u_i zero-mean; if they are also independent across episodes and symmetric about
0 (the assumptions; the fitted baseline's own dependence is neglected), every sign flip
eps in {-1, 1}^k of the u_i is equally likely, and the p-value of the randomisation
(sign-flip) test (Fisher 1935; Good, "Permutation tests", 2000, sec. 3.3)

    p = #{eps : |sum_i eps_i u_i|^2_M >= |sum_i u_i|^2_M} / #eps

is exact (all 2^(k-1) flips up to k = 13 episodes; beyond, 4,095 fixed pseudo-random
flips plus the identity). The step is scaled by (``significance_scale``, level L =
``significance``) clip((L - p) / (0.75 L), 0, 1): no step when p >= L (the agent then
keeps theta and the batch, status 'not_significant'), the full step when p <= L / 4.
Since p >= 2^(1-k), a batch of k episodes can give a full step at L = 0.2 only for k >= 6,
and any step at all only for k >= 4. Incremental critics (sarsa) keep no episodes: their
steps are not scaled.
"""

import math
from typing import Any

import numpy as np
from pnac_ros.core.array_types import FloatArray, State, StateIn
from pnac_ros.core.critics.npg import reward_to_go
from pnac_ros.core.episode import Episode
from pnac_ros.core.least_squares import ridge_solve

__all__ = ['sign_flip_pvalue', 'significance_scale', 'StepData', 'trust_length']

_EXACT_UP_TO = 13           # episodes: all 2^(k-1) sign flips
_RANDOM_FLIPS = 4095
_LENGTHS = 100              # episode lengths kept for T when no batch is kept (sarsa)


def trust_length(kl_episode: float, steps: float) -> float:
    """Return the G-length sqrt(2 epsilon / T) of a step of episode KL epsilon (module doc)."""
    if not (kl_episode > 0.0 and steps > 0.0):
        raise ValueError(f'kl_episode and steps must be > 0, got {kl_episode!r}, {steps!r}')
    return math.sqrt(2.0 * kl_episode / steps)


def sign_flip_pvalue(U: FloatArray, G: FloatArray) -> float:
    """
    Return the sign-flip p-value of |sum_i u_i|^2_M, M = G^-1 (module docstring).

    Shapes: U (k, n) the episodes' contributions u_i, G (n, n) symmetric positive definite.
    1.0 for fewer than 2 episodes or all u_i = 0 (no evidence).
    """
    k = len(U)
    if k < 2:
        return 1.0
    MU = np.linalg.solve(G, U.T)                    # (n, k)
    Q = U @ MU
    Q = 0.5 * (Q + Q.T)
    total = float(np.sum(Q))
    if not (np.all(np.isfinite(Q)) and np.trace(Q) > 0.0):
        return 1.0
    if k <= _EXACT_UP_TO:
        codes = np.arange(2 ** (k - 1))
        bits = (codes[:, None] >> np.arange(k - 1)) & 1
        eps = np.hstack([np.ones((len(codes), 1)), 1.0 - 2.0 * bits])
    else:
        rng = np.random.default_rng(20130000)      # fixed: the agent stays deterministic
        eps = np.vstack([np.ones(k), rng.choice([-1.0, 1.0], (_RANDOM_FLIPS, k))])
    stats = np.einsum('bi,ij,bj->b', eps, Q, eps)
    tol = 1e-12 * float(np.trace(Q)) * k
    return float(np.mean(stats >= total - tol))


def significance_scale(p: float, level: float) -> float:
    """Return clip((L - p) / (0.75 L), 0, 1) for level L > 0, and 1 when L = 0 (off)."""
    if level <= 0.0:
        return 1.0
    return min(1.0, max(0.0, (level - p) / (0.75 * level)))


class StepData:
    """
    What the step needs from the episodes: their lengths T_i and contributions u_i.

    Per episode it keeps T_i and, for the baseline, a_i = sum psi G_t (n,), B_i = sum psi
    x^T (n, n_phi + 1), C_i = sum x x^T, c_i = sum x G_t with x = [phi, 1]. ``window``: keep
    the last ``window`` episodes across actor steps (enac); 0: drop them at every step.
    """

    def __init__(self, n: int, n_phi: int, gamma: float, window: int = 0,
                 ridge: float = 1e-6) -> None:
        self.n, self.m, self.gamma = int(n), int(n_phi) + 1, float(gamma)
        self.window, self.ridge = int(window), float(ridge)
        self._clear()
        self.lengths: list[float] = []          # the latest _LENGTHS learned episodes

    def _clear(self) -> None:
        n, m = self.n, self.m
        self.T, self.a = np.zeros(0), np.zeros((0, n))
        self.B, self.C, self.c = np.zeros((0, n, m)), np.zeros((0, m, m)), np.zeros((0, m))

    def add_length(self, steps: int) -> None:
        """Record the length of a learned episode (every critic)."""
        self.lengths = (self.lengths + [float(steps)])[-_LENGTHS:]

    def add(self, episode: Episode) -> None:
        """Record a learned episode of an episodic critic (its length and sums)."""
        self.add_length(episode.steps)
        G_t = reward_to_go(episode.r, self.gamma)
        x = np.hstack([episode.phi, np.ones((episode.steps, 1))])
        old = max(0, len(self.T) + 1 - self.window) if self.window else 0
        self.T = np.append(self.T[old:], float(episode.steps))
        self.a = np.vstack([self.a[old:], episode.psi.T @ G_t])
        self.B = np.concatenate([self.B[old:], (episode.psi.T @ x)[None]])
        self.C = np.concatenate([self.C[old:], (x.T @ x)[None]])
        self.c = np.vstack([self.c[old:], x.T @ G_t])

    def steps_per_episode(self, current: int = 0) -> float:
        """Return T: the mean length of the batch, else of the latest episodes, else current."""
        if len(self.T):
            return float(np.mean(self.T))
        if self.lengths:
            return float(np.mean(self.lengths[-self.window:] if self.window else self.lengths))
        return float(max(1, current))

    def contributions(self) -> FloatArray:
        """Return U (k, n): u_i = a_i - B_i beta of every kept episode (module doc)."""
        if len(self.T) == 0:
            return np.zeros((0, self.n))
        beta = ridge_solve(np.sum(self.C, axis=0), np.sum(self.c, axis=0), self.ridge)
        if beta is None:
            return self.a.copy()
        U: FloatArray = self.a - self.B @ beta
        return U

    def pvalue(self, G: FloatArray) -> float:
        """Return the sign-flip p-value of the kept episodes in the metric G^-1."""
        try:
            return sign_flip_pvalue(self.contributions(), G)
        except np.linalg.LinAlgError:
            return 1.0

    def on_policy_update(self) -> None:
        """After an actor step: drop the batch (unless it is a window kept across steps)."""
        if not self.window:
            self._clear()

    def state_dict(self) -> State:
        """Return the kept episodes' sums and lengths."""
        return {'T': self.T.copy(), 'a': self.a.copy(), 'B': self.B.copy(),
                'C': self.C.copy(), 'c': self.c.copy(),
                'lengths': np.array(self.lengths, dtype=float)}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output; an empty state (older checkpoint) clears."""
        self._clear()
        self.lengths = []
        if not state:
            return
        k, n, m = len(np.asarray(state['T'])), self.n, self.m
        shapes: dict[str, tuple[int, ...]] = {'T': (k,), 'a': (k, n), 'B': (k, n, m),
                                              'C': (k, m, m), 'c': (k, m)}
        arrays: dict[str, Any] = {}
        for key, shape in shapes.items():
            x = np.array(state[key], dtype=float).reshape(shape)
            if not np.all(np.isfinite(x)):
                raise ValueError(f'state {key} of the step data must be finite')
            arrays[key] = x
        self.T, self.a, self.B, self.C, self.c = (arrays[key] for key in shapes)
        self.lengths = [float(x) for x in np.asarray(state['lengths'], dtype=float)]
