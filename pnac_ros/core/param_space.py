"""
Projected natural policy gradient with exploration in parameter space (PGPE-style pairs).

Each episode runs fixed gains; the search distribution over theta is N(mu, Sigma), Sigma =
diag(sigma^2) fixed. Its Fisher information for the mean is Sigma^-1 (Sehnke et al. 2010,
PGPE; Wierstra et al. 2014, NES, sec. 2.3), so the natural gradient of J(mu) in that metric
is Sigma grad J, and the PNAC step (paper eq. 6) is the G-projection of the mean with
G = Sigma^-1:

    mu <- Pi_{Theta_kappa}^{Sigma^-1}(mu + alpha w).

Sampling that never leaves the region. Pair i draws eps_i ~ N(0, Sigma) and runs
theta_i^+- = mu +- s_i eps_i, s_i the largest s <= 1 with A(mu +- s eps_i) <= b
(``pair_scale``): both ends inside, so the whole segment is (the region is convex). The
mean is kept in Theta_kappa = {theta : A theta <= b - kappa c}, c_j = ||Sigma^(1/2) a_j||
(a_j the rows of A): kappa standard deviations of the search distribution from every face,
so s_i is rarely small (kappa is halved until Theta_kappa is not empty). The search starts
at Pi_{Theta_kappa}^{Sigma^-1}(theta0): theta0 itself when it is that far inside.

The estimate, stated for that scheme. Delta_i = (R_i^+ - R_i^-) / 2 and

    w = (1/N) sum_i eps_i Delta_i / s_i                               (central differences)

For a return that is quadratic in theta, R(mu + d) - R(mu - d) = 2 grad J(mu)^T d exactly,
so Delta_i / s_i = grad J^T eps_i and E[w] = E[eps eps^T] grad J = Sigma grad J, the natural
gradient, whatever the scales s_i (they depend on eps_i only through a scalar); the pair
needs no baseline (the difference removes it). For other returns w estimates the natural
gradient of the return smoothed along each pair's own segment. 1 / s_i amplifies the return
noise, which Theta_kappa keeps bounded.

Step size. The KL divergence between N(mu, Sigma) and N(mu + dmu, Sigma) is
1/2 dmu^T Sigma^-1 dmu, so a trust region KL <= ``kl`` is the Sigma^-1-length
sqrt(2 kl) (pnac_ros.core.step_size's form for the search distribution): the step is the
normalised w of that length, times the learner's step scale (shrunk and grown by the
deployment tests, pnac_ros.core.deployment.Learner) and times the significance scale of
the sign-flip test on the pairs' contributions u_i = Sigma^-1 eps_i Delta_i / s_i
(pnac_ros.core.step_size.sign_flip_pvalue; no step when p >= ``significance``).

Near a face (``face_shrink`` < 1, off at 1). When the region's optimum lies on a face, the
band keeps the mean kappa c_j from it and every step ends projected. After such a step the
deviations of the gains in the faces the mean now presses on (the active rows of
Theta_kappa) are multiplied by face_shrink, down to ``sigma_floor`` of their start; c, the
band and G = Sigma^-1 follow, so the band widens and the mean can come closer (and its
steps, of Sigma^-1-length sqrt(2 kl), become finer along those gains). The mean stays where
it is (the wider band holds it); a new batch starts with the new Sigma, so each batch's
estimate is of one distribution.
"""

import math
from typing import Any

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.hit_and_run import chord
from pnac_ros.core.interior import InfeasibleRegionError
from pnac_ros.core.projection import Projector
from pnac_ros.core.step_size import sign_flip_pvalue, significance_scale, trust_length

__all__ = ['pair_estimate', 'pair_scale', 'ParameterSpacePNAC', 'region_sigma']


def pair_scale(A: FloatArray, b: FloatArray, mu: FloatArray, eps: FloatArray) -> float:
    """Return the largest s in [0, 1] with A (mu +- s eps) <= b (module docstring)."""
    slack = b - A @ mu
    if np.any(slack < 0.0):
        raise ValueError('mu is outside the region A theta <= b')
    reach = np.abs(A @ eps)
    bound = reach > 0.0
    if not np.any(bound):
        return 1.0
    # The float check below makes both ends exact members, whatever the rounding. Each
    # failed check shrinks s by a fraction ten times the last one (1e-12, 1e-11, ...,
    # then halves): a rounding miss costs a relative 1e-12, and a point on a face of a
    # thin region, where no s > 0 may pass in floats, ends at 0 within ~1,100 checks (a
    # fixed 1e-12 step once took ~1e12 of them).
    s, shrink = min(1.0, float(np.min(slack[bound] / reach[bound]))), 1e-12
    while s > 0.0 and not (np.all(A @ (mu + s * eps) <= b) and np.all(A @ (mu - s * eps) <= b)):
        s, shrink = (s * (1.0 - shrink) if s > 1e-300 else 0.0), min(0.5, shrink * 10.0)
    return s


def pair_estimate(eps: FloatArray, s: FloatArray, delta: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """
    Return (w, g): the natural gradient Sigma grad J estimated from N pairs, and its terms.

    eps (N, n) the draws, s (N,) their scales, delta (N,) the halved return differences
    (R+ - R-) / 2; g_i = eps_i delta_i / s_i, w = mean_i g_i (module docstring).
    """
    g = eps * (delta / s)[:, None]
    return g.mean(axis=0), g


def region_sigma(A: ArrayLike, b: ArrayLike, theta0: ArrayLike, fraction: float) -> FloatArray:
    """Return sigma_j = fraction x the region's chord through theta0 along gain j."""
    A, b, theta0 = (np.asarray(x, dtype=float) for x in (A, b, theta0))
    if not fraction > 0.0:
        raise ValueError(f'the search fraction must be > 0, got {fraction!r}')
    sigma = np.empty(len(theta0))
    for j in range(len(theta0)):
        d = np.zeros(len(theta0))
        d[j] = 1.0
        lo, hi = chord(A, b, theta0, d)
        sigma[j] = fraction * (hi - lo)
    if not np.all(sigma > 0.0):
        raise ValueError('the region has no width along gains '
                         f'{np.flatnonzero(sigma <= 0.0).tolist()} at the initial gains')
    return sigma


class ParameterSpacePNAC:
    """
    The parameter-space learner (module docstring); ask() a pair, tell() its two returns.

    Shapes: theta0 and sigma (n,), A (m, n), b (m,). Deterministic: the caller's generator
    draws the pairs.
    """

    def __init__(self, theta0: ArrayLike, A: ArrayLike, b: ArrayLike, sigma: ArrayLike,
                 kl: float = 0.5, pairs: int = 4, kappa: float = 1.0,
                 significance: float = 0.0, face_shrink: float = 1.0,
                 sigma_floor: float = 0.1) -> None:
        self.A, self.b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
        self.sigma = np.asarray(sigma, dtype=float)
        mu = np.asarray(theta0, dtype=float)
        if self.sigma.shape != mu.shape or not np.all(self.sigma > 0.0):
            raise ValueError(f'sigma must be {mu.shape} and > 0, got {self.sigma.tolist()}')
        if not np.all(self.A @ mu <= self.b):
            raise ValueError('theta0 is outside the safe region A theta <= b')
        if not (kl > 0.0 and int(pairs) >= 1 and kappa >= 0.0 and significance >= 0.0):
            raise ValueError('kl > 0, pairs >= 1, kappa >= 0 and significance >= 0 needed')
        if not (0.0 < face_shrink <= 1.0 and 0.0 < sigma_floor <= 1.0):
            raise ValueError('face_shrink and sigma_floor must be in (0, 1]')
        self.kl, self.pairs, self.significance = float(kl), int(pairs), float(significance)
        self.face_shrink, self.sigma_min = float(face_shrink), sigma_floor * self.sigma
        self.kappa = float(kappa)
        self._set_sigma(self.sigma)
        # the search starts kappa deviations inside: theta0 may lie on a face (a region
        # shrunk toward the initial gains does), where no pair has room along its normal
        self._mu = self.projector(mu, self.G)
        self.step_scale = 1.0
        self.batch: list[tuple[FloatArray, float, float]] = []   # (eps, s, Delta)
        self._pending: tuple[FloatArray, float] | None = None
        self.history: dict[str, list[Any]] = {'theta': [], 'status': [], 'pvalue': []}
        self.last_w: FloatArray | None = None

    def _set_sigma(self, sigma: FloatArray) -> None:
        """Take the deviations sigma: G = Sigma^-1, c and the band Theta_kappa."""
        self.sigma = np.asarray(sigma, dtype=float)
        self.G = np.diag(self.sigma ** -2.0)        # the Fisher of the mean: Sigma^-1
        self.c = np.sqrt((self.A ** 2) @ self.sigma ** 2)     # ||Sigma^(1/2) a_j||
        self.projector = self._band(self.c)

    def _narrow(self) -> None:
        """Shrink the deviations of the gains in the band's faces the mean is on."""
        slack = self.b - self.kappa * self.c - self.A @ self._mu
        active = slack <= 1e-7 * (1.0 + np.abs(self.b))   # on the face (solver tolerance)
        gains = np.any(self.A[active] != 0.0, axis=0)
        sigma = np.where(gains, np.maximum(self.sigma * self.face_shrink, self.sigma_min),
                         self.sigma)
        if not np.array_equal(sigma, self.sigma):
            self._set_sigma(sigma)

    def _band(self, c: FloatArray) -> Projector:
        """Return the projector onto Theta_kappa, halving kappa until it is not empty."""
        while True:
            try:
                projector = Projector(self.A, self.b - self.kappa * c)
                projector.interior          # raises when Theta_kappa is empty
                return projector
            except InfeasibleRegionError:
                if self.kappa < 1e-3:
                    raise
                self.kappa *= 0.5

    @property
    def theta(self) -> FloatArray:
        """Return the mean mu (a copy): the learner's iterate, the deployment's candidate."""
        return self._mu.copy()

    def ask(self, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """Draw the next pair; return (theta_plus, theta_minus), both inside the region."""
        eps = self.sigma * rng.standard_normal(len(self._mu))
        s = pair_scale(self.A, self.b, self._mu, eps)
        self._pending = (eps, s)
        return self._mu + s * eps, self._mu - s * eps

    def tell(self, r_plus: float, r_minus: float) -> str | None:
        """Take the returns of the pair asked last; at a batch's end step; its status."""
        if self._pending is None:
            raise RuntimeError('tell() without a pending ask()')
        eps, s = self._pending
        self._pending = None
        if s <= 0.0 or not (math.isfinite(r_plus) and math.isfinite(r_minus)):
            return None                     # no information along eps: the pair is dropped
        self.batch.append((eps, s, 0.5 * (r_plus - r_minus)))
        return self.update() if len(self.batch) >= self.pairs else None

    def update(self) -> str:
        """Step the mean from the batch: the projected natural step (module docstring)."""
        eps, s, delta = (np.array(x) for x in zip(*self.batch))
        self.batch = []
        w, g = pair_estimate(eps, s, delta)
        self.last_w = w
        p = sign_flip_pvalue(g @ self.G, self.G) if self.significance > 0.0 else 0.0
        scale = self.step_scale * significance_scale(p, self.significance)
        length = math.sqrt(float(w @ self.G @ w))
        if scale <= 0.0 or length <= 0.0:
            status = 'not_significant'
        else:
            y = self._mu + scale * trust_length(self.kl, 1.0) / length * w
            mu = self.projector(y, self.G)
            status = 'inside' if np.array_equal(mu, y) else 'projected'
            self._mu = mu
            if status == 'projected' and self.face_shrink < 1.0:
                self._narrow()
        for key, value in (('theta', self._mu.tolist()), ('status', status), ('pvalue', p)):
            self.history[key].append(value)
        return status

    def grow_steps(self, factor: float, ceiling: float = 1.0) -> float:
        """Multiply the step scale by factor >= 1, up to ceiling."""
        self.step_scale = min(ceiling, self.step_scale * factor)
        return self.step_scale

    def shrink_steps(self, factor: float) -> float:
        """Multiply the step scale by factor in (0, 1]."""
        self.step_scale *= factor
        return self.step_scale

    def set_theta(self, theta: ArrayLike) -> None:
        """
        Move the mean to theta's Sigma^-1-projection into Theta_kappa; the batch is dropped.

        theta must be a point of the region; inside Theta_kappa it is kept as it is. A
        restart from deployed gains on a face needs room for its pairs, as the start does.
        """
        self._restart(self.projector(self._member(theta), self.G))

    def _member(self, theta: ArrayLike) -> FloatArray:
        """Return theta as an array if it is a point of the region, else ValueError."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != self._mu.shape or not np.all(self.A @ theta <= self.b):
            raise ValueError('theta must be a point of the region A theta <= b')
        return theta

    def _restart(self, mu: FloatArray) -> None:
        self._mu, self.batch, self._pending = mu.copy(), [], None

    def state_dict(self) -> State:
        """Return what a restart needs: the mean, the step scale, the batch, the pair asked."""
        pending = None if self._pending is None else [self._pending[0].tolist(),
                                                      self._pending[1]]
        return {'mu': self._mu.tolist(), 'step_scale': self.step_scale,
                'sigma': self.sigma.tolist(), 'kappa': self.kappa,
                'batch': [[eps.tolist(), s, d] for eps, s, d in self.batch],
                'pending': pending}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore state_dict()'s output (one without ``pending`` or ``sigma``: none)."""
        if state.get('sigma') is not None:
            sigma = np.asarray(state['sigma'], dtype=float)
            if sigma.shape != self.sigma.shape or not np.all(sigma > 0.0):
                raise ValueError(f'sigma must be {self.sigma.shape} and > 0')
            self.kappa = float(state['kappa'])
            self._set_sigma(sigma)
        self._restart(self._member(state['mu']))     # exactly as saved
        self.step_scale = float(state['step_scale'])
        self.batch = [(np.asarray(e, dtype=float), float(s), float(d))
                      for e, s, d in state['batch']]
        pending = state.get('pending')
        if pending is not None:
            self._pending = (np.asarray(pending[0], dtype=float), float(pending[1]))
