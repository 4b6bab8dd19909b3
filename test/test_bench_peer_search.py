"""The peer comparison's random search, its table fields and the Panda's SafeOptSwarm."""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
from pnac_ros.config.regions import load_safe_region
from pnac_ros.core import NACAgent
from pnac_ros.core.deployment import paired_bounds
from pnac_ros.core.param_space import ParameterSpacePNAC
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))

from peer import random_search, report, trials  # noqa: E402, I100
from peer.settings import region_box  # noqa: E402


def _check_search(task, rec, episodes, pairs):
    """Check the budget, the region and the certificate of a random-search record."""
    region, theta0 = load_safe_region(f'{task}_safe_region.yaml')
    n = episodes - 2 * pairs
    assert rec['budget'] == {'judged_points': n, 'pairs': pairs,
                             'certification_episodes': 2 * pairs, 'plant_episodes': episodes}
    assert len(rec['returns']) == len(rec['gains']) == len(rec['fell']) == n
    assert rec['plant_episodes'] == n + 2 * pairs == episodes
    points = np.array(rec['gains'])
    assert np.all(points @ region.A.T <= region.b)          # every judged point inside
    assert len(np.unique(points, axis=0)) == n and not any(rec['outside'])
    best = int(np.argmax(rec['returns']))
    assert rec['candidate_index'] == best and rec['candidate_gains'] == rec['gains'][best]
    cert, = rec['deployments']
    assert cert['at_episode'] == episodes and cert['episodes'] == pairs
    assert len(cert['candidate_returns']) == len(cert['deployed_returns']) == pairs
    d = np.subtract(cert['candidate_returns'], cert['deployed_returns'])
    _, _, lcb, _ = paired_bounds(d, cert['delta'])
    assert cert['lower_bound'] == pytest.approx(lcb) and cert['deployed'] == (lcb > 0)
    assert rec['deployed_gains'] == (rec['candidate_gains'] if cert['deployed']
                                     else list(theta0))
    assert cert['incumbent'] == list(theta0) and cert['candidate'] == rec['candidate_gains']
    return points


def test_random_search_on_the_ubot_budget_region_and_certificate():
    rec = random_search.run_random_search('ubot', 0, 9, pairs=2)
    points = _check_search('ubot', rec, 9, 2)
    # point 0 ran the trial's episode 0: the reset seed and noise every method's episode 0 has
    run = trials.Trial(trials.params('ubot'), 0)
    try:
        run.agent = trials.FixedGains(points[0])
        assert run.episode(0)[0] == rec['returns'][0]
    finally:
        run.close()
    again = random_search.run_random_search('ubot', 0, 9, pairs=2)
    assert again['gains'] == rec['gains']                       # seeded per trial
    assert random_search.run_random_search('ubot', 1, 9, pairs=2)['gains'] != rec['gains']


def test_the_split_of_the_budget():
    assert random_search.split(100) == (80, 10) and random_search.split(7) == (3, 2)
    assert random_search.split(200, 30) == (140, 30)
    for episodes, pairs in ((4, None), (10, 1), (10, 5)):
        with pytest.raises(ValueError, match='certification pairs'):
            random_search.split(episodes, pairs)


def test_the_learner_clock_times_the_agent_and_restores_it():
    def methods():
        return {(cls, name): cls.__dict__[name]
                for cls, names in trials.LearnerClock.NAMES for name in names}
    saved = methods()
    assert {cls for cls, _ in saved} == {NACAgent, ParameterSpacePNAC}
    for algorithm in ('pnac', 'pnac-ps'):
        rec = trials.run_ours('ubot', algorithm, 0, 2)
        assert methods() == saved
        assert len(rec['learner_seconds']) == len(rec['returns']) == 2
        assert all(s > 0 for s in rec['learner_seconds'])


def _rec(method, final, deployments=None, plant=10):
    rec = {'method': method, 'returns': [-1.0] * plant, 'fell': [False] * plant,
           'outside': [False] * plant, 'final_returns': [final], 'final_gains_safe': True,
           'learner_seconds': [0.0] * plant, 'wall_seconds': 1.0, 'plant_episodes': plant}
    if deployments is not None:
        rec['deployments'] = [{'deployed': ok, 'at_episode': at} for ok, at in deployments]
        rec['deployed_gains'] = [1.0]
    return rec


def test_table_worst_worse_and_episodes_to_a_certified_improvement():
    initial = {'final_returns': [-2.0]}
    recs = [_rec('a', -1.0, [(False, 4), (True, 7)]), _rec('a', -2.5, [(False, 10)]),
            _rec('a', -2.0, []), _rec('b', -1.5)]
    _, rows = report.summarise(recs, ['a', 'b'], initial)
    a, b = rows
    assert a['improvement_per_trial'] == [0.5, -0.25, 0.0]
    assert a['improvement_worst'] == -0.25 and a['trials_worse'] == 1
    assert a['certified_per_trial'] == [7, None, None] and a['certified_trials'] == 1
    assert a['certified_median'] is None          # median 11 > the 10 plant episodes
    assert b['certified_trials'] is None and b['trials_worse'] == 0
    _, rows = report.summarise(recs[:1] * 2 + recs[1:2], ['a'], initial)
    assert rows[0]['certified_median'] == 7
    text = report.table(*report.summarise(recs, ['a', 'b'], initial))
    assert '>10 (1)' in text and 'deployed gains of b: the final gains' in text


def _bench_peer(tmp_path, *args):
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / 'bench_peer.py'), *args,
                           '--workers', '2', '--out', str(tmp_path), '--json'],
                          capture_output=True, text=True, cwd=ROOT, timeout=240)
    assert done.returncode == 0, done.stderr
    return json.loads((tmp_path / 'peer.json').read_text())


def test_bench_peer_two_joint_random_search_and_the_table(tmp_path):
    data = _bench_peer(tmp_path, '--task', 'two_joint', '--seeds', '2', '--episodes', '9',
                       '--rs-pairs', '3', '--eval-episodes', '2', '--methods',
                       'pnac,random-search,initial')
    rows = {r['method']: r for r in data['rows']}
    base = np.mean(data['initial_evaluation']['final_returns'])
    _, theta0 = load_safe_region('two_joint_safe_region.yaml')
    for rec in data['records']:
        assert rec.get('plant_episodes', len(rec['returns'])) == 9    # the same budget
        deployed = trials.deployed_gains(rec)
        if rec['method'] == 'random-search':
            _check_search('two_joint', rec, 9, 3)
            assert rec['final_gains_safe']
        row = rows[rec['method']]
        rel = (np.mean(rec['final_returns']) - base) / abs(base)
        assert rel == pytest.approx(row['improvement_per_trial'][rec['trial']])
        assert (rel == 0.0) == (deployed == list(theta0))     # the initial gains: exactly 0
    for row in rows.values():
        rel = row['improvement_per_trial']
        assert row['improvement_worst'] == min(rel) and row['trials_worse'] == sum(
            x < 0 for x in rel)
        assert {'improvement_median', 'certified_median', 'certified_trials'} <= set(row)
    search = [r for r in data['records'] if r['method'] == 'random-search']
    assert rows['random-search']['certified_trials'] == sum(
        r['deployments'][0]['deployed'] for r in search)
    assert rows['initial']['improvement_median'] == 0.0


def test_bench_peer_a_task_file_with_pnac_ps_beside_the_random_search(tmp_path):
    task = ROOT / 'config' / 'two_joint_task.yaml'          # a task file given by path
    data = _bench_peer(tmp_path, '--task-file', str(task), '--seeds', '1', '--episodes', '9',
                       '--rs-pairs', '3', '--eval-episodes', '2', '--methods',
                       'pnac-ps,random-search')
    assert data['task'] == str(task)
    region, theta0 = load_safe_region('two_joint_safe_region.yaml')
    recs = {r['method']: r for r in data['records']}
    ps = recs['pnac-ps']
    assert ps['plant_episodes'] <= 9 and ps['final_gains_safe']
    assert all(region.contains(g) for g in ps['gains'])         # the perturbed gains too
    assert len(ps['search_sigma']) == len(theta0) and len(ps['iterates']) == len(ps['gains'])
    _check_search('two_joint', recs['random-search'], 9, 3)    # the task file's region


def test_bench_peer_panda_safeopt_swarm_on_its_14_gains(tmp_path):
    data = _bench_peer(tmp_path, '--task', 'panda', '--seeds', '1', '--episodes', '2',
                       '--eval-episodes', '1', '--methods', 'safeopt-swarm,initial')
    recs = {r['method']: r for r in data['records']}
    swarm = data['safeopt']['safeopt-swarm']
    assert len(swarm['bounds']) == 14 and swarm['swarm'] == 20
    assert swarm['block'] == data['initial_return']['block'] == 1     # PNAC: every episode
    region, x0 = load_safe_region('panda_safe_region.yaml')
    assert swarm['bounds'] == region_box(region)
    rec = recs['safeopt-swarm']
    assert rec['gains'][0] == list(x0) and len(rec['returns']) == 2
    lo, hi = np.array(swarm['bounds']).T
    assert np.all(lo - 1e-9 <= rec['gains'][1]) and np.all(rec['gains'][1] <= hi + 1e-9)
