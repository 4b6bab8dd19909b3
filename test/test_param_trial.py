"""Parameter-space PNAC in one process, side by side with action-space PNAC (same budget)."""

import argparse

from pnac_ros.config.command_line import CommandError
from pnac_ros.config.params import agent_config, load_parameters
from pnac_ros.config.regions import ConfigError, load_safe_region
from pnac_ros.experiment.evaluate import evaluate_gains, improvement
from pnac_ros.experiment.run import run_experiment, runner
from pnac_ros.graph.bringup import _settings, add_arguments
import pytest

BUDGET = 60


def _params(algorithm, **overrides):
    return load_parameters('joint.yaml', overrides=dict(task='two_joint', algorithm=algorithm,
                                                        **overrides))


@pytest.mark.timeout(120)
def test_pnac_ps_tunes_the_two_joint_robot_beside_pnac_at_the_same_plant_episodes():
    region, theta0 = load_safe_region('two_joint_safe_region.yaml')
    got = {}
    for algorithm in ('pnac-ps', 'pnac'):
        params = _params(algorithm)
        record = runner(params)(params, 0, BUDGET)
        assert record['plant_episodes'] <= BUDGET
        # every gain the plant ran, the perturbed ones included, is inside the region
        assert all(region.contains(g) for g in record['gains'])
        assert not any(record['outside']) and not any(record['fell'])
        assert record['deployed_gains_safe'] and record['final_gains_safe']
        initial, deployed = evaluate_gains(params, [theta0, record['deployed_gains']], 10,
                                           noise=False)
        got[algorithm] = improvement(initial['mean'], deployed['mean'])['relative']
        if algorithm == 'pnac-ps':
            assert record['algorithm'] == 'pnac-ps' and record['statuses']
            assert len(record['iterates']) == len(record['gains'])
            # the initial gains lie on a face: the search starts inside the kappa band,
            # but the first test is against the initial gains themselves
            assert record['iterates'][0] != list(theta0)
            assert record['deployments'][0]['incumbent'] == list(theta0)
            # pairs: episodes 2k and 2k + 1 run mu +- s eps about the same mean
            for k in range(0, 8, 2):
                mid = [(a + b) / 2 for a, b in zip(record['gains'][k], record['gains'][k + 1])]
                assert mid == pytest.approx(record['iterates'][k], rel=1e-9, abs=1e-12)
    # measured: pnac-ps +40.7 %, pnac +18.0 % (noise-free, 10 held-out episodes)
    assert got['pnac-ps'] >= 0.30 and got['pnac'] >= 0.12, got
    assert got['pnac-ps'] >= got['pnac'] + 0.10, got


@pytest.mark.timeout(120)
def test_pnac_ps_deploys_the_initial_gains_themselves_until_a_test_passes():
    _, theta0 = load_safe_region('two_joint_safe_region.yaml')
    for pairs in (0, 8):                # no tests; tests that come too late to run
        params = _params('pnac-ps', certify_pairs=pairs)
        record = runner(params)(params, 0, 16)
        assert record['deployed_gains'] == list(theta0)
        assert record['final_gains'] != list(theta0)     # the search itself moved


def test_pnac_ps_runs_in_the_experiment_runner_and_through_bringup_by_name(tmp_path):
    records = run_experiment(_params('pnac'), ['pnac-ps'], 1, 12, progress=False)
    assert records[0]['algorithm'] == 'pnac-ps' and records[0]['plant_episodes'] <= 12
    with pytest.raises(ConfigError, match='pnac-ps explores in parameter space'):
        agent_config(_params('pnac-ps'))    # it has no action-space agent
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(['--task', 'two_joint', '--algorithm', 'pnac-ps'])
    assert _settings(args)['algorithm'] == 'pnac-ps'
    params = tmp_path / 'ps.yaml'           # or named by a parameter file
    params.write_text('/**:\n  ros__parameters:\n    algorithm: pnac-ps\n')
    args = parser.parse_args(['--task', 'two_joint', '--params', str(params)])
    assert _settings(args)['algorithm'] == 'pnac-ps'
    args = parser.parse_args(['--task', 'two_joint', '--algorithm', 'pnac-ps', '--real-time'])
    with pytest.raises(CommandError, match='pnac-ps runs in lock-step only'):
        _settings(args)
