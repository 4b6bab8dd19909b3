"""
The learning result of an experiment: tuned gains against the initial and reference gains.

Every figure is a mean evaluation return (pnac_ros.experiment.evaluate: held-out seeds,
common random numbers), with the training noise ('noise') and without ('noise_free').
The initial gains and the reference optimum (the region file's ``reference``, where one is
known) are the same for every trial, so they are evaluated once. Per algorithm and for the
gains after each evaluated episode count ('30', ..., 'final'): the per-trial returns, their
median, the relative improvement over the initial gains, and the fraction of the improvement
available up to the reference, (J - J_initial) / (J_reference - J_initial), with its median.
"""

import numpy as np
from pnac_ros.experiment.evaluate import evaluate_gains, improvement

__all__ = ['baseline', 'summarise_evaluation']

MODES = ('noise', 'noise_free')


def baseline(params, initial, reference, episodes):
    """Evaluate the initial and (if given) reference gains in both modes."""
    gains = [initial] + ([reference] if reference is not None else [])
    out = {'episodes': episodes, 'initial_gains': np.asarray(initial, float).tolist(),
           'reference_gains': None if reference is None else
           np.asarray(reference, float).tolist()}
    for mode in MODES:
        res = evaluate_gains(params, gains, episodes, noise=mode == 'noise')
        out[mode] = {'initial': res[0]['mean'],
                     'reference': res[1]['mean'] if reference is not None else None}
    return out


def _median(values):
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def summarise_evaluation(records, base):
    """Return {algorithm: {mode: {key: summary}}} for records carrying 'evaluation'."""
    out = {}
    for alg in dict.fromkeys(r['algorithm'] for r in records):
        rs = [r for r in records if r['algorithm'] == alg and 'evaluation' in r]
        if not rs:
            continue
        out[alg] = {}
        for mode in MODES:
            J0, Jref = base[mode]['initial'], base[mode]['reference']
            out[alg][mode] = {}
            for key in rs[0]['evaluation'][mode]:
                values = [r['evaluation'][mode][key] for r in rs]
                gains = [improvement(J0, v, Jref) for v in values]
                out[alg][mode][key] = {
                    'returns': values, 'median_return': _median(values),
                    'relative': [g['relative'] for g in gains],
                    'median_relative': _median([g['relative'] for g in gains]),
                    'fraction': [g['fraction'] for g in gains],
                    'median_fraction': _median([g['fraction'] for g in gains]),
                    'falls': int(sum(r['evaluation'][mode + '_falls'][key] for r in rs))}
    return out
