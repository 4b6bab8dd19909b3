"""Evaluation at fixed gains: held-out seeds, common random numbers, the improvement figures."""

from pnac_ros.config.params import load_parameters
from pnac_ros.experiment.evaluate import evaluate_gains, improvement
import pytest


def test_common_random_numbers_make_equal_gains_score_equally_whatever_the_company():
    params = load_parameters('arm.yaml', overrides={'seed': 4})
    from pnac_ros.config.regions import load_safe_region
    _, theta0 = load_safe_region('arm_safe_region.yaml')
    alone = evaluate_gains(params, [theta0], 4)
    together = evaluate_gains(params, [0.5 * theta0, theta0], 4)
    assert together[1]['returns'] == alone[0]['returns']        # same seeds, same noise
    assert together[0]['returns'] != alone[0]['returns']        # the gains matter
    quiet = evaluate_gains(params, [theta0], 4, noise=False)
    assert quiet == evaluate_gains(params, [theta0], 4, noise=False)
    assert quiet[0]['returns'] != alone[0]['returns']           # noise-free differs
    other = evaluate_gains(load_parameters('arm.yaml', overrides={'seed': 5}), [theta0], 4)
    assert other[0]['returns'] != alone[0]['returns']           # the seed selects the set


def test_improvement_figures():
    got = improvement(-2.0, -1.5, reference=-1.0)
    assert got == {'relative': pytest.approx(0.25), 'fraction': pytest.approx(0.5)}
    assert improvement(-2.0, -2.5)['fraction'] is None
    assert improvement(-2.0, -1.0, reference=-3.0)['fraction'] is None   # no better ref


def test_paired_differences_of_final_returns_with_a_t_interval():
    from pnac_ros.experiment.assessment import paired_differences

    def ev(values):
        return {mode: {'final': {'returns': values}} for mode in ('noise', 'noise_free')}
    evaluation = {'pnac': ev([-1.0, -1.0, -1.0]), 'pnac-e': ev([-2.0, -3.0, -4.0])}
    got = paired_differences(evaluation, 'pnac', 'pnac-e')['noise']
    half = 4.302652729911275 / 3 ** 0.5          # t(0.975, 2 dof) * sd 1 / sqrt(3)
    assert got['mean'] == pytest.approx(2.0) and got['trials'] == 3
    assert got['ci95'] == pytest.approx([2.0 - half, 2.0 + half])
    assert got['first_better'] == 3
    assert paired_differences(evaluation, 'pnac', 'nac') is None
    assert paired_differences({'a': ev([1.0]), 'b': ev([0.0])}, 'a', 'b') is None
