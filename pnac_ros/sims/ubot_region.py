"""
`pnac safe-region ubot`: derive, certify and check in simulation the uBot safe region.

1. Polygon (design_polygon): five rows over (kp, kd), vertices on the boundary of the
   R_DESIGN-stable set of the sampled, delayed linear model (pnac_ros.sims.ubot_linear).
2. Certificate (ubot_linear.certify): every closed-loop pole inside |z| < R_CERT for both
   the exact ZOH model and pybullet's semi-implicit Euler step (edge theorem, plus dense
   boundary and interior grids); the Euler model is checked against finite differences of
   the simulator's own step map.
3. Simulation: a grid inside the polygon (and its vertices), several seeded 20 s episodes
   each under the arm disturbance with the task's exploration noise: no fall allowed.  Bands
   of points outside each row show how many nearby unsafe gains fall.  The same inside
   episodes give the return landscape (a coarse grid search for the return-optimal gains).
"""

from concurrent.futures import ProcessPoolExecutor
import json
import multiprocessing
from pathlib import Path
import textwrap

import numpy as np

__all__ = ['INITIAL_GAINS', 'R_CERT', 'R_DESIGN', 'add_arguments', 'derive_ubot_region',
           'design_polygon', 'run', 'run_command', 'yaml_text']

R_CERT = 0.97          # certified pole radius: every mode decays by >= 3 % per 10 ms step
R_DESIGN = 0.96        # the polygon's vertices lie on this radius: 0.01 of margin
LEAN_FRACTION = 1 / 3  # steady lean at the largest arm offset <= 1/3 of the fall angle
INITIAL_GAINS = (35.0, 6.0)   # soft, well damped: inside, far from the optimum
BANDS = (0.05, 0.1, 0.2, 0.4)   # outside points: the polygon scaled by 1 + band
SHIPPED = 'ubot_safe_region.yaml'   # its reference optimum is kept when writing
_ENV = {}


def design_polygon(params, r_design=R_DESIGN, lean_fraction=LEAN_FRACTION):
    """
    Return (A, b, labels) of the conservative polygon over (kp, kd).

    kp >= the lean bound (rounded up): the steady lean at the largest arm offset is at most
    lean_fraction of the fall angle.  kp <= torque_limit / (fall_angle / 4): the actuator
    stays linear for pitch within a quarter of the fall angle.  The damping row is the chord
    of the lower boundary of the r_design-stable set between these kp (that boundary is
    convex), the sluggish row the chord of its upper boundary from kp_lo to where it meets
    the top row kd <= its height at kp_hi.  Rows are rounded inwards.
    """
    from pnac_ros.sims.ubot_linear import kd_interval, lean_bound
    kp_lo = float(np.ceil(lean_bound(lean_fraction, params)))
    kp_hi = float(np.floor(params.torque_limit / (params.fall_angle / 4)))
    lo_left, hi_left = kd_interval(kp_lo, r_design, params)
    lo_right, hi_right = kd_interval(kp_hi, r_design, params)
    top = float(np.floor(hi_right * 10) / 10)
    a, z = kp_lo, kp_hi                     # bisect for the kp where the upper boundary
    for _ in range(40):                     # (concave) first reaches the top row
        mid = 0.5 * (a + z)
        a, z = (a, mid) if kd_interval(mid, r_design, params)[1] >= top else (mid, z)
    kp_top = z
    rows = [([-1.0, 0.0], -kp_lo, f'kp >= {kp_lo:g} (lean)'),
            ([1.0, 0.0], kp_hi, f'kp <= {kp_hi:g} (actuator)'),
            ([0.0, 1.0], top, f'kd <= {top:g} (top)')]
    for (p, q), sign, name in [(((kp_lo, lo_left), (kp_hi, lo_right)), -1.0, 'damping'),
                               (((kp_lo, hi_left), (kp_top, top)), 1.0, 'sluggish')]:
        slope = np.round((q[1] - p[1]) / (q[0] - p[0]), 4)
        a = np.array([-sign * slope, sign])            # sign * (kd - slope kp) <= c
        c = float(np.floor(min(a @ p, a @ q) * 1000) / 1000)
        rel = '>=' if sign < 0 else '<='
        rows.append((list(a), c, f'kd {rel} {slope:g} kp {sign * c:+g} ({name})'))
    A, b, labels = zip(*rows)
    return np.array(A), np.array(b), list(labels)


def _episode(job):
    """Run one episode of the Gaussian PD policy; return (return, fell, peak |pitch|)."""
    from pnac_ros.sims.ubot import UBOT_TASK, UBotBalanceEnv
    kp, kd, seed, sigma, params = job
    env = _ENV.get(params)
    if env is None:
        env = _ENV[params] = UBotBalanceEnv(params=params)
    noise = np.random.default_rng([seed, 7]).normal(0.0, sigma, env.params.steps)
    obs, _ = env.reset(seed=seed)
    total, peak, info = 0.0, 0.0, {'fell': False}
    for k in range(env.params.steps):
        e = UBOT_TASK.features(obs)
        obs, reward, term, trunc, info = env.step((kp * e[0] + kd * e[1] + noise[k],))
        total, peak = total + reward, max(peak, abs(obs[0]))
        if term or trunc:
            break
    return total, bool(info['fell']), peak


def _pool(workers):
    """
    Return a pool of `workers` spawned processes for the simulation episodes.

    Spawned, not forked: a forked worker inherits the caller's threads and signal handlers
    (with rclpy's SIGTERM handler inherited, a worker outlived the pool's terminate() and
    hung it); a worker that dies raises BrokenProcessPool instead of leaving map() waiting.
    """
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn'))


def _simulate(points, seeds, sigma, workers, params):
    jobs = [(float(kp), float(kd), s, sigma, params) for kp, kd in points for s in seeds]
    if workers > 1:
        with _pool(workers) as pool:
            res = list(pool.map(_episode, jobs, chunksize=4))
    else:
        res = [_episode(j) for j in jobs]
        while _ENV:
            _ENV.popitem()[1].close()
    return np.array(res, dtype=float).reshape(len(points), len(seeds), 3)


def _points(A, b, V, n):
    """Return the grid points strictly inside the polygon plus its vertices (nudged in)."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    g = np.stack(np.meshgrid(*[np.linspace(lo[i], hi[i], n) for i in (0, 1)]), -1)
    g = g.reshape(-1, 2)
    g = g[np.all(g @ A.T < b, axis=1)]
    return np.vstack([g, V + 1e-3 * (V.mean(axis=0) - V)])


def _outside(A, b, V, per_edge):
    """Return (points, band, row): edge points scaled by 1 + band about the centroid."""
    c = V.mean(axis=0)
    pts, band, row = [], [], []
    for i in range(len(b)):
        on = V[np.abs(V @ A[i] - b[i]) < 1e-6 * (1 + abs(b[i]))]
        for j, d in enumerate(BANDS):
            for t in (np.arange(per_edge) + 0.5) / per_edge:
                x = c + (1 + d) * (on[0] + t * (on[1] - on[0]) - c)
                if np.all(x > 0):
                    pts.append(x), band.append(j), row.append(i)
    return np.array(pts), np.array(band), np.array(row)


def _step_map_error(params):
    """Return max |F_fd - F_euler|, |G_fd - G_euler| (finite differences of pybullet)."""
    from pnac_ros.sims.ubot import UBotBalanceEnv
    from pnac_ros.sims.ubot_linear import discrete_model
    env, h = UBotBalanceEnv(params=params), 1e-6
    keys = ('pitch', 'arm', 'pitch_rate', 'arm_rate', 'torque')

    def step(x):
        env.reset(seed=0, options=dict(zip(keys, x), disturbance=False))
        obs = env.step((0.0,))[0]
        return np.array([obs[0], obs[3], obs[1], obs[4]])

    cols = [(step(h * e) - step(-h * e)) / (2 * h) for e in np.eye(5)]
    env.close()
    F, G = discrete_model(params, 'euler')
    fd = np.column_stack(cols)
    return float(np.abs(fd[:, :4] - F).max()), float(np.abs(fd[:, 4] - G).max())


def _optimum(points, returns, A, b, V):
    best = int(np.argmax(returns))
    x = points[best]
    scale = V.max(axis=0) - V.min(axis=0)
    dist = (b - A @ x) / np.linalg.norm(A, axis=1)
    norm = (b - A @ x) / np.linalg.norm(A * scale, axis=1)
    i = int(np.argmin(norm))
    return {'gains': x.tolist(), 'mean_return': float(returns[best]),
            'nearest_row': i, 'distance': float(dist[i]), 'distance_normalised': float(norm[i])}


def derive_ubot_region(params=None, quick=False, workers=2, seeds=None):
    """Derive, certify and simulation-check the region; return every figure in a dict."""
    from pnac_ros.sims.ubot import UBOT, UBOT_TASK
    from pnac_ros.sims.ubot_linear import certify
    params = params or UBOT
    A, b, labels = design_polygon(params, R_DESIGN, LEAN_FRACTION)
    cert = certify(A, b, R_CERT, params)
    V = np.array(cert['vertices'])
    seeds = list(range(seeds or (2 if quick else 5)))
    theta0 = np.array(INITIAL_GAINS)
    inside = np.vstack([_points(A, b, V, 6 if quick else 12), theta0])
    sim_in = _simulate(inside, seeds, UBOT_TASK.sigma, workers, params)
    out_pts, band, row = _outside(A, b, V, 2 if quick else 4)
    sim_out = _simulate(out_pts, seeds, UBOT_TASK.sigma, workers, params)
    fell_out = sim_out[:, :, 1].any(axis=1)
    return {
        'rows': [{'a': a.tolist(), 'b': float(c), 'label': s} for a, c, s in zip(A, b, labels)],
        'certificate': cert, 'step_map_error': _step_map_error(params),
        'inside': {'points': len(inside), 'episodes': int(sim_in[:, :, 1].size),
                   'falls': int(sim_in[:, :, 1].sum()),
                   'peak_pitch': float(sim_in[:, :, 2].max()), 'fall_angle': params.fall_angle,
                   'worst_mean_return': float(sim_in[:, :, 0].mean(axis=1).min())},
        'outside': [{'row': labels[i], 'band': BANDS[j],
                     'points': int(np.sum((row == i) & (band == j))),
                     'points_falling': int(np.sum(fell_out & (row == i) & (band == j)))}
                    for i in range(len(b)) for j in range(len(BANDS))],
        'optimum': _optimum(inside, sim_in[:, :, 0].mean(axis=1), A, b, V),
        'initial_gains': theta0.tolist(),
        'initial_mean_return': float(sim_in[-1, :, 0].mean()),
        'seeds': len(seeds), 'sigma': UBOT_TASK.sigma, 'quick': quick}


def _figures(d):
    c, i, o = d['certificate'], d['inside'], d['optimum']
    radii = ', '.join(f'{m} {v["boundary"]:.4f}' for m, v in c['models'].items())
    lines = [f'certificate (edge theorem, ZOH and Euler models): '
             f'{"certified" if c["certified"] else "NOT certified"}: every pole inside '
             f'|z| < {c["r"]}; largest radius on the polygon {radii}',
             f'pybullet step map vs Euler model: max error {d["step_map_error"][0]:.1e}',
             f'simulation, {d["seeds"]} seeded 20 s episodes per point, exploration sigma '
             f'{d["sigma"]} N m: {i["points"]} points inside, {i["falls"]} falls in '
             f'{i["episodes"]} episodes, peak |pitch| {i["peak_pitch"]:.3f} rad (fall at '
             f'{i["fall_angle"]})',
             'outside (edge points scaled by 1 + band about the centroid): falling / points']
    for row in dict.fromkeys(x['row'] for x in d['outside']):
        cells = [f'{x["band"]:.2f}: {x["points_falling"]}/{x["points"]}'
                 for x in d['outside'] if x['row'] == row]
        lines.append(f'  {row:34s} ' + '  '.join(cells))
    lines.append(f'return-optimal gains on the grid: kp {o["gains"][0]:.1f}, kd '
                 f'{o["gains"][1]:.2f} (mean return {o["mean_return"]:.3f}), '
                 f'{o["distance"]:.2f} from row "{d["rows"][o["nearest_row"]]["label"]}"')
    lines.append(f'initial gains kp {d["initial_gains"][0]:g}, kd {d["initial_gains"][1]:g}: '
                 f'mean return {d["initial_mean_return"]:.3f}')
    return lines


def yaml_text(d, command='pnac safe-region ubot --write config/ubot_safe_region.yaml',
              reference=None, reference_noise_free=None):
    """
    Return the region as safe-region YAML, its figures in a header comment.

    ``reference``, ``reference_noise_free`` (gains, note): the reference optima to carry,
    with and without the exploration noise (bench/reference_optimum.py finds them; the
    derivation does not), each written only if the polygon contains it.
    """
    head = ['uBot balancing: safe PD gains on body pitch (kp N m/rad, kd N m s/rad).',
            f'Produced by `{command}`',
            '(pnac_ros/sims/ubot_region.py, pnac_ros/sims/ubot_linear.py).']
    out = [f'# {x}' for x in head + _figures(d)] + [
        'safe_region:', '  description: >-',
        '    Conservative polygon inside the set of (kp, kd) whose sampled, one-step-delayed',
        f'    closed loop has every pole inside |z| < {R_CERT}.',
        '  gains: [kp, kd]', '  constraints:']
    for row in d['rows']:
        a, c = row['a'], row['b']
        terms = ', '.join(f'{g}: {v:g}' for g, v in zip(('kp', 'kd'), a) if v != 0)
        out.append(f"    - {{row: {{{terms}}}, upper: {c:g}, label: '{row['label']}'}}")
    kp0, kd0 = d['initial_gains']
    out.append(f'  initial_gains: {{kp: {kp0:g}, kd: {kd0:g}}}')
    for key, ref in (('reference', reference), ('reference_noise_free', reference_noise_free)):
        if ref is not None and ref[0] is not None and all(
                float(np.dot(row['a'], ref[0])) <= row['b'] for row in d['rows']):
            (kp, kd), note = ref
            out += [f'  {key}:', f'    gains: {{kp: {kp:g}, kd: {kd:g}}}', '    note: >-']
            out += [f'      {line}' for line in textwrap.wrap(note, 84)]
    return '\n'.join(out) + '\n'


def add_arguments(parser):
    """Add the command's options to an argparse parser."""
    from pnac_ros.config.command_line import positive_int
    parser.add_argument('task', choices=('ubot',),
                        help='the task whose region is derived (the arm region is designed '
                             'by hand: see config/arm_safe_region.yaml)')
    parser.add_argument('--quick', action='store_true',
                        help='fewer simulation points and seeds (a few seconds)')
    parser.add_argument('--write', metavar='PATH', help='write the YAML at PATH')
    parser.add_argument('--force', action='store_true',
                        help='with --write: replace PATH if it exists')
    parser.add_argument('--workers', type=positive_int, default=2,
                        help='simulation processes (default 2)')
    parser.add_argument('--seeds', type=positive_int, default=None,
                        help='episodes per gain point (default 5, quick 2)')
    parser.add_argument('--json', action='store_true', help='print every figure as JSON')


def run(args):
    """Derive and check the region, print it, optionally write the YAML; 0 if safe."""
    from pnac_ros.config.command_line import CommandError
    if args.write and Path(args.write).exists() and not args.force:
        raise CommandError(f'{args.write} exists; add --force to replace it')
    d = derive_ubot_region(quick=args.quick, workers=args.workers, seeds=args.seeds)
    if args.json:
        print(json.dumps(d, indent=1))
    else:
        print('polygon A [kp, kd] <= b:')
        for row in d['rows']:
            print(f'  {row["a"][0]:+8.4f} kp {row["a"][1]:+8.4f} kd <= {row["b"]:+9.3f}'
                  f'   {row["label"]}')
        print('\n'.join(_figures(d)))
    if args.write:
        from pnac_ros.config.regions import load_reference
        Path(args.write).write_text(yaml_text(
            d, reference=load_reference(SHIPPED),
            reference_noise_free=load_reference(SHIPPED, noise_free=True)))
        print(f'wrote {args.write}')
    return 0 if d['certificate']['certified'] and d['inside']['falls'] == 0 else 1


run_command = run
