"""
Running estimate G of the Fisher information used by the projection (paper section 9).

Paper sec. 9:  G_0 = beta I,  G_{t+1} = (1 - mu_t) G_t + mu_t psi_t psi_t^T.

Discounted weighting (notes sec. 3).  The unbiased critic estimates G_gamma^{-1} grad J with
G_gamma = sum_t gamma^t E[psi_t psi_t^T], so the metric used in the projection should carry
the same weighting.  With ``gamma`` set, sample t of an episode (t reset at episode start) has
its step scaled by gamma^t:
    G <- (1 - mu_k gamma^t) G + mu_k gamma^t psi_t psi_t^T.
This is a weighted running average whose fixed point is G_gamma / sum_t gamma^t (the
normalised discounted Fisher).  The projection argmin (y-x)^T G (y-x) is unchanged by a
positive scale of G, so the normalisation is harmless and keeps G at the scale of psi psi^T.

Closed-form mode (``policy`` given): the sample psi psi^T is replaced by its conditional
expectation policy.fisher_closed_form(e e^T) (for the Gaussian linear policy
kron(diag(sigma^-2), e e^T)).  Since that map is linear, G is then c_k beta I plus the map
applied to the running weighted average of e e^T (kept as ``S``), with a lower variance.

G is kept symmetric positive definite: it is symmetrised exactly after every update and its
smallest eigenvalue is floored at max(min_eig, lambda_max / max_cond) by adding a multiple
of I; every such regularisation is counted (``n_regularised``, ``last_regularised``).
An update whose result would overflow raises ValueError and leaves G unchanged.
"""

import math

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.checks import all_finite
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import as_schedule, ScheduleSpec

__all__ = ['FisherEstimate', 'spd_floor']


def spd_floor(G: FloatArray, min_eig: float = 1e-8,
              max_cond: float = 1e10) -> tuple[FloatArray, bool, float, float]:
    """
    Shift G by a multiple of I so that lambda_min >= max(min_eig, lambda_max / max_cond).

    Returns (G, shifted, lambda_min, lambda_max) of the returned G (exactly symmetric);
    G is symmetric (n, n) in and out.
    """
    lam = np.linalg.eigvalsh(G)
    floor = max(min_eig, lam[-1] / max_cond)
    if lam[0] >= floor:
        return G, False, float(lam[0]), float(lam[-1])
    # Shift to lambda_min = 2 floor: the extra floor absorbs eigvalsh round-off (about
    # 1e-15 lambda_max, far below floor >= 1e-10 lambda_max for the default max_cond).
    shift = 2.0 * floor - lam[0]
    G = G + shift * np.eye(len(G))
    return 0.5 * (G + G.T), True, float(lam[0] + shift), float(lam[-1] + shift)


class FisherEstimate:
    """
    G_0 = beta I, G_{t+1} = (1 - mu_t) G_t + mu_t psi psi^T (paper sec. 9, notes sec. 3).

    Parameters: ``n`` (dimension of theta), ``beta`` > 0, ``mu`` (a number in (0, 1] or a
    schedule, indexed by the number of updates since the last reset), ``gamma`` (None for
    unweighted samples, else the discount in (0, 1] used for gamma^t weighting),
    ``policy`` (enables closed-form mode), ``reset_on_update`` (if True, ``on_policy_update``
    restarts G at beta I and the mu schedule at 0, so G describes the current theta_k only;
    the paper's sec. 9 estimate is not reset, hence the default False), ``min_eig`` and
    ``max_cond`` (the eigenvalue floor). Shapes: G (n, n), psi (n,), e (n_features,) and
    S (n_features, n_features) of the policy (closed form), else (0, 0).
    """

    def __init__(self, n: int, beta: float = 1.0, mu: ScheduleSpec = 0.01,
                 gamma: float | None = None, policy: GaussianLinearPolicy | None = None,
                 reset_on_update: bool = False, min_eig: float = 1e-8,
                 max_cond: float = 1e10) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f'n must be a positive integer, got {n!r}')
        self.n = int(n)
        self.beta = float(beta)
        if not math.isfinite(self.beta) or self.beta <= 0.0:
            raise ValueError(f'beta must be finite and > 0, got {beta!r}')
        self.mu = as_schedule(mu, 'mu')
        if gamma is not None:
            gamma = float(gamma)
            if not 0.0 < gamma <= 1.0:
                raise ValueError(f'gamma must be in (0, 1] or None, got {gamma!r}')
        self.gamma = gamma
        if policy is not None and policy.n_params != self.n:
            raise ValueError(f'policy has {policy.n_params} parameters, n is {self.n}')
        self.policy = policy
        self.reset_on_update = bool(reset_on_update)
        self.min_eig = float(min_eig)
        self.max_cond = float(max_cond)
        if not (math.isfinite(self.min_eig) and self.min_eig > 0.0):
            raise ValueError(f'min_eig must be finite and > 0, got {min_eig!r}')
        if not (math.isfinite(self.max_cond) and self.max_cond > 1.0):
            raise ValueError(f'max_cond must be finite and > 1, got {max_cond!r}')
        if self.beta < self.min_eig:
            raise ValueError(f'beta ({beta!r}) must be >= min_eig ({min_eig!r})')
        self.n_regularised = 0
        self.last_regularised = False
        self.reset()

    @property
    def closed_form(self) -> bool:
        """Return True when samples are mapped through ``policy.fisher_closed_form``."""
        return self.policy is not None

    @property
    def G(self) -> FloatArray:
        """Return the current estimate (a read-only view; symmetric positive definite)."""
        view = self._G.view()
        view.flags.writeable = False
        return view

    def reset(self) -> None:
        """Restart at G_0 = beta I, S = 0 and mu-schedule position 0 (paper sec. 9)."""
        self._G = self.beta * np.eye(self.n)
        self._eig_bounds = (self.beta, self.beta)     # lower bound of lambda_min, upper of max
        nf = self.policy.n_features if self.policy is not None else 0   # closed form
        self.S = np.zeros((nf, nf))
        self.k = 0

    def on_policy_update(self) -> None:
        """Call after each actor step; resets only if ``reset_on_update`` is set."""
        if self.reset_on_update:
            self.reset()

    def update(self, psi: ArrayLike | None = None, t: int = 0,
               e: ArrayLike | None = None) -> bool:
        """
        Fold in one sample: psi (sample mode) or e (closed-form mode) at episode time t.

        Returns True when the eigenvalue floor had to be applied.
        """
        if isinstance(t, bool) or int(t) != t or t < 0:
            raise ValueError(f't must be an integer >= 0, got {t!r}')
        mu_k = float(self.mu(self.k))
        if not 0.0 < mu_k <= 1.0:
            raise ValueError(f'mu schedule gave {mu_k!r} at k={self.k}; need 0 < mu <= 1')
        m = mu_k * (self.gamma ** int(t) if self.gamma is not None else 1.0)
        if self.policy is not None:     # closed form
            x = self._vector('e', e, self.policy.n_features)
            sx = math.sqrt(m) * x
            with np.errstate(over='ignore', invalid='ignore'):
                ee = np.outer(sx, sx)
                S_new = (1.0 - m) * self.S + ee
                X = self.policy.fisher_closed_form(ee) if np.all(np.isfinite(ee)) else ee
        else:
            x = self._vector('psi', psi, self.n)
            sx = math.sqrt(m) * x
            with np.errstate(over='ignore', invalid='ignore'):
                X = np.outer(sx, sx)
            S_new = self.S
        with np.errstate(over='ignore', invalid='ignore'):
            G_new = (1.0 - m) * self._G + X
        if not (all_finite(G_new) and all_finite(S_new)):
            raise ValueError('psi/e too large: the Fisher update overflows; G left unchanged')
        # (1 - m) G + X with G and X exactly symmetric is exactly symmetric. Weyl: the new
        # lambda_min >= (1 - m) lambda_min(G) and lambda_max <= (1 - m) lambda_max(G) +
        # lambda_max(X); eigenvalues are computed only when those bounds cannot exclude
        # the floor.
        lo, hi = self._eig_bounds
        hi = (1.0 - m) * hi + float(np.trace(X))     # X is PSD: trace >= lambda_max(X)
        lo = (1.0 - m) * lo
        if lo >= 2.0 * max(self.min_eig, hi / self.max_cond):
            regularised = False
        else:
            G_new, regularised, lo, hi = self._floor(G_new)
        self._eig_bounds = (lo, hi)
        self._G, self.S = G_new, S_new
        self.k += 1
        self.last_regularised = regularised
        self.n_regularised += int(regularised)
        return regularised

    def _vector(self, name: str, x: ArrayLike | None, size: int) -> FloatArray:
        if x is None:
            raise ValueError(f'{name} is required in this mode')
        x = np.asarray(x, dtype=float)
        if x.shape != (size,):
            raise ValueError(f'{name} must have shape ({size},), got {x.shape}')
        if not np.all(np.isfinite(x)):
            raise ValueError(f'{name} must be finite')
        return x

    def _floor(self, G: FloatArray) -> tuple[FloatArray, bool, float, float]:
        """Apply ``spd_floor`` with this estimate's min_eig and max_cond."""
        return spd_floor(G, self.min_eig, self.max_cond)

    def state_dict(self) -> State:
        """Return G, S, the mu-schedule position and the regularisation counters."""
        return {'G': self._G.copy(), 'S': self.S.copy(), 'k': self.k,
                'n_regularised': self.n_regularised,
                'last_regularised': self.last_regularised}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output (G is checked to be symmetric and finite)."""
        G = np.array(state['G'], dtype=float)
        S = np.array(state['S'], dtype=float)
        if G.shape != (self.n, self.n) or not np.all(np.isfinite(G)) or \
                not np.array_equal(G, G.T):
            raise ValueError('state G must be a finite symmetric (n, n) matrix')
        if S.shape != self.S.shape or not np.all(np.isfinite(S)):
            raise ValueError(f'state S must be finite with shape {self.S.shape}')
        if np.linalg.eigvalsh(G)[0] <= 0.0:
            raise ValueError('state G must be positive definite')
        self._G, self.S = G, S
        lam = np.linalg.eigvalsh(G)
        self._eig_bounds = (float(lam[0]), float(lam[-1]))
        self.k = int(state['k'])
        self.n_regularised = int(state['n_regularised'])
        self.last_regularised = bool(state['last_regularised'])
