"""Learning improves the gains: one short seeded PNAC trial per task, judged on held-out seeds."""

from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import load_reference, load_safe_region
from pnac_ros.experiment.evaluate import evaluate_gains, improvement
from pnac_ros.experiment.trial import run_trial
import pytest


def _trained(task, episodes, seed=0):
    # the learner alone: every episode trains (no deployment tests: test_deployment.py)
    params = load_parameters(f'{task}.yaml', overrides={'seed': seed, 'certify_pairs': 0})
    record = run_trial(params, 0, episodes)
    # safe all along: every episode ran inside the region, the final gains are inside
    assert not any(record['outside']) and record['final_gains_safe']
    assert not any(record['fell'])
    return params, record


@pytest.mark.timeout(120)
def test_pnac_tunes_the_ubot_to_most_of_the_available_improvement_in_30_episodes():
    params, record = _trained('ubot', 30)
    _, theta0 = load_safe_region('ubot_safe_region.yaml')
    reference, _ = load_reference('ubot_safe_region.yaml')
    for noise, least in ((True, 0.85), (False, 0.8)):       # measured: 0.966, 0.944
        initial, final, best = evaluate_gains(
            params, [theta0, record['final_gains'], reference], 20, noise=noise)
        assert initial['falls'] == final['falls'] == 0
        got = improvement(initial['mean'], final['mean'], best['mean'])
        assert got['fraction'] >= least, (noise, got)


@pytest.mark.timeout(120)
def test_pnac_improves_the_arm_reach_within_250_reaches():
    params, record = _trained('arm', 250)
    assert 'projected' in record['statuses']                 # learning at the region's edge
    _, theta0 = load_safe_region('arm_safe_region.yaml')
    for noise, least in ((True, 0.10), (False, 0.02)):       # measured: +14.0 %, +4.6 %
        initial, final = evaluate_gains(params, [theta0, record['final_gains']], 50,
                                        noise=noise)
        got = improvement(initial['mean'], final['mean'])
        assert got['relative'] >= least, (noise, got)
