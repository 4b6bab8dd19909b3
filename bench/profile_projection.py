"""
Profile: where a projection call's time goes, against the 50x-of-cvxpy budget (not a test).

On bench_projection's fisher family (the product's case, n = 2, 12, 24; the same QPs and
timing: each call timed, cycling through the QPs, garbage collector off, median us/call)
it times a cached Projector (solver 'auto': DAQP) whole, then with its pieces taken out one
after another, each replaced by its answer computed beforehand for that QP:
  KKT check     pnac_ros.core.active_set.kkt_holds (the check of DAQP's claimed-exact answer)
  metric check  pnac_ros.core.projection.check_metric (G symmetric, finite, Cholesky)
  DAQP          the backend's solve: G y, daqp.solve and its answer's wrapping
What is left is the Python of the call and its exact slacks b - A y and b - A x. Beside
them, measured in the same run: daqp.solve alone, one small numpy call (G @ y) and cvxpy
(its default solver and CLARABEL, bench_projection.cvxpy_method), whose faster time / 50
is the budget of the issue's target at n = 2 and 12 (/ 25 at n = 24).
Usage: python bench/profile_projection.py [--repeats R] [--qps K] [--json]
(about 20 s on 2 cores with the defaults).
"""

import argparse
import json
from pathlib import Path
import sys

import daqp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_projection as bp  # noqa: E402,I100 - the benchmark next to this file
from pnac_ros.core import projection, Projector  # noqa: E402,I100

TARGETS = {2: 50.0, 12: 50.0, 24: 25.0}


def _us(call, A, b, qps, repeats):
    """Return the median us/call of call(y, G) over the QPs (bench_projection's timing)."""
    return bp.measure(call, A, b, qps, repeats)[0]['us_per_call']


def pieces(n, repeats, k, seed):
    """Return the whole call's time and its pieces' (us) at size n, and the problem."""
    A, b, qps = bp.fisher_family(n, k, np.random.default_rng([seed, n, len('fisher')]))
    P = Projector(A, b)
    solver = P._backend(P.solver)
    answers = {id(y): solver.solve(y, G) for G, y in qps}
    out = {'whole': _us(P, A, b, qps, repeats)}
    kkt, metric, solve = projection.kkt_holds, projection.check_metric, solver.solve
    try:
        projection.kkt_holds = lambda *args: True      # every answer here passes it
        out['without KKT check'] = _us(P, A, b, qps, repeats)
        projection.check_metric = lambda G, n: G
        out['without metric check'] = _us(P, A, b, qps, repeats)
        solver.solve = lambda y, G, tight=False: answers[id(y)]
        out['without DAQP'] = _us(P, A, b, qps, repeats)
    finally:
        projection.kkt_holds, projection.check_metric, solver.solve = kkt, metric, solve
    parts = {'KKT check': out['whole'] - out['without KKT check'],
             'metric check': out['without KKT check'] - out['without metric check'],
             'DAQP (G y, solve, answer)': out['without metric check'] - out['without DAQP'],
             'the rest (Python, slacks)': out['without DAQP']}
    return out['whole'], parts, (A, b, qps, solver)


def profile(n, repeats, k, seed):
    """Return the profile of one size: the whole call, its pieces, the references (us)."""
    whole, parts, (A, b, qps, solver) = pieces(n, repeats, k, seed)
    lower = np.full(len(b), -np.inf)

    def alone(y, G):
        return daqp.solve(G, -(G @ y), solver.A, solver.b_solve, lower)[0]
    refs = {'daqp.solve alone': _us(alone, A, b, qps, repeats),
            'one numpy call (G @ y)': _us(lambda y, G: G @ y, A, b, qps, repeats)}
    for name in ('default', 'CLARABEL'):
        refs[f'cvxpy {name}'] = _us(bp.cvxpy_method(A, b, name), A, b, qps, repeats // 4 + 1)
    cvxpy = min(v for key, v in refs.items() if key.startswith('cvxpy'))
    return {'n': n, 'rows': len(b), 'whole_us': whole, 'pieces_us': parts,
            'references_us': refs, 'target': TARGETS.get(n),
            'budget_us': None if n not in TARGETS else cvxpy / TARGETS[n]}


def table(rows):
    """Format the profiles as text."""
    lines = []
    for r in rows:
        budget = ('no target at this size' if r['target'] is None else
                  f'budget {r["budget_us"]:.1f} us (faster cvxpy / {r["target"]:.0f})')
        lines.append(f'n = {r["n"]} ({r["rows"]} rows): whole call {r["whole_us"]:.1f} us; '
                     + budget)
        for key, v in list(r['pieces_us'].items()) + list(r['references_us'].items()):
            lines.append(f'  {key:<28}{v:>8.1f} us')
    return '\n'.join(lines)


def main(argv=None):
    """Run the profile; print a table (or JSON) and return 0."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--repeats', type=int, default=20, help='passes over the QPs (20)')
    parser.add_argument('--qps', type=int, default=25, help='QPs per size (25)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--sizes', default='2,12,24')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.qps < bp.WARMUP:
        parser.error(f'need --repeats >= 1 and --qps >= {bp.WARMUP}')
    rows = [profile(int(n), args.repeats, args.qps, args.seed)
            for n in args.sizes.split(',')]
    print(json.dumps(rows, indent=2) if args.json else table(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
