"""
The learning result of an experiment: tuned gains against the initial and reference gains.

Every figure is a mean evaluation return (pnac_ros.experiment.evaluate: held-out seeds,
common random numbers), with the training noise ('noise') and without ('noise_free').
The initial gains and the reference optimum (the region file's ``reference``, where one is
known) are the same for every trial, so they are evaluated once. Per algorithm and for the
gains after each evaluated episode count ('30', ..., 'final'): the per-trial returns, their
median, the relative improvement over the initial gains, and the fraction of the improvement
available up to the reference, (J - J_initial) / (J_reference - J_initial), with its median.
Between two algorithms, trial i of each sees the same seeds, so their final returns pair up:
``paired`` gives the mean difference over trials with its 95 % confidence interval
(Student's t on the paired differences).
"""

import numpy as np
from pnac_ros.experiment.evaluate import evaluate_gains, improvement

__all__ = ['baseline', 'paired_differences', 'summarise_evaluation']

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


def paired_differences(evaluation, first, second, key='final'):
    """
    Return, per mode, the mean of J_first - J_second over paired trials and its 95 % CI.

    None when either algorithm is missing or fewer than two trials pair up.
    """
    from scipy import stats
    if first not in evaluation or second not in evaluation:
        return None
    out = {}
    for mode in MODES:
        a = evaluation[first][mode][key]['returns']
        b = evaluation[second][mode][key]['returns']
        d = np.array(a[:len(b)]) - np.array(b[:len(a)])
        if len(d) < 2:
            return None
        half = float(stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)))
        out[mode] = {'mean': float(d.mean()), 'ci95': [float(d.mean()) - half,
                                                       float(d.mean()) + half],
                     'trials': len(d), 'first_better': int(np.sum(d > 0))}
    return out
