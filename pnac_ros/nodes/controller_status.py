"""The controller node's /diagnostics: its values and its level (OK/WARN/ERROR/STALE)."""

import time

import numpy as np

__all__ = ['controller_values', 'diagnose']


def controller_values(node):
    """Return the controller node's /diagnostics values."""
    margins = node.region.margins(node.theta)
    return {'episode': node.episode, 'gains': node.theta.tolist(),
            'margin': float(np.min(margins)), 'inside region': bool(np.all(margins >= 0)),
            'gate': 'on' if node.p['gate'] else 'off',
            'gains messages': node.received, 'rejected gain messages': node.rejected,
            'foreign gain messages': node.foreign,
            'foreign states': node.guard.total, **node.guard.values(),
            'authentication': 'on' if node.gate.key is not None else 'off',
            'exploration': 'off (mean action)' if node.mean_action else 'on',
            'last rejection': node.last_rejection or '-', 'commands': node.draws,
            'loop rate (commands/s)': node.reporter.rate(node.draws),
            'bad step messages': node.bad_steps, 'safe commands': node.safe_commands,
            'seconds without a learner': time.monotonic() - node.learner_seen}


def diagnose(node):
    """Return (level, message, values) of the controller node for /diagnostics."""
    values = controller_values(node)
    silent = values['seconds without a learner']       # the one reading, as reported
    if node.fallback:
        level, message = 'ERROR', f'safe command: {node.fallback}'
    elif node.recent_rejections:
        level, message = 'ERROR', (f'{node.recent_rejections} gains message(s) rejected '
                                   f'since the last report: {node.last_rejection}')
    elif not node.p['gate']:
        level, message = 'WARN', 'safety gate off'
    elif not node.gains_sub.get_publisher_count():
        level = 'STALE' if silent > node.p['learner_timeout'] else 'WARN'
        message = f'no learner for {silent:.1f} s: applying the last safe gains'
    elif node.rejected:
        level, message = 'WARN', f'{node.rejected} gains message(s) rejected so far'
    else:
        level, message = 'OK', 'applying safe gains'
    node.recent_rejections = 0
    return level, message, values
