"""`make bench`'s driver (bench/run_all.py): the table holds the benchmarks' own ratios."""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))

import run_all  # noqa: E402, I100


def test_parse_json_skips_log_lines_before_and_text_after():
    text = 'pybullet build time\n[INFO] [1.0] [node]: hello\n{"a": [1,\n 2]}\nbye\n'
    assert run_all.parse_json(text, 'x') == {'a': [1, 2]}
    with pytest.raises(RuntimeError, match='x printed no JSON'):
        run_all.parse_json('[INFO] only logs\n', 'x')


def _run_all(out, only):
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'run_all.py'), '--quick',
                           '--only', only, '--out', str(out)], capture_output=True, text=True,
                          cwd=ROOT, timeout=240)
    assert done.returncode == 0, done.stderr
    return done.stdout, json.loads(out.read_text())


def test_run_all_table_rows_are_the_benchmarks_own_ratios(tmp_path):
    out = tmp_path / 'results.json'
    first_text, first = _run_all(out, 'inprocess,bag')
    bag = first['benchmarks']['bag']
    rows = {(r['group'], r['name']): r for r in first['rows']}
    assert rows[('bag', 'writer / raw mcap writer')]['ratio'] == bag['writer_vs_raw']
    for task in first['benchmarks']['inprocess']:
        row = rows[('in-process', f'{task["task"]} steps/s')]
        assert row['ratio'] == pytest.approx(task['steps_per_second'] / task['target'])
        assert row['met'] == (task['steps_per_second'] >= task['target'])
    assert first['quick'] is True and set(first['seconds']) == {'inprocess', 'bag'}
    assert first['failed'] == {}
    assert 'writer / raw mcap writer' in first_text
    # a second run keeps the first as results.previous.json and shows its ratios
    second_text, second = _run_all(out, 'bag')
    assert json.loads((tmp_path / 'results.previous.json').read_text()) == first
    line = next(x for x in second_text.splitlines() if 'writer / raw mcap writer' in x)
    assert f'{bag["writer_vs_raw"]:.3g}' in line.split()


def test_run_all_rejects_an_unknown_benchmark(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'run_all.py'), '--only',
                           'nosuch', '--out', str(tmp_path / 'r.json')], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2 and 'nosuch' in done.stderr
    assert not (tmp_path / 'r.json').exists()


@pytest.mark.timeout(240)
def test_the_learning_sweep_ranks_settings_from_their_evaluation(tmp_path):
    spec = tmp_path / 'tiny.json'
    spec.write_text(json.dumps({
        'task': 'ubot', 'episodes': 3, 'at': '2',
        'base': {'critic': 'npg', 'warmup_episodes': 0, 'actor_alpha_tau': 0.0},
        'grid': [{'actor_alpha': [1e-9, 0.2]}]}))
    out = tmp_path / 'sweep.json'
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'sweep_learning.py'),
                           str(spec), '--trials', '2', '--eval-episodes', '2', '--out', str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=200)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    rows = {r['settings']['actor_alpha']: r for r in result['rows']}
    assert set(rows) == {1e-9, 0.2}
    frozen = rows[1e-9]['evaluation']['noise']
    assert frozen['final']['median_relative'] == pytest.approx(0.0, abs=1e-6)   # no movement
    assert set(frozen) == {'2', 'final', 'deployed'}
    assert frozen['final']['median_fraction'] is not None
    scores = [r['score'] for r in result['rows']]
    assert scores == sorted(scores, reverse=True)              # ranked best first
    assert 'ubot: 2 settings x 2 trials x 3 episodes' in done.stdout


@pytest.mark.timeout(240)
def test_the_reference_search_finds_the_best_grid_point_inside_the_region(tmp_path):
    out = tmp_path / 'ref.json'
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'reference_optimum.py'),
                           '--coarse', '4', '--episodes', '1', '--fine', '2',
                           '--fine-episodes', '1', '--out', str(out)], capture_output=True,
                          text=True, cwd=ROOT, timeout=200)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    from pnac_ros.config.regions import load_safe_region
    region, _ = load_safe_region('ubot_safe_region.yaml')
    for stage in ('coarse', 'fine'):
        best = result[stage]
        assert region.contains(best['best'])
        assert all(best['best_return'] >= value for _, value in best['runners_up'])
    assert 'reference:\n  gains: {kp: ' in done.stdout


def test_the_latency_summary_counts_missed_periods_and_leaves_the_warm_up_out():
    import bench_latency
    ms = 1_000_000                                      # ns
    states = {(0, -1): 0, (0, 1): 10 * ms, (0, 2): 20 * ms, (0, 3): 30 * ms,
              (0, 4): 34 * ms, (0, 5): 44 * ms, (0, 6): 54 * ms, (1, 0): 60 * ms}
    answers = {(0, -1): 500 * ms,                       # the warm-up's slow answer
               (0, 1): 11 * ms, (0, 2): 21 * ms,
               (0, 3): 35 * ms,                         # after state 4, which came late
               (0, 5): 56 * ms,                         # after state 6: a slow answer
               (0, 6): 55 * ms, (1, 0): 61 * ms}        # (0, 4) is never answered
    s = bench_latency.summarise(states, answers, rate=100.0)
    assert s['states'] == 7 and s['answered'] == 6 and s['unanswered'] == 1
    assert s['missed_periods'] == 2 and s['missed_after_a_late_state'] == 1
    assert s['answers_slower_than_a_period'] == 1       # 12 ms against a 10 ms period
    assert s['max_ms'] == pytest.approx(12.0)
    assert s['missed_at'] == [(0, 3, 5.0, 4.0), (0, 5, 12.0, 10.0)]


def test_the_latency_blocks_alternate_and_pool_without_joining_blocks():
    import bench_latency
    assert bench_latency.block_orders(('echo', 'graph'), 4) == [
        ['echo', 'graph'], ['graph', 'echo'], ['echo', 'graph'], ['graph', 'echo']]
    assert bench_latency.block_orders(('echo', 'open', 'graph'), 2) == [
        ['echo', 'open', 'graph'], ['graph', 'open', 'echo']]
    ms = 1_000_000
    # block 0: a 1 ms and a 3 ms answer; block 1 starts at time 0 again (its own process),
    # with one 2 ms answer: its state comes "before" block 0's last answer, which must not
    # count as a missed period, since the blocks are not one stream
    first = ({(0, 0): 0, (0, 1): 10 * ms}, {(0, 0): 1 * ms, (0, 1): 13 * ms}, {'scheduling': 'x'})
    second = ({(0, 0): 0}, {(0, 0): 2 * ms}, {'scheduling': 'x'})
    s = bench_latency.pool([first, second], rate=100.0)
    assert s['states'] == 3 and s['answered'] == 3 and s['missed_periods'] == 0
    assert s['max_ms'] == pytest.approx(3.0)
    assert s['block_p99_ms'] == [pytest.approx(2.98), pytest.approx(2.0)]
    assert s['block_missed'] == [0, 0] and s['scheduling'] == 'x'
    late = ({(0, 0): 0, (0, 1): 10 * ms}, {(0, 0): 11 * ms, (0, 1): 11.5 * ms},
            {'scheduling': 'x'})
    s = bench_latency.pool([first, late], rate=100.0)
    assert s['missed_periods'] == 1 and s['block_missed'] == [0, 1]
    assert s['missed_at'] == [(1, 0, 0, 11.0, 10.0)]


def test_the_projection_profile_times_its_pieces_and_puts_the_projector_back():
    import profile_projection           # its cvxpy references need the bench requirements
    from pnac_ros.core import active_set, projection
    whole, parts, _ = profile_projection.pieces(2, repeats=1, k=3, seed=0)
    assert set(parts) == {'KKT check', 'metric check', 'DAQP (G y, solve, answer)',
                          'the rest (Python, slacks)'}
    assert whole > 0 and parts['the rest (Python, slacks)'] > 0
    # the pieces it took out are the product's own again: a projection still checks G
    assert projection.kkt_holds is active_set.kkt_holds
    with pytest.raises(projection.ProjectionError, match='not symmetric'):
        projection.Projector(np.eye(2), np.ones(2))(np.full(2, 2.0), [[1.0, 0.5], [0.0, 1.0]])


@pytest.mark.parametrize('seed', [5, 6, 7])
def test_the_dense_projection_family_draws_again_along_an_unbounded_direction(seed):
    import bench_projection
    # With these seeds the 6-row region at n = 2 is unbounded along a drawn direction, which
    # has no exit step (the family used to fail there with an empty minimum).
    A, b, qps = bench_projection.dense_family(2, 25, np.random.default_rng([seed, 2, 5]))
    assert len(qps) == 25
    assert all(not np.all(A @ y <= b) and np.isfinite(y).all() for _, y in qps)
