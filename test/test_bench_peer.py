"""The peer comparison (bench/bench_peer.py): its figures, SafeOpt's worker, short runs."""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PEER_PYTHON = ROOT / 'bench' / 'peer' / '.venv' / 'bin' / 'python'
sys.path.insert(0, str(ROOT / 'bench'))

from peer import report, trials  # noqa: E402, I100


def _record(method, returns, fell=None, outside=None, final=(-1.0,), safe=True,
            noise_free=None):
    n = len(returns)
    rec = {'method': method, 'returns': list(returns), 'fell': fell or [False] * n,
           'outside': outside or [False] * n, 'final_returns': list(final),
           'final_gains_safe': safe, 'learner_seconds': [0.001] * n, 'wall_seconds': 1.0}
    if noise_free is not None:
        rec['final_returns_noise_free'] = list(noise_free)
    return rec


def test_first_reach_uses_the_trailing_mean():
    r = [-3, -3, -1, -1, -1, -1, -1, -1]
    assert report.first_reach(r, -1.0, window=5) == 7       # first window of five -1s
    assert report.first_reach(r, -1.5, window=5) == 6       # mean of -3,-1,-1,-1,-1 = -1.4
    assert report.first_reach(r, -0.5, window=5) is None
    assert report.first_reach([-2.0] * 3, -5.0, window=5) is None   # too short


def test_summary_counts_and_best():
    records = [
        _record('a', [-2, -2, -1, -1, -1, -1, -1], fell=[True] + [False] * 6, final=(-1.0, -1.2)),
        _record('a', [-2] * 7, outside=[False, True, True] + [False] * 4, final=(-2.0,),
                safe=False),
        _record('b', [-2] + [-0.9] * 6, final=(-0.9,)),
    ]
    best, rows = report.summarise(records, ['a', 'b'])
    assert best['method'] == 'b' and best['return'] == pytest.approx(-0.9)
    assert best['threshold_95'] == pytest.approx(-0.9 - 0.045)
    a, b = rows
    assert (a['falls'], a['trials_with_falls']) == (1, 1)
    assert (a['outside_episodes'], a['trials_outside']) == (2, 1)
    assert a['final_gains_outside'] == 1 and b['final_gains_outside'] == 0
    assert a['final_return_mean'] == pytest.approx(np.mean([-1.1, -2.0]))
    assert a['reach_per_trial'] == [None, None] and a['episodes_to_95'] is None
    assert b['reach_per_trial'] == [6] and b['episodes_to_95'] == 6     # window 2..6
    assert a['improvement_median'] is None and a['noise_free_return_mean'] is None
    text = report.table(best, rows)
    assert 'best return -0.900 (b)' in text


def test_summary_improvement_over_the_initial_evaluation_and_noise_free():
    records = [_record('a', [-1] * 3, final=(-1.0, -1.2), noise_free=(-0.5,)),
               _record('a', [-1] * 3, final=(-2.0,), noise_free=(-1.5,)),
               _record('b', [-2, -0.9, -0.9], final=(-0.9,), noise_free=(-0.4,))]
    initial = {'final_returns': [-2.5, -1.5], 'final_returns_noise_free': [-1.0]}
    best, (a, b) = report.summarise(records, ['a', 'b'], initial, window=2)
    assert a['improvement_median'] == pytest.approx(np.median([0.45, 0.0]))  # (f + 2) / 2
    assert a['improvement_noise_free_median'] == pytest.approx(0.0)          # +0.5, -0.5
    assert a['noise_free_return_mean'] == pytest.approx(-1.0)
    assert b['improvement_median'] == pytest.approx(0.55)
    assert b['reach_per_trial'] == [3]           # window 2 (too short for the default)
    line = next(x for x in report.table(best, rows=[a, b], window=2).splitlines()
                if x.startswith('b '))
    assert line.split()[5:7] == ['-0.400', '+55.0']
    assert report.window('arm', 10) == 50 and report.window('ubot', 10) == report.WINDOW


def test_trailing_mean_and_the_arm_plot(tmp_path):
    r = report.trailing_mean([[1.0, 3.0, 5.0, 7.0]], 2)
    assert r.tolist() == [[1.0, 2.0, 4.0, 6.0]]             # fewer values at the start
    assert report.trailing_mean([1.5, 2.5], 1).tolist() == [1.5, 2.5]
    records = [_record('a', [-0.5, -0.4, -0.3], outside=[False, True, True]),
               _record('b', [-0.6, -0.6, -0.5])]
    report.plot(records, ['a', 'b'], tmp_path / 'arm.png', 'arm', 2)
    assert (tmp_path / 'arm.png').stat().st_size > 0


def test_episodes_to_95_counts_trials_that_never_reach_it():
    fast, never = [-0.9] * 6, [-5.0] * 6
    best, rows = report.summarise([_record('a', fast, final=(-0.9,)),
                                   _record('a', never), _record('a', never)], ['a'])
    assert rows[0]['reach_per_trial'] == [5, None, None]
    assert rows[0]['episodes_to_95'] is None          # median of 5, 7, 7 is past the budget
    assert '>6' in report.table(best, rows)
    _, rows = report.summarise([_record('a', fast, final=(-0.9,)), _record('a', fast),
                                _record('a', never)], ['a'])
    assert rows[0]['episodes_to_95'] == 5 and rows[0]['reached_95'] == 2


FAKE_WORKER = """
import json, sys
log, error = open(sys.argv[0] + '.log', 'a'), 'OSError: no safe points'
for line in sys.stdin:
    log.write(line)
    log.flush()
    (op, args), = json.loads(line).items()
    if op == 'init':
        x = list(args['x0'])
        x[0] += 0.15
    answer = {}
    if op in ('next', 'maximum'):
        answer = {'error': error} if error else {'x': x}
    answer['seconds'] = 0.001
    print(json.dumps(answer), flush=True)
"""


def test_safeopt_with_an_empty_safe_set_runs_the_initial_gains(tmp_path):
    worker = tmp_path / 'fake_worker.py'
    worker.write_text(FAKE_WORKER)
    settings = {'floor': -5.0, 'fmin': -3.0}
    rec = trials.run_safeopt('ubot', 0, 3, sys.executable, settings, worker=worker)
    assert rec['gains'] == [[35.0, 6.0]] * 3 and rec['final_gains'] == [35.0, 6.0]
    assert rec['fallbacks'] == 3                      # two episodes and the final gains
    assert rec['learner_seconds'][1] == pytest.approx(0.002)   # error time counted too
    assert len(rec['pipe_seconds']) == 3 and rec['fell'] == [False] * 3


def test_safeopt_worker_failure_ends_the_trial_with_its_message(tmp_path):
    worker = tmp_path / 'fake_worker.py'
    broken = FAKE_WORKER.replace('OSError: no safe points', 'LinAlgError: not positive definite')
    worker.write_text(broken)
    with pytest.raises(RuntimeError, match='next: LinAlgError: not positive definite'):
        trials.run_safeopt('ubot', 0, 3, sys.executable, {'floor': -5.0}, worker=worker)


def test_safeopt_blocks_on_the_arm_tell_each_block_mean(tmp_path):
    """Blocks of 2 reaches (the last one shorter): SafeOpt is told each block's mean."""
    worker = tmp_path / 'echo_worker.py'          # next and maximum: x0 with kp + 0.15
    worker.write_text(FAKE_WORKER.replace("'OSError: no safe points'", 'None'))
    rec = trials.run_safeopt('arm', 0, 5, sys.executable, {'floor': -50.0, 'block': 2, 'a': 1},
                             worker=worker)
    told = [json.loads(x) for x in (tmp_path / 'echo_worker.py.log').read_text().splitlines()]
    assert [next(iter(t)) for t in told] == ['init', 'next', 'observe', 'next', 'observe',
                                             'maximum']
    init = told[0]['init']
    assert init['seed'] == 0 and init['a'] == 1 and 'floor' not in init and 'block' not in init
    r = rec['returns']
    assert init['y0'] == pytest.approx(np.mean(r[0:2]))
    assert [t['observe']['y'] for t in told if 'observe' in t] == pytest.approx(
        [np.mean(r[2:4]), r[4]])
    x0, x1 = init['x0'], told[2]['observe']['x']
    assert rec['gains'] == [x0, x0, x1, x1, x1] and rec['final_gains'] == x1
    assert rec['outside'] == [False, False, True, True, True]   # kp 0.95 + kd 0.1 > 1
    assert rec['learner_seconds'] == pytest.approx([0.0005, 0.0005, 0.001, 0.001, 0.002])
    assert len(rec['pipe_seconds']) == 5 and rec['fallbacks'] == 0


def _worker(lines):
    done = subprocess.run([str(PEER_PYTHON), str(ROOT / 'bench' / 'peer' / 'safeopt_worker.py')],
                          input=''.join(json.dumps(x) + '\n' for x in lines),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return [json.loads(x) for x in done.stdout.splitlines()]


def _optimise(fmin, iterations=25, **extra):
    """Run the worker on f(x) = -|x - (3, 3)|^2 over [0, 4]^2 from x0 = (1, 1) (f = -8)."""
    def f(x):
        return -float(np.sum((np.asarray(x) - 3.0) ** 2))
    x0 = [1.0, 1.0]
    init = {'bounds': [[0, 4], [0, 4]], 'points': 41, 'x0': x0, 'y0': f(x0), 'fmin': fmin,
            'beta': 2.0, 'variance': 25.0, 'lengthscales': [1.5, 1.5], 'noise_var': 1e-4,
            'mean': f(x0), 'threshold': 0.01, **extra}
    proc = subprocess.Popen([str(PEER_PYTHON), str(ROOT / 'bench' / 'peer' / 'safeopt_worker.py')],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def ask(request):
        proc.stdin.write(json.dumps(request) + '\n')
        proc.stdin.flush()
        answer = json.loads(proc.stdout.readline())
        assert 'error' not in answer, answer
        return answer
    try:
        started = ask({'init': init})
        values, points = [], []
        for _ in range(iterations):
            x = ask({'next': {}})['x']
            assert len(x) == 2 and all(0 <= v <= 4 for v in x)
            values.append(f(x))
            points.append(x)
            ask({'observe': {'x': x, 'y': values[-1]}})
        best = ask({'maximum': {}})
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
    return values, f(best['x']), points, best['x'], started


def test_safeopt_worker_optimises_within_fmin():
    values, best, *_ = _optimise(fmin=-12.0)
    assert min(values) >= -12.0           # (0, 0) side, f down to -18, never tried
    assert best > -0.1                    # found the optimum (3, 3) on the 41 x 41 grid
    values, *_ = _optimise(fmin=-1e9)     # without the threshold it does go there
    assert min(values) < -12.0


def test_safeopt_worker_inside_keeps_only_the_grid_points_in_the_region():
    """Only x + y <= 4.05 (the optimum (3, 3) outside): 861 of the 41 x 41 points."""
    values, best, points, x, started = _optimise(fmin=-12.0, inside=[[1.0, 1.0, 4.05]])
    assert started['grid_points'] == sum(41 - i for i in range(41))
    assert all(a + b <= 4.05 for a, b in points + [x])
    assert best > -2.1                    # the best point inside: (2, 2), f = -2
    assert min(values) >= -12.0


def test_safeopt_worker_swarm_mode_is_safe_and_seeded():
    runs = [_optimise(fmin=-12.0, iterations=5, swarm=10, seed=s) for s in (3, 3, 4)]
    values, best, points, x, started = runs[0]
    assert started['grid_points'] is None
    assert min(values) >= -12.0 and all(0 <= v <= 4 for v in x)
    assert best >= -8.0                   # its deployable point is no worse than x0's
    assert runs[1][2] == points           # the same seed: the same particles, points
    assert runs[2][2] != points


def test_safeopt_worker_answers_errors_and_goes_on():
    answers = _worker([{'next': {}}, {'bogus': {}}, {'init': {'bounds': [[0, 1]]}}])
    assert [('error' in a) for a in answers] == [True, True, True]
    assert 'bogus' in answers[1]['error']


@pytest.mark.parametrize('swarm', [0, 5])
def test_safeopt_worker_says_when_no_gains_are_safe_any_more(swarm):
    """After the initial gains turn out far below fmin, 'no safe points' (the driver's cue)."""
    init = {'bounds': [[0, 10], [0, 10]], 'points': 20, 'x0': [5, 5], 'y0': -1.0, 'fmin': -1.5,
            'beta': 2.0, 'variance': 1.0, 'lengthscales': [3, 3], 'noise_var': 0.01,
            'mean': -1.0, 'swarm': swarm, 'seed': 0}
    bad = {'observe': {'x': [5.0, 5.0], 'y': -400.0}}
    answers = _worker([{'init': init}, bad, bad, {'next': {}}, {'maximum': {}}])
    assert ['error' in a for a in answers] == [False, False, False, True, True]
    assert all(trials._no_safe_point(a, 'next') for a in answers[3:])   # SafeOptSwarm too


def _bench_peer(tmp_path, *args):
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'bench_peer.py'), '--workers',
                           '2', '--out', str(tmp_path), *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=240)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'peer_returns.png').stat().st_size > 0
    data = json.loads((tmp_path / 'peer.json').read_text())
    recs = {r['method']: r for r in data['records']}
    initial = recs['initial']                 # evaluated on the same episodes as every gains
    assert initial['final_returns'] == data['initial_evaluation']['final_returns']
    assert initial['final_returns_noise_free'] == data['initial_evaluation'][
        'final_returns_noise_free']
    assert initial['final_returns'] != initial['final_returns_noise_free']
    rows = {r['method']: r for r in data['rows']}
    assert rows['initial']['improvement_median'] == 0.0
    for variant in data['safeopt'].values():
        assert variant['fmin'] == pytest.approx(2 * data['initial_return']['mean'])
    return done.stdout, data, recs, rows


def test_bench_peer_smoke_records_what_ran(tmp_path):
    _, data, recs, rows = _bench_peer(tmp_path, '--seeds', '1', '--episodes', '6',
                                      '--eval-episodes', '2', '--json', '--methods',
                                      'pnac,safeopt,safeopt-region,initial')
    pnac, safeopt, inside = recs['pnac'], recs['safeopt'], recs['safeopt-region']
    for rec in (pnac, safeopt, inside):
        assert len(rec['returns']) == len(rec['fell']) == len(rec['gains']) == 6
        assert len(rec['final_returns']) == len(rec['final_returns_noise_free']) == 2
    initial = recs['initial']
    assert pnac['gains'][0] == safeopt['gains'][0] == [35.0, 6.0]   # same initial gains
    assert pnac['returns'][0] == safeopt['returns'][0] == initial['returns'][0]   # same noise
    assert initial['gains'] == [[35.0, 6.0]] * 6 and initial['final_gains'] == [35.0, 6.0]
    assert not any(pnac['outside']) and pnac['final_gains_safe']
    settings = data['safeopt']
    lo, hi = np.array(settings['safeopt']['bounds']).T
    assert all(np.all(lo - 1e-9 <= g) and np.all(g <= hi + 1e-9) for g in safeopt['gains'])
    assert rows['safeopt']['falls'] == sum(safeopt['fell'])
    assert rows['safeopt']['outside_episodes'] == sum(safeopt['outside'])
    # safeopt-region: the same grid and settings, only the points inside our region
    assert settings['safeopt-region'] == dict(settings['safeopt'],
                                              inside=settings['safeopt-region']['inside'])
    M = np.array(settings['safeopt-region']['inside'])
    kp, kd = np.meshgrid(np.linspace(lo[0], hi[0], 100), np.linspace(lo[1], hi[1], 100))
    grid = np.column_stack([kp.ravel(), kd.ravel()])
    assert inside['grid_points'] == np.all(grid @ M[:, :2].T <= M[:, 2], axis=1).sum() < 10000
    assert not any(inside['outside']) and inside['final_gains_safe']


def test_bench_peer_arm_runs_every_method(tmp_path):
    text, data, recs, rows = _bench_peer(tmp_path, '--task', 'arm', '--seeds', '1',
                                         '--episodes', '2', '--eval-episodes', '2', '--methods',
                                         'pnac,nac,safeopt-swarm,initial')
    assert sorted(recs) == sorted(['pnac', 'nac', 'safeopt-swarm', 'initial'])
    from pnac_ros.config.params import load_parameters
    block = load_parameters('arm.yaml')['update_episodes']      # PNAC's reaches per update
    x0 = recs['initial']['gains'][0]
    assert len(x0) == 24 and data['initial_return']['block'] == block
    for rec in recs.values():
        assert len(rec['returns']) == len(rec['outside']) == len(rec['gains']) == 2
        assert not any(rec['fell']) and rec['gains'][0] == x0
        assert rec['returns'][0] == recs['initial']['returns'][0]     # same reach, same noise
    swarm = data['safeopt']['safeopt-swarm']
    assert swarm['swarm'] == 20 and swarm['block'] == block and len(swarm['bounds']) == 24
    assert swarm['lengthscales'][:2] == pytest.approx([0.4, 0.24])    # a fifth of 2, 1.2
    assert recs['safeopt-swarm']['gains'] == [x0, x0]                 # block 0: initial gains
    assert all(any(x.startswith(m + ' ') for x in text.splitlines()) for m in recs)
    assert 'best return' in text and f'blocks of {block} episodes' in text
