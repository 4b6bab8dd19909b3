"""
The Figure 1 picture: feasible set, contours of f, the three trajectories, arrows at x*.

Two panels: the whole feasible set, and a zoom on x* and the corner (0, 1).  Each step
x_k -> y_k is a thin solid line and each projection y_k -> x_{k+1} a dotted line in the
algorithm's colour; final points are large hollow markers, x* a black star.  The arrows at x*
are the descent directions -grad f(x*) and -G^-1 grad f(x*) (G = A), scaled to a common
length.  Drawn on a matplotlib Figure with the Agg canvas: no pyplot, no global backend.
"""

import numpy as np

from pnac_ros.toy import figure1 as toy

__all__ = ['plot_runs', 'COLOURS']

COLOURS = {'PSG': 'tab:orange', 'PNG': 'tab:green', 'PNG-Euclid': 'tab:blue'}
MARKERS = {'PSG': 's', 'PNG': 'o', 'PNG-Euclid': 'D'}
FULL = ((-0.06, 1.06), (-0.06, 1.12))
ZOOM = ((-0.035, 0.165), (0.85, 1.05))


def _contours(ax, limits):
    (x0, x1), (y0, y1) = limits
    X, Y = np.meshgrid(np.linspace(x0, x1, 200), np.linspace(y0, y1, 200))
    F = (toy.H[0, 0] * X ** 2 + toy.H[1, 1] * Y ** 2 + toy.B[0] * X + toy.B[1] * Y)
    levels = np.unique(np.quantile(F, np.linspace(0.02, 0.98, 14)))
    cs = ax.contour(X, Y, F, levels=levels, colors='0.65', linewidths=0.6, zorder=1)
    ax.clabel(cs, fontsize=6, fmt='%.3f')


def _feasible_set(ax, with_labels):
    from matplotlib.patches import Polygon
    ax.add_patch(Polygon([(0, 0), (1, 0), (0, 1)], closed=True, facecolor='tab:green',
                         alpha=0.08, edgecolor='none', zorder=0))
    ax.plot([0, 1, 0, 0], [1, 0, 0, 1], color='k', linewidth=0.8, zorder=2)
    ax.plot([0, 1], [1, 0], color='k', linewidth=3.0, zorder=2,
            label=r'constraint $x_1 + x_2 \leq 1$' if with_labels else None)
    if with_labels:                     # legend entries for the two line styles
        ax.plot([], [], color='0.3', linewidth=0.9, label=r'step $x_k \to y_k$')
        ax.plot([], [], color='0.3', linestyle=':', label=r'projection $y_k \to x_{k+1}$')


def _trajectory(ax, run, with_labels):
    from matplotlib.collections import LineCollection
    colour = COLOURS[run.name]
    xs, ys = run.iterates, run.proposals
    steps = np.stack([xs[:-1], ys], axis=1)
    moved = np.any(ys != xs[1:], axis=1)
    projections = np.stack([ys[moved], xs[1:][moved]], axis=1)
    ax.add_collection(LineCollection(steps, colors=colour, linewidths=0.9, zorder=3))
    ax.add_collection(LineCollection(projections, colors=colour, linewidths=1.0,
                                     linestyles=':', zorder=3))
    ax.plot(xs[:, 0], xs[:, 1], linestyle='none', marker='.', markersize=3, color=colour,
            zorder=4, label=f'{run.name} iterates' if with_labels else None)
    ax.plot(*run.final, linestyle='none', marker=MARKERS[run.name], markersize=11,
            markerfacecolor='none', markeredgecolor=colour, markeredgewidth=1.6, zorder=5,
            label=f'{run.name} final ({run.final[0]:.4f}, {run.final[1]:.4f})'
            if with_labels else None)


def _arrows(ax, x_star, length):
    for d, text, colour in ((-toy.gradient(x_star), r'$-\nabla f(x^*)$', 'k'),
                            (-toy.natural_gradient(x_star), r'$-G^{-1}\nabla f(x^*)$',
                             'tab:red')):
        tip = x_star + length * d / np.linalg.norm(d)
        ax.annotate('', xy=tip, xytext=x_star, zorder=6,
                    arrowprops={'arrowstyle': '-|>', 'color': colour, 'linewidth': 1.6})
        ax.annotate(text, xy=tip, xytext=(3, 2), textcoords='offset points', color=colour,
                    fontsize=9)


def _panel(ax, runs, x_star, limits, with_labels, arrow):
    _contours(ax, limits)
    _feasible_set(ax, with_labels)
    for run in runs.values():
        _trajectory(ax, run, with_labels)
    _arrows(ax, x_star, arrow * (limits[0][1] - limits[0][0]))
    ax.plot(*x_star, marker='*', markersize=14, color='k', linestyle='none', zorder=7,
            label=f'$x^*$ = ({x_star[0]:.4f}, {x_star[1]:.4f})' if with_labels else None)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect('equal')
    ax.set_xlabel('$x_1$')
    ax.set_ylabel('$x_2$')


def plot_runs(runs, file, step=None):
    """Draw the figure for ``runs`` ({name: ToyRun}) into ``file`` (a path or binary file)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    x_star = toy.optimum()
    fig = Figure(figsize=(12.5, 7.0), layout='constrained')
    FigureCanvasAgg(fig)
    full, zoom = fig.subplots(1, 2)
    _panel(full, runs, x_star, FULL, True, 0.12)
    _panel(zoom, runs, x_star, ZOOM, False, 0.22)
    full.set_title('feasible set $\\|x\\|_1 \\leq 1,\\ x \\geq 0$')
    zoom.set_title('near $x^*$: PSG, PNG project back to $x^*$; PNG-Euclid slides off')
    fig.legend(loc='outside lower center', ncol=4, fontsize=8)
    n = len(next(iter(runs.values())).proposals)
    alpha = f', step {step:g}' if step is not None else ''
    fig.suptitle(r'$f(x) = x^\top A x + b^\top x$, $A$ = diag(1, 0.01), $b$ = (-0.2, -0.1); '
                 f'{n} iterations{alpha}; G = A')
    fig.savefig(file, format='png', dpi=110)
