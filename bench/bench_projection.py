"""
Benchmark: pnac_ros's G-norm projection against cvxpy on the same QPs (not a test).

Each QP is  min_x (y - x)^T G (y - x)  subject to  A x <= b,  with y outside the region.

Families (n = 2, 12, 24 gains by default):
  fisher  the product's own case: n/2 l1 pair limits |g_i| + |g_j| <= 1 (four rows each) and
          box limits -0.8 <= g_i <= 0.9 (rows = 4 n); G a Fisher-like estimate
          G = (1 - mu)^T beta I + sum_t mu (1 - mu)^(T-1-t) psi_t psi_t^T (paper section 9;
          beta = mu = 0.05, T = 5 n correlated Gaussian psi_t); y = theta + s w with theta
          uniform in [-0.4, 0.45]^n (inside), w = G^-1 g a natural-gradient direction for a
          random g, and s 1.5-4 times the step that reaches the boundary.
  dense   random dense polytopes: m = 3 n rows, b = A c + U(0.5, 1.5) around an interior
          point c; G = Q diag(exp U(log 1e-2, log 1e2)) Q^T; y = c plus 2-5 times the step
          along a random direction that reaches the boundary (a direction along which the
          region is unbounded is drawn again).
Every family and size has one region and K different (G, y) pairs.

What is compared
  Projector   one pnac_ros Projector per region (solver 'auto': DAQP at these sizes), called
              on each QP in turn (answers verified exactly feasible).
  project()   the plain function as a user calls it, on the region's same arrays every call:
              it reuses the Projector it made for them at the first call, after checking
              that their contents are unchanged (pnac_ros.core.plain_projection).
  project() new region  the plain function on copies of A and b made before each call: a
              new Projector every call, the region's checks included (DAQP needs no
              setup; no target, shown for the cost of a region seen for the first time).
  Projector osqp  the same with solver 'osqp' (workspace cached and warm-started).
  cvxpy       one Parameter problem per region, compiled once: the objective
              0.5 ||L^T x||^2 - q^T x with Parameters L = chol(G) and q = G y (DPP; it equals
              0.5 (y-x)^T G (y-x) up to a constant).  quad_form(x, P) with P a Parameter is
              not DPP, and G changes every call, so it is not used.  Solved with cvxpy's
              default solver and with whichever of OSQP and CLARABEL that is not (solver
              defaults, warm start on).  A call includes setting L and q and reading x.value; ours
              includes its input checks.

Timing: for each method, 3 warm-up calls (excluded), then R repeats (--repeats, 20)
cycling through the K QPs (--qps, 25); each call timed with perf_counter_ns, garbage
collector off; the median us/call is reported.  Feasibility record of each method over all
its timed answers: how many have any row with A x > b in floating point (no tolerance), and
the largest A x - b.  "max |dx|" is the largest 2-norm distance between the cvxpy answer and
ours (that row's method) to one QP in one pass; "obj +" is the largest relative excess of cvxpy's
objective (y-x)^T G (y-x) over ours (negative: cvxpy's answer was closer to y, which only an
infeasible or a better point can be; DAQP's answers here lie ~1e-13 inside the region, its
back-off, pnac_ros.core.qp_solvers.back_off, so down to about -1e-12 is that).
Usage: python bench/bench_projection.py [--repeats R] [--qps K] [--json] [--out FILE]
(about 25 s on 2 cores with the defaults).
With --json the results are printed as JSON (no table), and also written to --out FILE if
given (`make bench` collects them into bench/results.json, see bench/run_all.py).
"""

import argparse
import gc
import json
import os
from pathlib import Path
import platform
import sys
import time

import numpy as np
import osqp

try:
    from pnac_ros.core import project, Projector, SafeRegionBuilder
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pnac_ros.core import project, Projector, SafeRegionBuilder

SIZES = (2, 12, 24)
WARMUP = 3


def _exit_step(A, b, x, d):
    """Largest t with A (x + t d) <= b (x strictly inside, region bounded along d)."""
    Ad = A @ d
    return float(np.min((b - A @ x)[Ad > 0] / Ad[Ad > 0]))


def fisher_family(n, k, rng):
    """Build the product's case: l1 pairs plus a box, Fisher-like G, natural steps."""
    names = [f'g{i}' for i in range(n)]
    builder = SafeRegionBuilder(names)
    for i in range(0, n, 2):
        builder.l1_pair(names[i], names[i + 1], 1.0)
    for name in names:
        builder.bounds(name, -0.8, 0.9)
    region = builder.build(source='bench')
    A, b = region.A, region.b
    M = rng.normal(size=(n, n))
    cov = M @ M.T / n + 0.1 * np.eye(n)
    qps = []
    for _ in range(k):
        G, mu = 0.05 * np.eye(n), 0.05
        for psi in rng.multivariate_normal(np.zeros(n), cov, size=5 * n):
            G = (1.0 - mu) * G + mu * np.outer(psi, psi)
        G = 0.5 * (G + G.T)
        theta = rng.uniform(-0.4, 0.45, size=n)      # |g_i| + |g_j| <= 0.9: inside
        w = np.linalg.solve(G, rng.normal(size=n))
        qps.append((G, theta + rng.uniform(1.5, 4.0) * _exit_step(A, b, theta, w) * w))
    return A, b, qps


def dense_family(n, k, rng):
    """Build a random dense polytope (3 n rows) around an interior point, random SPD G."""
    A = rng.normal(size=(3 * n, n))
    c = rng.normal(size=n)
    b = A @ c + rng.uniform(0.5, 1.5, size=3 * n)
    qps = []
    for _ in range(k):
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        G = (Q * np.exp(rng.uniform(np.log(1e-2), np.log(1e2), size=n))) @ Q.T
        d = rng.normal(size=n)
        while not np.any(A @ d > 0):    # the region is unbounded along d: no exit, redraw
            d = rng.normal(size=n)
        qps.append((0.5 * (G + G.T), c + rng.uniform(2.0, 5.0) * _exit_step(A, b, c, d) * d))
    return A, b, qps


def _distance(x, y, G):
    return float((y - x) @ G @ (y - x))


def cvxpy_method(A, b, solver):
    """One compiled Parameter problem for the region; returns call(y, G) -> x."""
    import cvxpy as cp      # here: the problem families need only numpy (bench's tests)
    n = A.shape[1]
    x, L, q = cp.Variable(n), cp.Parameter((n, n)), cp.Parameter(n)
    problem = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(L.T @ x) - q @ x), [A @ x <= b])
    assert problem.is_dpp()
    kwargs = {} if solver == 'default' else {'solver': solver}

    def call(y, G):
        L.value = np.linalg.cholesky(G)
        q.value = G @ y
        problem.solve(**kwargs)
        if x.value is None:
            raise RuntimeError(f'cvxpy ({solver}) returned no solution: {problem.status}')
        call.solver_name = problem.solver_stats.solver_name
        return np.array(x.value)
    return call


def _new_region(A, b):
    """Return call(y, G) -> project() onto copies of A and b made before the timed call."""
    copies = []

    def call(y, G):
        At, bt = copies.pop()
        return project(y, G, At, bt)
    call.prepare = lambda: copies.append((A.copy(), b.copy()))
    return call


def measure(call, A, b, qps, repeats):
    """Warm up, then time ``call`` over the QPs ``repeats`` times; also every answer."""
    prepare = getattr(call, 'prepare', lambda: None)     # untimed work before a call
    for i in range(WARMUP):
        prepare()
        call(qps[i % len(qps)][1], qps[i % len(qps)][0])
    times, answers, bad, worst = [], [], 0, -np.inf
    gc.collect()
    gc.disable()
    try:
        for _ in range(repeats):
            for G, y in qps:
                prepare()
                t0 = time.perf_counter_ns()
                xv = call(y, G)
                times.append(time.perf_counter_ns() - t0)
                excess = A @ xv - b
                bad += int(np.any(excess > 0))
                worst = max(worst, float(np.max(excess)))
                answers.append(xv)
    finally:
        gc.enable()
    return {'us_per_call': float(np.median(times)) / 1e3, 'calls': len(times),
            'infeasible': bad, 'max_violation': max(worst, 0.0)}, np.array(answers)


def run(repeats, k, seed):
    """All families and sizes; returns the list of result rows."""
    rows = []
    for family, make in (('fisher', fisher_family), ('dense', dense_family)):
        for n in SIZES:
            A, b, qps = make(n, k, np.random.default_rng([seed, n, len(family)]))
            assert all(not np.all(A @ y <= b) for _, y in qps), 'every y must be outside'
            projector = Projector(A, b)             # solver 'auto'
            ours = {'Projector': measure(projector, A, b, qps, repeats),
                    'project()': measure(lambda y, G: project(y, G, A, b), A, b, qps,
                                         repeats),
                    'project() new region': measure(_new_region(A, b), A, b, qps, repeats),
                    'Projector osqp': measure(Projector(A, b, solver='osqp'), A, b, qps,
                                              repeats)}
            theirs, default = {}, None
            for solver in ('default', 'OSQP', 'CLARABEL'):
                if solver == default:
                    continue                    # already measured as the default
                call = cvxpy_method(A, b, solver)
                stats, answers = measure(call, A, b, qps, repeats)
                if solver == 'default':
                    default = call.solver_name
                    theirs[f'cvxpy {default} (default)'] = (stats, answers)
                else:
                    theirs[f'cvxpy {solver}'] = (stats, answers)
            for ours_name, their_name in ([('Projector', t) for t in theirs]
                                          + [('project()', t) for t in theirs]
                                          + [('project() new region', next(iter(theirs)))]
                                          + [('Projector osqp', next(iter(theirs)))]):
                stats, answers = theirs[their_name]
                mine, ref = ours[ours_name]
                excess = [_distance(xc, y, G) / _distance(xo, y, G) - 1.0
                          for xc, xo, (G, y) in zip(answers, ref, qps * repeats)]
                rows.append({'family': family, 'n': n, 'rows': len(b), 'ours': ours_name,
                             'solver': 'osqp' if 'osqp' in ours_name else projector.solver,
                             'cvxpy': their_name, 'ours_stats': mine, 'cvxpy_stats': stats,
                             'ratio': stats['us_per_call'] / mine['us_per_call'],
                             'max_dx': float(np.max(np.linalg.norm(answers - ref, axis=1))),
                             'obj_excess_max': float(max(excess)),
                             'obj_excess_min': float(min(excess))})
    return rows


def table(rows):
    """Format the rows as a text table."""
    head = (f'{"family":<7}{"n":>3}{"rows":>5}  {"ours":<22}{"solver":<7}{"us/call":>9}  '
            f'{"cvxpy":<25}{"us/call":>9}{"ratio":>7}  {"ours infeas/max":>17}  '
            f'{"cvxpy infeas/max":>17}{"max |dx|":>10}{"obj +":>9}')
    lines = [head, '-' * len(head)]
    for r in rows:
        o, c = r['ours_stats'], r['cvxpy_stats']
        lines.append(
            f'{r["family"]:<7}{r["n"]:>3}{r["rows"]:>5}  {r["ours"]:<22}{r["solver"]:<7}'
            f'{o["us_per_call"]:>9.0f}  {r["cvxpy"]:<25}{c["us_per_call"]:>9.0f}'
            f'{r["ratio"]:>7.1f}  {o["infeasible"]:>6}/{o["calls"]:<3} {o["max_violation"]:>7.1e}'
            f'  {c["infeasible"]:>6}/{c["calls"]:<3} {c["max_violation"]:>7.1e}'
            f'{r["max_dx"]:>10.1e}{r["obj_excess_max"]:>9.0e}')
    return '\n'.join(lines)


def main(argv=None):
    """Run the benchmark; print a table (or JSON) and return 0."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--repeats', type=int, default=20, help='passes over the QPs (20)')
    parser.add_argument('--qps', type=int, default=25, help='QPs per family and size (25)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    parser.add_argument('--out', help='file the JSON is also written to with --json')
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.qps < WARMUP:
        parser.error(f'need --repeats >= 1 and --qps >= {WARMUP}')
    start = time.perf_counter()
    rows = run(args.repeats, args.qps, args.seed)
    import cvxpy
    env = {'python': platform.python_version(), 'numpy': np.__version__,
           'osqp': osqp.__version__, 'cvxpy': cvxpy.__version__, 'cpus': os.cpu_count(),
           'machine': platform.machine(), 'seconds': time.perf_counter() - start,
           'repeats': args.repeats, 'qps': args.qps, 'seed': args.seed, 'warmup': WARMUP}
    if args.json:
        text = json.dumps({'environment': env, 'results': rows}, indent=2)
        if args.out:
            Path(args.out).write_text(text + '\n')
        print(text)
    else:
        print(table(rows))
        print(f'median us/call over {args.repeats} x {args.qps} calls after {WARMUP} warm-up; '
              f'ratio = cvxpy / ours; {env["seconds"]:.0f} s total')
    return 0


if __name__ == '__main__':
    sys.exit(main())
