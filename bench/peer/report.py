"""
The peer comparison's figures from the trial records: one row per method, and the plot.

  best return        the best return any method found: the highest, over methods, of the
                     mean over trials of the evaluation return of the gains each trial
                     would deploy (a mean, so that one lucky trial or one lucky noisy
                     training episode does not set it);
  episodes to 95 %   per trial, the first training episode at which the mean of the last `window`
                     training returns (uBot WINDOW episodes; arm WINDOW blocks of B
                     reaches, a single reach being too noisy) is within 5 % of the best
                     return (returns are costs, so within 5 % means >= best - 0.05 |best|);
                     the median over all trials, a trial that never reaches it counting as
                     budget + 1 (shown '>budget' when the median is beyond the budget), and
                     how many trials reach it;
  final return       mean and standard deviation over trials of the evaluation return (the
                     held-out episodes with the training noise);
  noise-free         the same for the evaluation without exploration noise (the deployed
                     controller);
  improvement        the median over trials of the relative improvement of the trial's
                     evaluation return over the initial gains' on the same episodes,
                     (final - initial) / |initial| (positive: better); the gains evaluated
                     are the trial's deployed gains (trials.deployed_gains: the certified
                     ones where the method certifies, else the final gains);
  worst              the lowest of those per-trial improvements;
  worse              trials whose deployed gains evaluate worse than the initial gains
                     (improvement < 0; gains equal to the initial ones are not worse);
  last iterate       PNAC, NAC (when their record has deployed gains): the median
                     improvement of the learner's final gains, deployed or not;
  to certified       per trial, the plant episodes used until the first deployment that
                     passed its test (record['deployments'][j]['at_episode'], the first j
                     with 'deployed'); the median over trials, a trial with none counting
                     as budget + 1 ('>budget' when the median is beyond it), and how many
                     trials have one; '-' for a method that certifies nothing;
  falls              falling episodes in all trials (and trials with a fall);
  outside            episodes run with gains outside our safe region (and trials with one);
  learner ms/episode median over all episodes of the learner's own time in an episode;
  fallbacks          SafeOpt only: blocks run at the initial gains because its safe set
                     was empty.
"""

import statistics

import numpy as np
from pnac_ros.experiment.evaluate import improvement

WINDOW = 5
PLOTS = {
    'ubot': {'ylim': (-3.0, -0.8), 'unit': 'episode',
             'ylabel': 'return (20 s episode; a fall is about -340)',
             'right': ('fell', 'falls so far, all trials', 'falls'),
             'title': 'uBot PD gains (kp, kd): return per episode'},
    'panda': {'ylim': None, 'unit': 'episode', 'ylabel': 'return per 3.5 s episode',
              'right': ('fell', 'episodes ended at a joint limit so far, all trials',
                        'joint-limit ends'),
              'title': 'Franka Panda, 14 PD gains: return per episode'},
    'two_joint': {'ylim': None, 'unit': 'episode', 'ylabel': 'return per 1.5 s episode',
                  'right': ('fell', 'episodes ended at a joint limit so far, all trials',
                            'joint-limit ends'),
                  'title': 'two-joint robot, 4 PD gains: return per episode'},
    'arm': {'ylim': (-1.2, -0.1), 'unit': 'reach',
            'ylabel': 'return per 2 s reach',
            'right': ('outside', 'reaches outside our region so far, all trials',
                      'outside the safe region'),
            'title': 'FES arm, 24 PD gains: return per reach'},
}


def window(task, block):
    """Return the trailing window of 'episodes to 95 %': WINDOW blocks (arm), episodes."""
    return WINDOW * block if task == 'arm' else WINDOW


def first_reach(returns, threshold, window=WINDOW):
    """Return the 1-based episode whose trailing mean first reaches `threshold`, or None."""
    r = np.asarray(returns, dtype=float)
    for k in range(window, len(r) + 1):
        if r[k - window:k].mean() >= threshold:
            return k
    return None


def best_return(records):
    """Return (method, value): the best mean evaluation return over methods."""
    by_method = {}
    for rec in records:
        by_method.setdefault(rec['method'], []).append(np.mean(rec['final_returns']))
    return max(((m, float(np.mean(v))) for m, v in by_method.items()), key=lambda mv: mv[1])


def _improvements(recs, key, initial, base=None):
    """Return the per-trial relative improvements of the records' `key` over initial's."""
    start = float(np.mean(initial[base or key]))
    return [improvement(start, float(np.mean(r[key])))['relative'] for r in recs]


def _median_improvement(recs, key, initial, base=None):
    return statistics.median(_improvements(recs, key, initial, base)) if initial else None


def certified_at(record):
    """Return the plant episodes until the record's first passed deployment, or None."""
    for certificate in record.get('deployments', []):
        if certificate['deployed']:
            return int(certificate['at_episode'])
    return None


def _certification(recs, budget):
    """Return the 'to certified' figures of a method's records (module docstring)."""
    if not any('deployments' in r for r in recs):
        return {'certified_median': None, 'certified_trials': None,
                'certified_per_trial': None}
    at = [certified_at(r) for r in recs]
    median = statistics.median(budget + 1 if k is None else k for k in at)
    return {'certified_median': median if median <= budget else None,
            'certified_trials': sum(k is not None for k in at), 'certified_per_trial': at}


def _worse(recs, initial):
    """Return the worst improvement and the trials worse than the initial gains."""
    if not initial:
        return {'improvement_worst': None, 'trials_worse': None}
    rel = _improvements(recs, 'final_returns', initial)
    return {'improvement_worst': min(rel), 'trials_worse': sum(x < 0 for x in rel),
            'improvement_per_trial': rel}


def summarise(records, methods, initial=None, window=WINDOW):
    """
    Return (best, rows): the best return and one row of figures per method.

    `initial` is the initial gains' evaluation ({'final_returns': [...],
    'final_returns_noise_free': [...]}, the same episodes as the records'); without it the
    improvements are None.
    """
    best_method, best = best_return(records)
    threshold = best - 0.05 * abs(best)
    rows = []
    for method in methods:
        recs = [r for r in records if r['method'] == method]
        reach = [first_reach(r['returns'], threshold, window) for r in recs]
        reached = [k for k in reach if k is not None]
        budget = len(recs[0]['returns'])
        median = statistics.median(budget + 1 if k is None else k for k in reach)
        plant = max(r.get('plant_episodes', len(r['returns'])) for r in recs)
        row = {'method': method, 'plant_episodes': plant}
        row.update(_worse(recs, initial), **_certification(recs, plant))
        final = [float(np.mean(r['final_returns'])) for r in recs]
        noise_free = [float(np.mean(r['final_returns_noise_free'])) for r in recs
                      if 'final_returns_noise_free' in r]
        seconds = [s for r in recs for s in r['learner_seconds']]
        rows.append(dict(row, **{
            'trials': len(recs), 'episodes': len(recs[0]['returns']),
            'deployed': ('certified' if any('deployed_gains' in r for r in recs)
                         else 'final gains'),
            'episodes_to_95': median if median <= budget else None,
            'reached_95': len(reached), 'reach_per_trial': reach,
            'final_return_mean': float(np.mean(final)), 'final_return_std': float(np.std(final)),
            'noise_free_return_mean': float(np.mean(noise_free)) if noise_free else None,
            'noise_free_return_std': float(np.std(noise_free)) if noise_free else None,
            'improvement_median': _median_improvement(recs, 'final_returns', initial),
            'last_iterate_improvement_median': (
                _median_improvement(recs, 'last_iterate_returns', initial, 'final_returns')
                if all('last_iterate_returns' in r for r in recs) else None),
            'improvement_noise_free_median': (
                _median_improvement(recs, 'final_returns_noise_free', initial)
                if noise_free else None),
            'evaluation_falls': sum(r.get('final_falls', 0) for r in recs),
            'falls': sum(sum(r['fell']) for r in recs),
            'trials_with_falls': sum(any(r['fell']) for r in recs),
            'outside_episodes': sum(sum(r['outside']) for r in recs),
            'trials_outside': sum(any(r['outside']) for r in recs),
            'final_gains_outside': sum(not r['final_gains_safe'] for r in recs),
            'fallbacks': sum(r.get('fallbacks', 0) for r in recs),
            'learner_ms_per_episode': 1e3 * statistics.median(seconds),
            'pipe_ms_per_episode': (1e3 * statistics.median(
                s for r in recs for s in r['pipe_seconds']) if 'pipe_seconds' in recs[0]
                else None),
            'wall_seconds_per_trial': statistics.median(r['wall_seconds'] for r in recs)}))
    return {'method': best_method, 'return': best, 'threshold_95': threshold}, rows


def _figure(value, spec, missing='-'):
    return missing if value is None else format(value, spec)


def _reached(median, trials_with, budget):
    """Format a median of episodes with the trials that reach it ('-' when not measured)."""
    if trials_with is None:
        return '-'
    return f'{">" + str(budget) if median is None else format(median, "g")} ({trials_with})'


def table(best, rows, window=WINDOW):
    """Format the rows as a text table."""
    head = (f'{"method":<15}{"to 95 %":>9}{"reached":>9}{"final return":>18}'
            f'{"noise-free":>11}{"impr. %":>8}{"worst %":>8}{"worse":>7}{"to certified":>14}'
            f'{"falls":>11}{"outside":>13}{"final out":>10}{"learner ms/ep":>14}')
    lines = [head, '-' * len(head)]
    for r in rows:
        to95 = (f'>{r["episodes"]}' if r['episodes_to_95'] is None
                else f'{r["episodes_to_95"]:g}')
        impr = None if r['improvement_median'] is None else 100 * r['improvement_median']
        worst = None if r['improvement_worst'] is None else 100 * r['improvement_worst']
        worse = '-' if r['trials_worse'] is None else f'{r["trials_worse"]}/{r["trials"]}'
        lines.append(
            f'{r["method"]:<15}{to95:>9}{r["reached_95"]:>5}/{r["trials"]:<3}'
            f'{r["final_return_mean"]:>10.3f} +-{r["final_return_std"]:<5.3f}'
            f'{_figure(r.get("noise_free_return_mean"), ".3f"):>11}{_figure(impr, "+.1f"):>8}'
            f'{_figure(worst, "+.1f"):>8}{worse:>7}'
            f'{_reached(r["certified_median"], r["certified_trials"], r["plant_episodes"]):>14}'
            f'{r["falls"]:>5} ({r["trials_with_falls"]:>2})'
            f'{r["outside_episodes"]:>7} ({r["trials_outside"]:>2})'
            f'{r["final_gains_outside"]:>7}/{r["trials"]:<2}{r["learner_ms_per_episode"]:>14.2f}')
    lines.append(f'best return {best["return"]:.3f} ({best["method"]}); 95 % threshold '
                 f'{best["threshold_95"]:.3f} (trailing mean of {window} training returns); '
                 'impr. %, worst %, worse: median, lowest and count below 0 over trials of '
                 'the deployed gains against the initial gains on the same held-out episodes; '
                 'to certified: median plant episodes to the first certified deployment '
                 '(trials with one)')
    final = [r['method'] for r in rows if r.get('deployed') == 'final gains'
             and r['method'] != 'initial']
    for r in rows:
        if r.get('last_iterate_improvement_median') is not None:
            lines.append(f'{r["method"]}: last iterate (deployed or not) '
                         f'{100 * r["last_iterate_improvement_median"]:+.1f} % median')
    if final:
        lines.append(f'deployed gains of {", ".join(final)}: the final gains (no certified '
                     'deployment in the record)')
    return '\n'.join(lines)


def trailing_mean(returns, window):
    """Return the mean of the last `window` values at each index (fewer at the start)."""
    r = np.asarray(returns, dtype=float)
    if window <= 1:
        return r
    c = np.cumsum(r, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    return out / np.minimum(np.arange(1, r.shape[-1] + 1), window)


def plot(records, methods, path, task='ubot', window=1):
    """
    Plot per episode the median training return (band 25-75 %) and the falls so far.

    On the arm (no falls) the right panel counts the reaches outside our region instead,
    and the returns are trailing means of `window` reaches (a single reach is too noisy).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    spec = PLOTS.get(task, {'ylim': None, 'unit': 'episode', 'ylabel': 'return per episode',
                            'right': ('fell', 'episodes ended at a joint limit so far, '
                                      'all trials', 'joint-limit ends'),
                            'title': f'{task}: return per episode'})   # a --task-file
    key, right_label, right_title = spec['right']
    window = window if task == 'arm' else 1
    fig, (ax, count) = plt.subplots(1, 2, figsize=(11, 4))
    for method in methods:
        recs = [rec for rec in records if rec['method'] == method]
        r = trailing_mean([rec['returns'] for rec in recs], window)
        k = np.arange(1, r.shape[1] + 1)
        q25, q50, q75 = np.percentile(r, [25, 50, 75], axis=0)
        line, = ax.plot(k, q50, label=f'{method}')
        ax.fill_between(k, q25, q75, alpha=0.2, color=line.get_color())
        so_far = np.array([rec[key] for rec in recs]).sum(axis=0).cumsum()
        count.plot(k, so_far, label=method, color=line.get_color())
    if spec['ylim']:
        ax.set_ylim(*spec['ylim'])
    ax.set_xlabel(spec['unit'])
    ax.set_ylabel(spec['ylabel'] + (f', trailing mean of {window}' if window > 1 else ''))
    ax.set_title(f'median over {len(r)} trials, band 25-75 %')
    ax.legend(fontsize='small')
    count.set_xlabel(spec['unit'])
    count.set_ylabel(right_label)
    count.set_yscale('symlog')
    count.set_title(right_title)
    fig.suptitle(spec['title'])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
