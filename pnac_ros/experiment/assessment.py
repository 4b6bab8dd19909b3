"""
The learning result of an experiment: tuned gains against the initial and reference gains.

Every figure is a mean evaluation return (pnac_ros.experiment.evaluate: held-out seeds,
common random numbers), with the training noise ('noise') and without ('noise_free').
The initial gains and the reference optima are the same for every trial, so they are
evaluated once. Each mode has its own optimum: 'noise' the region file's ``reference`` (the
best gains with the training noise), 'noise_free' its ``reference_noise_free`` (the best
gains without it, pnac_ros.config.regions.load_reference(..., noise_free=True)); a mode
whose file has none reports no fraction (None), never one against the other mode's optimum.
Per algorithm and for the gains after each evaluated episode count ('30', ..., 'final'): the
per-trial returns, their median, the relative improvement over the initial gains, and the
fraction of the improvement available up to the mode's reference, (J - J_initial) /
(J_reference - J_initial), with its median.
Between two algorithms, trial i of each sees the same seeds, so their final returns pair up:
``paired`` gives the mean difference over trials with its 95 % confidence interval
(Student's t on the paired differences).
"""

import numpy as np
from pnac_ros.experiment.evaluate import evaluate_gains, improvement

__all__ = ['baseline', 'paired_differences', 'summarise_evaluation']

MODES = ('noise', 'noise_free')


def baseline(params, initial, reference, episodes, reference_noise_free=None):
    """
    Evaluate the initial gains and each mode's reference (if given) in both modes.

    ``reference`` is the optimum with the training noise ('noise'), ``reference_noise_free``
    the one without it ('noise_free'); a mode without its own reference gets None.
    """
    refs = {'noise': reference, 'noise_free': reference_noise_free}
    out = {'episodes': episodes, 'initial_gains': np.asarray(initial, float).tolist()}
    for mode in MODES:
        key = 'reference_gains' if mode == 'noise' else 'reference_noise_free_gains'
        ref = refs[mode]
        out[key] = None if ref is None else np.asarray(ref, float).tolist()
        gains = [initial] + ([ref] if ref is not None else [])
        res = evaluate_gains(params, gains, episodes, noise=mode == 'noise')
        out[mode] = {'initial': res[0]['mean'],
                     'reference': res[1]['mean'] if ref is not None else None}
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
