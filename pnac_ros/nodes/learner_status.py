"""The learner node's /diagnostics status: learning, numerics, gains and deployment."""

import numpy as np

__all__ = ['diagnose']


def diagnose(node):
    """Return (level, message, values) of the learner node `node` for /diagnostics."""
    values = {'steps': node.steps, 'loop rate (steps/s)': node.reporter.rate(node.steps),
              'gains published': node.writer.published, 'gains refused': node.refused,
              'dropped messages': node.dropped, 'algorithm': node.p['algorithm'],
              'states heard again (skipped)': node.repeated,
              'rejected step messages': node.rejected, 'foreign states': node.guard.total,
              **node.guard.values(),
              'dropped episodes': node.aborted,
              'gains not acknowledged in time': node.writer.unacknowledged,
              'gains waiting for acknowledgements': len(node.writer.waiting),
              'gains dropped while waiting': node.writer.dropped,
              'gains not waited for': node.writer.not_waited,
              'operator actions': node.operator.actions,
              'learning': 'frozen' if node.operator.frozen else 'on',
              **node.deployment.values(),
              'last problem': node.last_problem or '-'}
    if node.agent is None:
        return ('ERROR' if node.exit_code else 'STALE'), node.message, values
    values['authentication'] = 'on' if node.key is not None else 'off'
    if node.search is not None:         # pnac-ps: pnac_ros.nodes.param_learning
        values.update(node.search.values())
    else:
        _agent_values(node, values)
    if node.exit_code or node.refused:
        return 'ERROR', node.message, values
    if node.last_problem:
        message, node.last_problem = node.last_problem, ''
        return 'ERROR', message, values
    if node.search is not None:
        return 'OK', node.message, values
    numerics, theta = node.agent.numerics, node.agent.theta
    rejected = numerics.rejected_transitions + numerics.rejected_updates
    if numerics.level == 'ERROR':
        return 'ERROR', (f'{numerics.consecutive} rejected transitions or updates in a '
                         f'row: {numerics.last_reason}'), values
    if rejected > node.reported_rejections or numerics.level == 'WARN':
        node.reported_rejections = rejected
        return 'WARN', f'learner numerics: {numerics.last_reason}', values
    if not node.region.contains(theta):
        return 'WARN', 'gains outside the safe region (nac)', values
    return 'OK', node.message, values


def _agent_values(node, values):
    """Add the action-space agent's values: critic, numerics, episode, gains and return."""
    theta = node.agent.theta
    values['fisher regularised'] = node.agent.critic.n_regularised
    values.update(node.agent.numerics.summary())
    values.update(episode=node.agent.episode, gains=theta.tolist(),
                  margin=float(np.min(node.region.margins(theta))),
                  **{'return': node.agent.returns[-1] if node.agent.returns else
                     float('nan')})
