"""
SafeOpt as a process: one safeopt.SafeOpt optimiser driven over stdin/stdout (JSON lines).

Runs in the peer environment (bench/peer/.venv, bench/peer/requirements.txt), not in the
project's: safeopt 0.16 needs numpy < 2. bench/bench_peer.py starts one worker per trial,
runs the episodes itself and sends each result here. One request per line, one answer per
line:
  {"init": {"bounds": [[lo, hi], ...], "points": N, "x0": [...], "y0": Y, "fmin": F,
            "beta": B, "variance": V, "lengthscales": [...], "noise_var": S2,
            "mean": M, "threshold": T, "inside": [...], "swarm": S, "seed": R}}
                                                 -> {"seconds": s, "grid_points": G}
     (SafeOpt on the N x N grid of the box; with "inside" (A and b, rows [a | b]) only the
     grid points with A x <= b; with "swarm" > 0 SafeOptSwarm with that many particles
     per swarm over the box, no grid (G is then null); "seed" seeds numpy's global
     generator, which the swarm's particles draw from)
  {"next": {}}                                   -> {"x": [...], "seconds": s}
  {"observe": {"x": [...], "y": Y}}              -> {"seconds": s}
  {"maximum": {}}                                -> {"x": [...], "mean": m}
Every answer carries "seconds": the optimiser's own time for that request (GP update and
acquisition; pipe and JSON excluded). A failure answers {"error": "..."} and the worker
goes on; end of input ends it.
"""

import collections
import collections.abc
import json
import sys
import time

import numpy as np

# safeopt 0.16 (its last release, 2017) imports Sequence from collections (gone since
# Python 3.10) and uses numpy's np.float / np.bool (aliases of the builtins, gone since
# numpy 1.24); restore exactly what it expects before importing it.
collections.Sequence = collections.abc.Sequence
np.float, np.bool = float, bool

import GPy  # noqa: E402, I100
import safeopt  # noqa: E402


class Worker:
    """One SafeOpt optimiser: over a grid of the box `bounds`, or SafeOptSwarm over the box."""

    def __init__(self):
        self.opt = None

    def init(self, bounds, points, x0, y0, fmin, beta, variance, lengthscales, noise_var,
             mean, threshold=0.0, inside=None, swarm=0, seed=None):
        """Build the GP (Matern 3/2, fixed hyperparameters) from the initial safe point."""
        if seed is not None:
            np.random.seed(seed)
        kernel = GPy.kern.Matern32(input_dim=len(bounds), variance=variance,
                                   lengthscale=lengthscales, ARD=True)
        mean_function = GPy.mappings.Constant(len(bounds), 1, value=mean)
        gp = GPy.models.GPRegression(np.atleast_2d(x0), np.atleast_2d(y0), kernel,
                                     noise_var=noise_var, mean_function=mean_function)
        if swarm:
            self.opt = safeopt.SafeOptSwarm(gp, fmin=[fmin], bounds=bounds, beta=beta,
                                            threshold=threshold, swarm_size=int(swarm))
            return {'grid_points': None}
        grid = safeopt.linearly_spaced_combinations(bounds, points)
        if inside is not None:
            M = np.asarray(inside, dtype=float)
            grid = grid[np.all(grid @ M[:, :-1].T <= M[:, -1], axis=1)]
        self.opt = safeopt.SafeOpt(gp, grid, fmin=fmin, beta=beta, threshold=threshold)
        return {'grid_points': len(grid)}

    def suggest(self):
        """Return the next gains to evaluate (SafeOpt's expander/maximiser choice)."""
        return {'x': np.asarray(self.opt.optimize()).ravel().tolist()}

    def observe(self, x, y):
        """Add the measured return `y` of gains `x`."""
        self.opt.add_new_data_point(np.asarray(x, dtype=float), float(y))
        return {}

    def maximum(self):
        """
        Return the safe point with the best lower confidence bound and its mean.

        SafeOpt: get_maximum() over the grid's safe set. SafeOptSwarm, whose get_maximum()
        is the best noisy observation: its greedy swarm's best point (the best lower bound
        it can find inside its safe set), as SafeOpt's own choice of point to deploy.
        """
        if isinstance(self.opt, safeopt.SafeOptSwarm):
            x, _ = self.opt.get_new_query_point('greedy')
            mean, _ = self.opt.gps[0].predict(np.atleast_2d(x))
            return {'x': np.asarray(x).ravel().tolist(), 'mean': float(np.ravel(mean)[0])}
        found = self.opt.get_maximum()
        if found is None:
            raise LookupError('there are no safe points')
        x, mean = found
        return {'x': np.asarray(x).ravel().tolist(), 'mean': float(np.ravel(mean)[0])}


def main():
    """Answer requests until end of input (anything else printed goes to stderr)."""
    answers, sys.stdout = sys.stdout, sys.stderr
    worker = Worker()
    ops = {'init': worker.init, 'next': worker.suggest, 'observe': worker.observe,
           'maximum': worker.maximum}
    for line in sys.stdin:
        if not line.strip():
            continue
        start = time.perf_counter()
        try:
            (op, args), = json.loads(line).items()
            if op not in ops:
                raise ValueError(f'unknown request {op!r}')
            answer = ops[op](**args)
        except Exception as exc:  # noqa: B902 - reported to the driver, which stops the trial
            answer = {'error': f'{type(exc).__name__}: {exc}'}
        answer['seconds'] = time.perf_counter() - start
        answers.write(json.dumps(answer) + '\n')
        answers.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main())
