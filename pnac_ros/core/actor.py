"""
Actor step theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k) (paper eq. 6 and section 9).

The three variants share everything up to y = theta_k + alpha_k d_k and differ only in the
projection applied to y:
    'nac'     theta_{k+1} = y                      (no projection; NAC-Sarsa)
    'pnac'    theta_{k+1} = Pi_Theta^G(y), G the Fisher estimate (compatible projection)
    'pnac-e'  theta_{k+1} = Pi_Theta^I(y)          (Euclidean projection)
Direction d_k (the optional normalisation of w, same for every variant):
    'none'    d = w
    'l2'      d = w / |w|_2                        (as in common NAC-Sarsa code)
    'fisher'  d = w / sqrt(w^T G w)                (step of G-length alpha: KL ~ alpha^2 / 2)
and d = 0 when w = 0.  A trust region (``trust_region`` delta > 0) then caps the G-length of
the step: s = alpha d, scaled by delta / sqrt(s^T G s) when that length exceeds delta (the
natural-gradient step is full length while small, never longer than delta; KL ~ delta^2 / 2
at most).  A trust region on the episode (``kl_episode`` epsilon > 0) then caps the
G-length at sqrt(2 epsilon / T), T the steps per episode of the estimate's data, so that
the KL between the policies before and after the step, summed over an episode, is at
most epsilon (derivation and sources: pnac_ros.core.step_size; the G-projection of
'pnac' is non-expansive in G about theta_k, so it keeps the bound; 'pnac-e' need not).
Last, the step is multiplied by ``scale`` (the estimate's significance,
pnac_ros.core.step_size) and by ``step_scale`` (the caller's factor: shrunk when a
candidate fails its deployment test, grown back on success; checkpointed).  For the
projected variants a y already inside Theta is kept without
a solver call (Pi(y) = y).  Otherwise the projection's answer is checked here again,
A @ theta <= b row by row in floating point; if the projection raises or the check fails,
theta_k (assumed safe) is kept and the step result says so.  An unverified point is never
returned by 'pnac' or 'pnac-e'.
"""

from dataclasses import dataclass
import math
from typing import cast

import numpy as np

from pnac_ros.core.array_types import ArrayLike, FloatArray, StateIn
from pnac_ros.core.projection import InfeasibleRegionError, ProjectionError, Projector
from pnac_ros.core.schedules import as_schedule, ScheduleSpec

__all__ = ['Actor', 'ActorStep', 'VARIANTS', 'NORMALISATIONS']

VARIANTS = ('nac', 'pnac', 'pnac-e')
NORMALISATIONS = ('none', 'l2', 'fisher')


@dataclass(frozen=True)
class ActorStep:
    """
    Result of one actor step (paper eq. 6).

    ``status`` is 'unconstrained' (nac), 'inside' (y already in Theta), 'projected',
    'projection_failed', 'verification_failed' or 'step_not_finite' (y overflowed), or,
    from the agent, 'no_estimate' (the critic has no w yet), 'not_settled' (w still
    turning) or 'update_rejected' (w, G or the new theta non-finite or absurdly large,
    pnac_ros.core.numerics) or 'not_significant' (the estimate is noise,
    pnac_ros.core.step_size); theta_k is kept in all but the first three.
    ``feasible`` is A theta_{k+1} <= b, or None when no region is set. ``theta`` (the
    gains after the step) and ``y`` (theta_k + alpha_k d_k) have shape (n,).
    """

    theta: FloatArray
    y: FloatArray
    k: int
    alpha: float
    status: str
    feasible: bool | None
    message: str = ''
    scale: float = 1.0          # the factor applied to the step: significance x step_scale

    @property
    def kept(self) -> bool:
        """Return True when theta_k was kept: no step, a failed projection or y not finite."""
        return self.status in ('projection_failed', 'verification_failed', 'step_not_finite',
                               'no_estimate', 'not_settled', 'update_rejected',
                               'not_significant')


class Actor:
    """
    theta_{k+1} = Pi_Theta^{G}(theta_k + alpha_k w_k) (paper sec. 9) for one variant.

    ``alpha`` is a number or schedule indexed by the actor step count k.  ``A``, ``b``
    define Theta = {theta : A theta <= b}; required for 'pnac'/'pnac-e', optional for
    'nac' (then only used to report ``feasible``). Shapes: A (m, n), b (m,); theta, w and
    the step (n,), G (n, n).
    """

    A: FloatArray | None
    b: FloatArray | None
    _projector: Projector | None

    def __init__(self, n: int, variant: str, alpha: ScheduleSpec, A: ArrayLike | None = None,
                 b: ArrayLike | None = None, normalise: str = 'none', trust_region: float = 0.0,
                 solver: str = 'auto', kl_episode: float = 0.0) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f'n must be a positive integer, got {n!r}')
        self.n = int(n)
        if variant not in VARIANTS:
            raise ValueError(f'variant must be one of {VARIANTS}, got {variant!r}')
        if normalise not in NORMALISATIONS:
            raise ValueError(f'normalise must be one of {NORMALISATIONS}, got {normalise!r}')
        self.variant, self.normalise = variant, normalise
        self.trust_region = float(trust_region)
        if not (math.isfinite(self.trust_region) and self.trust_region >= 0.0):
            raise ValueError(f'trust_region must be finite and >= 0, got {trust_region!r}')
        self.kl_episode = float(kl_episode)
        if not (math.isfinite(self.kl_episode) and self.kl_episode >= 0.0):
            raise ValueError(f'kl_episode must be finite and >= 0, got {kl_episode!r}')
        self.step_scale = 1.0
        self.alpha = as_schedule(alpha, 'alpha')
        self.A = self.b = None
        if (A is None) != (b is None):
            raise ValueError('A and b must be given together')
        if A is not None:
            A = np.array(A, dtype=float)
            b = np.array(b, dtype=float)
            if A.ndim != 2 or A.shape[1] != self.n or b.shape != (A.shape[0],):
                raise ValueError(f'A must have shape (m, {self.n}) and b shape (m,), got '
                                 f'{A.shape} and {b.shape}')
            if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
                raise ValueError('A and b must be finite')
            self.A, self.b = A, b
        elif variant != 'nac':
            raise ValueError(f'variant {variant!r} needs the safe region A, b')
        self._projector, self.solver = None, solver
        self.k = 0

    def is_feasible(self, theta: ArrayLike) -> bool:
        """Return A theta <= b checked exactly in floating point (True if no region)."""
        if self.A is None:
            return True
        theta = np.asarray(theta, dtype=float)
        return bool(np.all(np.isfinite(theta)) and np.all(self.A @ theta <= self.b))

    def _check(self, name: str, x: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
        x = np.asarray(x, dtype=float)
        if x.shape != shape:
            raise ValueError(f'{name} must have shape {shape}, got {x.shape}')
        if not np.all(np.isfinite(x)):
            raise ValueError(f'{name} must be finite')
        return x

    def direction(self, w: FloatArray, G: FloatArray) -> FloatArray:
        """Return the step direction d_k: w, optionally normalised (module docstring)."""
        if self.normalise == 'none':
            return w.copy()
        with np.errstate(over='ignore', invalid='ignore'):
            sq = float(w @ w) if self.normalise == 'l2' else max(float(w @ G @ w), 0.0)
        norm = math.sqrt(sq) if math.isfinite(sq) else math.inf
        if not math.isfinite(norm):         # |w| overflows: the direction is undefined
            return np.full_like(w, np.nan)
        return w / norm if norm > 0.0 else np.zeros_like(w)

    def step(self, theta: ArrayLike, w: ArrayLike, G: ArrayLike, steps: float = 1.0,
             scale: float = 1.0) -> ActorStep:
        """
        Take one actor step from theta_k with natural-gradient estimate w and Fisher G.

        ``steps`` is T, the mean steps per episode of the estimate's data (for
        ``kl_episode``); ``scale`` in [0, 1] the significance factor (module docstring).
        """
        if not (steps > 0.0 and math.isfinite(steps)):
            raise ValueError(f'steps must be finite and > 0, got {steps!r}')
        if not 0.0 <= scale <= 1.0:
            raise ValueError(f'scale must be in [0, 1], got {scale!r}')
        theta = self._check('theta', theta, (self.n,))
        w = self._check('w', w, (self.n,))
        G = self._check('G', G, (self.n, self.n))
        k, alpha = self.k, float(self.alpha(self.k))
        self.k += 1
        with np.errstate(over='ignore', invalid='ignore'):
            s = alpha * self.direction(w, G)
            if self.trust_region > 0.0:
                length = math.sqrt(max(float(s @ G @ s), 0.0))
                if length > self.trust_region:
                    s = s * (self.trust_region / length)
            if self.kl_episode > 0.0:
                cap = math.sqrt(2.0 * self.kl_episode / steps)
                length = math.sqrt(max(float(s @ G @ s), 0.0))
                if length > cap:
                    s = s * (cap / length)
            factor = scale * self.step_scale
            s = s * factor
            y = theta + s
        if not np.all(np.isfinite(y)):      # keep the current (safe) gains
            return ActorStep(theta.copy(), y, k, alpha, 'step_not_finite',
                             self.is_feasible(theta) if self.A is not None else None,
                             'theta + alpha d is not finite (w too large); theta kept', factor)
        if self.variant == 'nac':
            return ActorStep(y.copy(), y, k, alpha, 'unconstrained',
                             None if self.A is None else self.is_feasible(y), scale=factor)
        if self.is_feasible(y):
            return ActorStep(y.copy(), y, k, alpha, 'inside', True, scale=factor)
        metric = G if self.variant == 'pnac' else np.eye(self.n)
        try:
            if self._projector is None:
                # pnac and pnac-e have their region (__init__ refuses them without one)
                self._projector = Projector(cast(FloatArray, self.A), cast(FloatArray, self.b),
                                            solver=self.solver)
            x = np.asarray(self._projector(y, metric), dtype=float)
        except (ProjectionError, InfeasibleRegionError) as exc:
            return ActorStep(theta.copy(), y, k, alpha, 'projection_failed',
                             self.is_feasible(theta), f'{type(exc).__name__}: {exc}', factor)
        if x.shape != (self.n,) or not self.is_feasible(x):
            return ActorStep(theta.copy(), y, k, alpha, 'verification_failed',
                             self.is_feasible(theta),
                             'projection returned a point outside A theta <= b', factor)
        return ActorStep(x.copy(), y, k, alpha, 'projected', True, scale=factor)

    def state_dict(self) -> dict[str, float]:
        """Return the step-schedule position k and the caller's step_scale."""
        return {'k': self.k, 'step_scale': self.step_scale}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore k and step_scale (1 when an older checkpoint has none)."""
        scale = float(state.get('step_scale', 1.0))
        if not 0.0 < scale <= 1.0:
            raise ValueError(f'state step_scale must be in (0, 1], got {scale!r}')
        self.k, self.step_scale = int(state['k']), scale
