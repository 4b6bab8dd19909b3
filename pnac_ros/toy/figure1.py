"""
The Figure 1 problem of the paper (section 7): PSG, PNG and PNG-Euclid side by side.

Minimise f(x) = x^T A x + b^T x, A = diag(1, 0.01), b = (-0.2, -0.1), over
X = {x : ||x||_1 <= 1, x >= 0}, written as A_X x <= b_X with the four l1 rows
+-x1 +-x2 <= 1 and the two rows -x1 <= 0, -x2 <= 0 (a SafeRegion, as the product uses).

    grad f(x) = 2 A x + b,  Hessian 2 A,  unconstrained minimiser x_u = -(2A)^-1 b = (0.1, 5).

The three algorithms, each x_{k+1} = Pi^M(x_k - alpha d_k):
    PSG         d = grad f(x),          M = I   (Euclidean projection)
    PNG         d = G^-1 grad f(x),     M = G   (paper eq. 6)
    PNG-Euclid  d = G^-1 grad f(x),     M = I
Metric: G = A, as in the paper, so G^-1 grad f(x) = 2 (x - x_u).  The Hessian itself, 2A,
would halve that direction, which is the same as halving alpha; and the G-norm projection
argmin (y-x)^T G (y-x) is unchanged when G is multiplied by any positive number.  So the
choice between A and 2A only rescales the step size, never the projection.

Constrained optimum, by hand (KKT on the edge x1 + x2 = 1, the only row active there):
2 x1 - 0.2 + lam = 0, 0.02 x2 - 0.1 + lam = 0, x1 + x2 = 1 give
x* = (6/101, 95/101) = (0.0594..., 0.9405...) with multiplier lam = 8.2/101 > 0.

Defaults: start x0 = (0.8, 0.1) (inside X, far from x*, so the three paths separate),
step alpha = 0.1 (below 1/L = 0.5 for the gradient, L = 2 the largest Hessian eigenvalue; for
PNG each unconstrained step shrinks x - x_u by 1 - 2 alpha = 0.8), 1000 iterations.
"""

from dataclasses import dataclass
import math

import numpy as np

from pnac_ros.core import SafeRegionBuilder

__all__ = ['ALGORITHMS', 'B', 'H', 'ITERATIONS', 'METRIC', 'START', 'STEP', 'ToyRun',
           'objective', 'gradient', 'natural_gradient', 'optimum', 'region', 'run_algorithm',
           'run_all', 'summary']

H = np.diag([1.0, 0.01])            # the paper's A (called H here: A_X is the constraint matrix)
B = np.array([-0.2, -0.1])
METRIC = H                          # G = A, as in the paper
START = (0.8, 0.1)
STEP = 0.1
ITERATIONS = 1000
ALGORITHMS = ('PSG', 'PNG', 'PNG-Euclid')


def objective(x):
    """Return f(x) = x^T A x + b^T x."""
    x = np.asarray(x, dtype=float)
    return float(x @ H @ x + B @ x)


def gradient(x):
    """Return grad f(x) = 2 A x + b."""
    return 2.0 * H @ np.asarray(x, dtype=float) + B


def natural_gradient(x, G=METRIC):
    """Return G^-1 grad f(x) (= 2 (x - x_u) for G = A)."""
    return np.linalg.solve(G, gradient(x))


def optimum():
    """Return the constrained minimiser x* = (6/101, 95/101) (KKT conditions above)."""
    a1, a2 = np.diag(H)
    x1 = (2.0 * a2 + B[1] - B[0]) / (2.0 * (a1 + a2))   # min of f(t, 1 - t) over t
    return np.array([x1, 1.0 - x1])


def region():
    """Build X = {||x||_1 <= 1, x >= 0} as a SafeRegion (six rows A_X x <= b_X)."""
    builder = SafeRegionBuilder(['x1', 'x2']).l1_pair('x1', 'x2', 1.0)
    builder.bounds('x1', lower=0.0).bounds('x2', lower=0.0)
    return builder.build(source='Figure 1 region')


@dataclass(frozen=True)
class ToyRun:
    """
    One algorithm's trajectory: iterates x_0..x_N and the unprojected steps y_0..y_{N-1}.

    x_{k+1} = Pi(y_k); ``proposals[k]`` is y_k.
    """

    name: str
    iterates: np.ndarray
    proposals: np.ndarray

    @property
    def final(self):
        """Return the last iterate x_N."""
        return self.iterates[-1].copy()


def _check(x0, step, iterations, X):
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.shape != (2,) or not np.all(np.isfinite(x0)):
        raise ValueError(f'the start must be two finite numbers, got {x0.tolist()}')
    if not X.contains(x0):
        raise ValueError(f'the start {x0.tolist()} is outside the feasible set '
                         '(need x1, x2 >= 0 and x1 + x2 <= 1)')
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f'the step must be a finite number > 0, got {step!r}')
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise ValueError(f'iterations must be an integer >= 1, got {iterations!r}')
    return x0, float(step), int(iterations)


def run_algorithm(name, x0=START, step=STEP, iterations=ITERATIONS, X=None):
    """Run one of ALGORITHMS for ``iterations`` steps from x0; returns a ToyRun."""
    if name not in ALGORITHMS:
        raise ValueError(f'unknown algorithm {name!r}; choose from {ALGORITHMS}')
    X = region() if X is None else X
    x, step, iterations = _check(x0, step, iterations, X)
    natural = name != 'PSG'
    M = METRIC if name == 'PNG' else np.eye(2)
    xs, ys = [x], []
    for _ in range(iterations):
        d = natural_gradient(x) if natural else gradient(x)
        y = x - step * d
        x = X.project(y, M)
        xs.append(x)
        ys.append(y)
    return ToyRun(name, np.array(xs), np.array(ys))


def run_all(x0=START, step=STEP, iterations=ITERATIONS):
    """Run all three algorithms on one shared region; returns {name: ToyRun}."""
    X = region()
    return {name: run_algorithm(name, x0, step, iterations, X) for name in ALGORITHMS}


def summary(runs, x0=START, step=STEP, iterations=ITERATIONS):
    """JSON-ready results: final iterates by name, x*, and f and |x - x*| of each."""
    x_star = optimum()
    out = {name: run.final.tolist() for name, run in runs.items()}
    out['x_star'] = x_star.tolist()
    out['f'] = {name: objective(run.final) for name, run in runs.items()}
    out['f']['x_star'] = objective(x_star)
    out['distance'] = {name: float(np.linalg.norm(run.final - x_star))
                       for name, run in runs.items()}
    out.update(start=np.asarray(x0, dtype=float).tolist(), step=float(step),
               iterations=int(iterations), metric='G = A = diag(1, 0.01)')
    return out
