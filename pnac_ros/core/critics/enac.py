"""
``enac``: the episodic natural actor-critic, eNAC (Peters and Schaal 2008).

Sources: Peters & Schaal, "Natural Actor-Critic", Neurocomputing 2008, table 2;
"Reinforcement learning of motor skills with policy gradients", Neural Networks 2008.

Per episode i: the summed score Psi_i = sum_t gamma^t psi_t and return R_i = sum_t gamma^t
r_t. Over the window of the last ``window`` episodes, weighted c_i rho_i (below),

    [w; v; J] = argmin sum_i c_i rho_i (R_i - Psi_i^T w - phi(s_0i)^T v - J)^2 (+ ridge),

solved centred (the intercept J drops out; features without spread are left out). The
start-state features phi(s_0) are the baseline of Peters & Schaal's eNAC with a state
feature: since E[Psi | s_0] = 0 they leave w unbiased and take out the spread of R that
the random start explains. With gamma = 1, E[Psi Psi^T] = sum_t E[psi_t psi_t^T] = F, the
trajectory Fisher (the cross terms vanish because E[psi_t | history] = 0), and E[Psi R] =
grad J, so w -> F^-1 grad J: the natural gradient of exactly the undiscounted episode
return. With gamma < 1, E[Psi Psi^T] = sum_t gamma^2t F_t and E[Psi R] = sum_t gamma^2t g_t
(g_t = E[psi_t sum_{s>=t} gamma^(s-t) r_s]): w -> (sum_t gamma^2t F_t)^-1 sum_t gamma^2t g_t,
the natural gradient of neither J nor J_gamma (test/test_critics_discounted.py).

The rank check counts the regressors actually fitted: the p columns of the design (the n
scores, plus the baseline's features with spread), and needs the centred, weighted design
to have numerical rank p (column-scaled, numpy's matrix_rank), so at least p + 1 episodes
(centring takes one); while it is rank-deficient there is no estimate (None). The baseline
is fitted when the window can hold the p + 1 episodes it needs (``window`` >= n + its
features + 1); a shorter window fits the scores alone (w still unbiased, E[Psi | s_0] = 0,
only noisier) rather than a design it can never identify. Kish's effective number of
episodes, (sum c rho)^2 / sum (c rho)^2, is reported (``effective_episodes``), not a
gate: as a gate at p + 1 it let the Panda (14 gains, window 20, trust region of 1 nat per
episode) step 3 times in 44 episodes, against 10 without it.

Episodes of earlier policies. An actor step theta -> theta + d (``after_step``) would leave
the window regressing returns of old policies as if they were the new one's. The window is
kept, made the new policy's by importance sampling, which is exact here and cheap: the
policy's log-likelihood is quadratic in theta (pnac_ros.core.policy), so with F_t =
kron(diag(sigma^-2), e_t e_t^T) (the per-step Fisher of the visited state, any theta)

    psi_t(theta + d) = psi_t(theta) - F_t d,
    log pi(a_t | theta + d) - log pi(a_t | theta) = psi_t(theta)^T d - d^T F_t d / 2,

and a stored episode is re-scored and re-weighted from its sums alone: Psi_i, its
undiscounted Psi1_i and M_i = sum_t gamma^t F_t, M1_i = sum_t F_t. log rho_i accumulates
log pi_now(trajectory i) / pi_behaviour(trajectory i) (the transition probabilities
cancel). The weights are truncated at sqrt(k) (Ionides 2008, "Truncated importance
sampling", with the weights' mean replaced by its expectation E[rho] = 1, which an outlier
cannot inflate) and self-normalised with c_i = forgetting^age_i; an episode whose rho
falls below ``DROP`` is dropped (the reset criterion). Why not per-decision weights or a
reset at every step: log rho over a T-step episode has variance d^T (sum_t F_t) d = 2 KL of
the step, so a step of trajectory KL of hundreds of nats (a G-length of 1 per step over
700 steps) drives every old rho to ~0 and the window resets by itself, while a step of a
fraction of a nat keeps most of it: exactly as much of the old data as the new policy
can use, and with ``update_episodes`` 1 the learner keeps stepping whenever that is
enough. The sample-form Fisher sums S_i are kept as measured (weighted by rho): E[psi
psi^T | s] = F_t for every theta, up to the step's own term F_t d d^T F_t (relative size
d^T F_t d, about 2 KL / T). Episodes without policy features (e None) or a critic without
the policy cannot be re-scored: they are dropped at a step; ``on_policy_update`` (theta
moved by an unknown amount: a roll-back) empties the window.
"""

import math
from typing import Any, cast

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.critics.base import Critic, Estimate, FisherSums, StateArrays
from pnac_ros.core.critics.enac_window import Window
from pnac_ros.core.episode import Episode
from pnac_ros.core.least_squares import ridge_solve
from pnac_ros.core.policy import GaussianLinearPolicy

__all__ = ['DROP', 'EpisodicNAC']

DROP = 1e-3         # an episode whose importance weight falls below this leaves the window


class EpisodicNAC(Critic):
    """
    eNAC: least squares of the episode returns on the summed scores.

    Shapes over a window of k episodes: Psi, Psi1 (k, n), R, logw (k,), Phi0 (k, n_phi),
    M, M1 (k, n, n), S (k, m, m) with m the side of the Fisher sums, N (k,); w (n,),
    G (n, n). ``policy``: the closed-form Fisher (as in FisherSums); ``scorer``: the policy
    whose scores the episodes carry, for re-scoring after a step (module doc).
    """

    name = 'enac'

    def __init__(self, n: int, gamma: float, window: int, forgetting: float, ridge: float,
                 policy: GaussianLinearPolicy | None = None,
                 scorer: GaussianLinearPolicy | None = None) -> None:
        self.n, self.gamma = int(n), float(gamma)
        self.window = int(window) if window else self.n + 1
        if self.window < self.n + 1:
            raise ValueError(f'window must be >= n + 1 = {self.n + 1} episodes, got {window}')
        self.forgetting, self.ridge = float(forgetting), float(ridge)
        self.sums = FisherSums(self.n, policy)
        self.scorer = scorer if isinstance(scorer, GaussianLinearPolicy) else None
        self.win = Window.empty(self.n, len(self.sums.S))

    def _end_episode(self, episode: Episode) -> None:
        """Add the episode's (Psi_i, R_i), its re-scoring sums and Fisher sums (module doc)."""
        disc = self.gamma ** np.arange(episode.steps)
        S_i, N_i = self.sums.of(episode, disc if self.gamma < 1.0 else None)
        M1 = M = np.zeros((self.n, self.n))
        known = self.scorer is not None and episode.e is not None
        if known:
            e = cast(FloatArray, episode.e)
            policy = cast(GaussianLinearPolicy, self.scorer)
            M1 = policy.fisher_closed_form(_sym(e.T @ e))
            M = policy.fisher_closed_form(_sym((e * disc[:, None]).T @ e)) \
                if self.gamma < 1.0 else M1
        self.win = self.win.append(self.window, disc @ episode.psi,
                                   np.sum(episode.psi, axis=0), M, M1, known,
                                   float(disc @ episode.r), episode.phi[0], S_i, N_i)

    def after_step(self, step: ArrayLike) -> None:
        """Re-score and re-weight the window for theta + step (module doc)."""
        d = np.asarray(step, dtype=float)
        if d.shape != (self.n,) or not np.all(np.isfinite(d)):
            self.on_policy_update()
            return
        with np.errstate(over='ignore', invalid='ignore'):
            moved = self.win.moved(d, math.log(DROP))
        if moved is None or self._out_of_bounds(moved):
            self.on_policy_update()             # nothing usable survives the step
        else:
            self.win = moved

    def on_policy_update(self) -> None:
        """Theta moved by an unknown amount (a roll-back): empty the window."""
        self.win = Window.empty(self.n, len(self.sums.S))

    def _out_of_bounds(self, win: Window) -> bool:
        saved, self.win = self.win, win
        try:
            return self.check() is not None
        finally:
            self.win = saved

    def _snapshot(self) -> Window:
        return self.win     # by reference: a Window is never written into, only replaced

    def _restore(self, saved: Any) -> None:
        self.win = saved

    def _state(self) -> StateArrays:
        return self.win.state_arrays()

    def weights(self) -> FloatArray:
        """Return the window's normalised weights c_i rho_i (k,), truncated (module doc)."""
        k = len(self.win.R)
        c = self.forgetting ** np.arange(k - 1, -1, -1.0)
        rho = np.exp(np.minimum(self.win.logw, 0.5 * math.log(max(k, 1))))
        wts: FloatArray = c * rho / float(np.sum(c * rho))
        return wts

    def effective_episodes(self) -> float:
        """Return Kish's effective number of episodes of the window (module doc)."""
        return 1.0 / float(np.sum(self.weights() ** 2)) if len(self.win.R) else 0.0

    def estimate(self) -> Estimate | None:
        """Return (w, G) from the weighted regression, or None (design not identified)."""
        win = self.win
        if len(win.R) < 2:
            return None
        wts = self.weights()
        Phi0 = win.Phi0
        live = wts > 0.0
        spread = np.ptp(Phi0[live], axis=0) > 0.0
        root = np.sqrt(wts)[:, None]
        X = np.hstack([win.Psi, Phi0[:, spread]])
        if self.window < X.shape[1] + 1:        # a window too short for the baseline
            X = win.Psi
        Xc = (X - wts @ X) * root
        if not _identified(Xc):
            return None
        Rc = (win.R - wts @ win.R) * root[:, 0]
        x = ridge_solve(Xc.T @ Xc, Xc.T @ Rc, self.ridge)
        G = self.sums.G(np.tensordot(wts, win.S, axes=1), float(wts @ win.N))
        if x is None or G is None:
            return None
        return Estimate(x[:self.n], G)

    @property
    def n_regularised(self) -> int:
        """Return how often G was floored."""
        return self.sums.n_regularised

    def state_dict(self) -> State:
        """Return the window."""
        return {**self.win.state_dict(), 'n_regularised': self.sums.n_regularised}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the window (a window saved before re-scoring existed: not re-scorable)."""
        self.win = Window.from_state(state, self.n, len(self.sums.S), self.window)
        self.sums.n_regularised = int(state['n_regularised'])


def _sym(A: FloatArray) -> FloatArray:
    out: FloatArray = 0.5 * (A + A.T)
    return out


def _identified(Xc: FloatArray) -> bool:
    """Return True if the weighted centred design (k, p) has numerical rank p."""
    p = int(Xc.shape[1])
    norms = np.linalg.norm(Xc, axis=0)
    if not bool(np.all(norms > 0.0)):
        return False
    rank = int(np.linalg.matrix_rank(Xc / norms))
    return rank == p
