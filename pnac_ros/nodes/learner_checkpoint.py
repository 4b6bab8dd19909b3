"""
The learner node's checkpoint (pnac_ros.config.checkpoint): what it saves and how it resumes.

It saves the NACAgent (action-space algorithms) or the pnac-ps schedule (pnac_ros.nodes.
param_learning), with the deployed gains of the node's GraphDeployment, before the gains of
the next episode go out.
"""

from pathlib import Path

from pnac_ros.config import checkpoint

__all__ = ['resume', 'save']


def _learning(node):
    return node.agent if node.search is None else node.search


def save(node, next_episode):
    """Write the learner's checkpoint: its next gains are for plant episode next_episode."""
    checkpoint.save(node.p['checkpoint_file'], _learning(node), node.p, node.region,
                    next_episode, deployment=node.deployment.state())


def resume(node):
    """
    Restore the learner from its checkpoint file; return the next episode, or None.

    None when there is no checkpoint to resume from; ConfigError or ValueError naming the
    file when it is not one of this run.
    """
    path = node.p['checkpoint_file']
    if not (path and Path(path).is_file()):
        return None
    episode = checkpoint.load(path, _learning(node), node.p, node.region)
    state = checkpoint.deployment_state(path)
    if state is not None:
        node.deployment.restore(state)
    learned = node.search.describe() if node.search is not None else (
        f'{node.agent.episode} episodes learned, gains {node.agent.theta.tolist()}')
    d = node.deployment
    node.get_logger().info(f'resumed from {path}: {learned}, next episode {episode}, '
                           f'deployed gains {d.deployed.tolist()} after {d.rule.tests} tests')
    return episode
