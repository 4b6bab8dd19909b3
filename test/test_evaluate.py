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


def test_each_mode_has_its_own_reference_and_none_without_one(tmp_path):
    import numpy as np
    from pnac_ros.config.regions import config_path, ConfigError, load_reference
    from pnac_ros.config.regions import load_safe_region
    from pnac_ros.experiment.assessment import baseline, summarise_evaluation
    import yaml
    params = load_parameters('ubot.yaml', overrides={'seed': 3})
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    ref, _ = load_reference('ubot_safe_region.yaml')
    quiet, note = load_reference('ubot_safe_region.yaml', noise_free=True)
    assert region.contains(quiet) and not np.array_equal(quiet, ref)
    assert '--noise-free' in note
    base = baseline(params, theta0, ref, 2, reference_noise_free=quiet)
    assert base['noise']['reference'] == evaluate_gains(params, [ref], 2)[0]['mean']
    assert base['noise_free']['reference'] == evaluate_gains(params, [quiet], 2,
                                                             noise=False)[0]['mean']
    assert base['reference_noise_free_gains'] == quiet.tolist()
    without = baseline(params, theta0, ref, 2)
    assert without['noise_free']['reference'] is None
    record = {'algorithm': 'pnac', 'evaluation': {
        mode: {'final': base[mode]['initial'] + 0.1} for mode in ('noise', 'noise_free')}}
    record['evaluation'].update({f'{m}_falls': {'final': 0} for m in ('noise', 'noise_free')})
    J0, Jref = base['noise_free']['initial'], base['noise_free']['reference']
    got = summarise_evaluation([record], base)['pnac']['noise_free']['final']['fraction']
    assert got == [pytest.approx(0.1 / (Jref - J0))]
    got = summarise_evaluation([record], without)['pnac']['noise_free']['final']['fraction']
    assert got == [None]
    # The file's reference_noise_free is validated like its reference: inside the region.
    data = yaml.safe_load(config_path('ubot_safe_region.yaml').read_text())
    data['safe_region']['reference_noise_free']['gains'] = {'kp': 500.0, 'kd': 7.0}
    bad = tmp_path / 'bad_region.yaml'
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match='safe_region.reference_noise_free.gains'):
        load_reference(bad, noise_free=True)
