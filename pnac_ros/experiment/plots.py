"""The paper-style figures of an experiment (matplotlib, Agg backend; files only)."""

import numpy as np

__all__ = ['plot_returns', 'plot_gain_trace', 'plot_final_returns', 'polygon']

COLOURS = {'pnac': 'tab:blue', 'nac': 'tab:orange', 'pnac-e': 'tab:green',
           'pnac-ps': 'tab:red'}
NAMES = {'pnac': 'PNAC', 'nac': 'NAC', 'pnac-e': 'PNAC-E', 'pnac-ps': 'PNAC-PS'}
CRITICS = {'sarsa': 'Sarsa', 'enac': 'eNAC', 'lstd': 'LSTD', 'npg': 'NPG'}


def label(algorithm, critic=None):
    """Return the legend name of an algorithm with its critic, e.g. 'PNAC (NPG)'."""
    name = NAMES.get(algorithm, algorithm)
    return f'{name} ({CRITICS.get(critic, critic)})' if critic else name


def _label(records, alg):
    return label(alg, next((r.get('critic') for r in records if r['algorithm'] == alg), None))


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def polygon(region):
    """Return the vertices of a 2-D safe region in counter-clockwise order."""
    from scipy.spatial import HalfspaceIntersection
    halfspaces = np.hstack([region.A, -region.b[:, None]])
    pts = HalfspaceIntersection(halfspaces, region.interior_point()).intersections
    centre = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]))
    return pts[order]


def _smooth(x, window):
    """Return the trailing moving mean of x over `window` episodes (1: x itself)."""
    if window <= 1:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    return (c[window:] - c[:-window]) / window


def plot_returns(records, handle, title):
    """
    Mean return over trials per episode with a one-std band (paper Figure 3, middle).

    Long runs (over 200 episodes) show trailing means over 1/50 of the run, so that the
    trend is visible through the noise of single episodes.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    window = 1
    for alg in dict.fromkeys(r['algorithm'] for r in records):
        returns = np.array([r['returns'] for r in records if r['algorithm'] == alg])
        window = returns.shape[1] // 50 if returns.shape[1] > 200 else 1
        smooth = np.array([_smooth(r, window) for r in returns])
        mean, std = smooth.mean(axis=0), smooth.std(axis=0)
        x = np.arange(window, returns.shape[1] + 1)
        ax.plot(x, mean, color=COLOURS.get(alg), label=f'{_label(records, alg)}, '
                f'{len(returns)} trials')
        ax.fill_between(x, mean - std, mean + std, color=COLOURS.get(alg), alpha=0.2)
    ax.set_xlabel('episode')
    ax.set_ylabel('return' if window == 1 else f'return, mean of the last {window} episodes')
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(handle, format='png', dpi=110)
    plt.close(fig)


def plot_gain_trace(records, region, handle, trial=0, reference=None):
    """
    One trial's gains after each episode over the safe polygon; falls in red (Fig. 3).

    Also marked: the initial gains (square), the final gains of every trial (crosses,
    one colour per algorithm) and the reference optimum (star), when one is known.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 5.2))
    poly = polygon(region)
    ax.fill(poly[:, 0], poly[:, 1], color='tab:green', alpha=0.15, label='safe region')
    ax.plot(*np.vstack([poly, poly[:1]]).T, color='tab:green', lw=1.5)
    for alg in dict.fromkeys(r['algorithm'] for r in records):
        colour, name = COLOURS.get(alg), _label(records, alg)
        finals = np.array([r['final_gains'] for r in records if r['algorithm'] == alg])
        for r in records:
            if r['algorithm'] != alg or r['trial'] != trial:
                continue
            g = np.array(r['gains'] + [r['final_gains']])
            ax.plot(g[:, 0], g[:, 1], '-', color=colour, lw=0.8, alpha=0.8)
            ax.plot(g[:-1, 0], g[:-1, 1], 'o', ms=3, color=colour,
                    label=f'{name}, trial {trial}')
            fell = np.array(r['fell'])
            if fell.any():
                ax.plot(g[:-1][fell, 0], g[:-1][fell, 1], 'o', ms=9, mfc='none', mec='red',
                        mew=1.5, label=f'{name}: fell')
        ax.plot(finals[:, 0], finals[:, 1], 'x', ms=7, mew=1.5, color=colour,
                label=f'{name}: end of each of {len(finals)} trials')
    start = records[0]['gains'][0]
    ax.plot(start[0], start[1], 's', ms=9, mfc='white', mec='black', mew=1.5, label='start')
    if reference is not None:
        ax.plot(reference[0], reference[1], '*', ms=16, mfc='gold', mec='black',
                label='reference optimum')
    names = records[0]['gain_names']
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_title(f'gain trace of trial {trial}')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(handle, format='png', dpi=110)
    plt.close(fig)


def plot_final_returns(summary, handle, title):
    """Mean return of the last quarter with std bars; red where a final policy is unsafe."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    algs = list(summary)
    means = [summary[a]['mean_return_last_quarter'] for a in algs]
    stds = [summary[a]['std_return_last_quarter'] for a in algs]
    unsafe = [not summary[a]['all_final_gains_safe'] for a in algs]
    colours = ['tab:red' if u else 'tab:gray' for u in unsafe]
    labels = []
    for a in algs:
        n_bad = summary[a]['final_gains_safe'].count(False)
        note = f'\n{n_bad}/{summary[a]["trials"]} final gains unsafe' if n_bad else ''
        labels.append(label(a, summary[a].get('critic')) + note)
    ax.bar(labels, means, yerr=stds, color=colours, capsize=6)
    ax.set_ylabel('mean return, last quarter of training')
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(handle, format='png', dpi=110)
    plt.close(fig)
