"""`pnac experiment`: short seeded runs whose JSON shows the safety properties."""

import json

from pnac_ros.cli import main
from pnac_ros.config.params import load_parameters
from pnac_ros.experiment.run import run_experiment, summarise
import pytest


@pytest.mark.timeout(240)
def test_ubot_experiment_json_pnac_is_safe(tmp_path, capsys):
    out = tmp_path / 'exp'
    rc = main(['experiment', 'ubot', '--algorithms', 'pnac,nac', '--trials', '2',
               '--episodes', '6', '--workers', '2', '--seed', '5', '--out', str(out),
               '--json', '--no-progress'])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    pnac = result['algorithms']['pnac']
    for key in ('falls', 'unsafe_episodes', 'mean_return_last_quarter', 'final_gains',
                'final_gains_safe', 'steps_per_second'):
        assert key in pnac and key in result['algorithms']['nac']
    assert pnac['falls'] == 0 and pnac['unsafe_episodes'] == 0
    assert pnac['final_gains_safe'] == [True, True]
    assert all(g != [35.0, 6.0] for g in pnac['final_gains'])     # it learned something
    assert pnac['steps_per_second'] > 0
    for name in ('results.json', 'summary.json', 'returns.png', 'gain_trace.png',
                 'final_returns.png'):
        assert (out / name).is_file()
    assert (out / 'returns.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    records = json.loads((out / 'results.json').read_text())['records']
    assert len(records) == 4 and all(len(r['returns']) == 6 for r in records)
    # Every episode ends with an actor step; the variants differ only in the projection:
    # here no nac step left the region (the uBot's optimum lies well inside), so pnac
    # never had to project and both walked the same gains with the same returns.
    by = {(r['algorithm'], r['trial']): r for r in records}
    for trial in (0, 1):
        nac, pn = by[('nac', trial)], by[('pnac', trial)]
        assert nac['statuses'] == ['unconstrained'] * 6 and not any(nac['outside'])
        assert pn['statuses'] == ['inside'] * 6
        assert pn['gains'] == nac['gains'] and pn['returns'] == nac['returns']
        assert len({tuple(g) for g in pn['gains']}) == 6          # each step moved the gains
    assert result['algorithms']['nac']['unsafe_episodes'] == 0


def test_same_seed_same_trials_and_algorithms_share_the_first_episode():
    params = load_parameters('ubot.yaml', overrides={'seed': 11})
    first = run_experiment(params, ['pnac', 'nac'], 1, 3, progress=False)
    again = run_experiment(params, ['pnac', 'nac'], 1, 3, progress=False)
    assert [r['returns'] for r in first] == [r['returns'] for r in again]
    assert [r['gains'] for r in first] == [r['gains'] for r in again]
    # Episode 0 runs the same initial gains with the same seeds for every algorithm.
    assert first[0]['returns'][0] == first[1]['returns'][0]
    summary = summarise(first)
    assert summary['pnac']['episodes'] == 3


def test_bad_parameter_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('learner:\n  ros__parameters:\n    actor_alfa: 1.0\n')
    rc = main(['experiment', 'ubot', '--params', str(bad), '--out', str(tmp_path / 'x')])
    assert rc == 1
    err = capsys.readouterr().err
    assert 'actor_alfa: unknown parameter' in err and str(bad) in err
    assert not (tmp_path / 'x').exists()


@pytest.mark.timeout(240)
def test_arm_experiment_json_projected_variants_are_safe(tmp_path, capsys):
    out = tmp_path / 'arm'
    rc = main(['experiment', 'arm', '--algorithms', 'nac,pnac,pnac-e', '--trials', '1',
               '--episodes', '15', '--seed', '2', '--out', str(out), '--json', '--no-progress'])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    records = {r['algorithm']: r for r in
               json.loads((out / 'results.json').read_text())['records']}
    for alg in ('pnac', 'pnac-e'):
        s = result['algorithms'][alg]
        assert s['unsafe_episodes'] == 0 and s['final_gains_safe'] == [True]
        assert 'falls' in s and len(s['final_gains'][0]) == 24
        moved = [x for x in records[alg]['statuses'] if x in ('inside', 'projected')]
        assert len(moved) == 3                  # 15 reaches, one step per 5: not trivial
        assert records[alg]['final_gains'] != records[alg]['gains'][0]
    assert 'projected' in records['pnac']['statuses']       # the projection was needed
    # ... because nac's first step already leaves the region, and it never comes back
    nac = records['nac']
    assert nac['statuses'] == ['unconstrained'] * 3
    assert nac['outside'] == [False] * 5 + [True] * 10
    assert result['algorithms']['nac']['unsafe_episodes'] == 10
    assert result['algorithms']['nac']['final_gains_safe'] == [False]
    assert (out / 'final_returns.png').is_file() and not (out / 'gain_trace.png').exists()


@pytest.mark.timeout(240)
def test_evaluation_on_held_out_seeds_reports_initial_final_and_reference(tmp_path, capsys):
    import numpy as np
    from pnac_ros.experiment.evaluate import evaluate_gains
    from pnac_ros.config.regions import load_reference, load_safe_region
    out = tmp_path / 'exp'
    rc = main(['experiment', 'ubot', '--algorithms', 'pnac', '--trials', '2', '--episodes',
               '4', '--evaluate', '3', '--evaluate-at', '2', '--seed', '5', '--workers', '2',
               '--out', str(out), '--json', '--no-progress'])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    base, ev = result['baseline'], result['evaluation']['pnac']
    params = load_parameters('ubot.yaml', overrides={'seed': 5})
    _, theta0 = load_safe_region('ubot_safe_region.yaml')
    reference, _ = load_reference('ubot_safe_region.yaml')
    quiet, _ = load_reference('ubot_safe_region.yaml', noise_free=True)
    assert base['reference_gains'] == reference.tolist()
    assert base['reference_noise_free_gains'] == quiet.tolist()
    for mode, noise, ref in (('noise', True, reference), ('noise_free', False, quiet)):
        direct = evaluate_gains(params, [theta0, ref], 3, noise=noise)
        assert base[mode]['initial'] == direct[0]['mean']           # the same seeds again
        assert base[mode]['reference'] == direct[1]['mean']
        records = json.loads((out / 'results.json').read_text())['records']
        finals = [r['final_gains'] for r in records]
        assert ev[mode]['final']['returns'] == [
            r['mean'] for r in evaluate_gains(params, finals, 3, noise=noise)]
        after2 = [r['gains'][2] for r in records]
        assert ev[mode]['2']['returns'] == [
            r['mean'] for r in evaluate_gains(params, after2, 3, noise=noise)]
        J0, Jref = base[mode]['initial'], base[mode]['reference']
        for value, fraction in zip(ev[mode]['final']['returns'], ev[mode]['final']['fraction']):
            assert fraction == pytest.approx((value - J0) / (Jref - J0))
        assert ev[mode]['final']['median_fraction'] == pytest.approx(
            float(np.median(ev[mode]['final']['fraction'])))
    # Held out: no evaluation episode replays a training episode's seed.
    from pnac_ros.experiment.evaluate import evaluation_seed
    from pnac_ros.config.seeding import episode_seed
    training = {episode_seed(5, t, k) for t in range(2) for k in range(4)}
    assert not training & {evaluation_seed(5, j) for j in range(3)}
    assert (out / 'gain_trace.png').stat().st_size > 1000
