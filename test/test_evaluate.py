"""Evaluation at fixed gains: held-out seeds, common random numbers, the improvement figures."""

from pnac_ros.experiment.evaluate import evaluate_gains, improvement
from pnac_ros.params import load_parameters
import pytest


def test_common_random_numbers_make_equal_gains_score_equally_whatever_the_company():
    params = load_parameters('arm.yaml', overrides={'seed': 4})
    from pnac_ros.regions import load_safe_region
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
