"""
The ``reward`` section of a task file (pnac_ros.config.task_file): a declared cost or a topic.

    reward:
      cost: {position_error: 1.0, velocity: 0.01, effort: 0.0001}   # weights, each >= 0
      termination: {joint_limits: true, margin: 0.05, penalty: 100.0}
      # or topic: /my_robot/reward    std_msgs/Float64 (pnac_ros.nodes.reward_input)

Every key is checked; errors name the file and the key.
"""

from typing import NamedTuple

from pnac_ros.config.regions import ConfigError
from pnac_ros.config.yaml_checks import (mapping_keys as _unknown, need as _need,
                                         number as _number, text as _text)

__all__ = ['COSTS', 'TaskReward', 'parse_reward']

COSTS = ('position_error', 'velocity', 'effort')


class TaskReward(NamedTuple):
    """The checked reward section: cost weights (or a reward topic) and the termination."""

    weights: dict[str, float]
    topic: str
    terminate_at_limits: bool
    limit_margin: float
    penalty: float


def parse_reward(r: object, where: str) -> TaskReward:
    """Return the TaskReward of the reward mapping ``r`` found at ``where``."""
    if not isinstance(r, dict):
        raise ConfigError(f'{where}: expected a mapping with cost (and termination), or '
                          'topic')
    _unknown(r, {'cost', 'termination', 'topic'}, where)
    weights, topic = dict.fromkeys(COSTS, 0.0), ''
    if 'topic' in r:
        topic = _text(r['topic'], f'{where}.topic')
        if not topic.strip('/'):
            raise ConfigError(f'{where}.topic: expected a topic name')
        if 'cost' in r:
            raise ConfigError(f'{where}: give cost or topic, not both')
    else:
        _cost(_need(r, 'cost', where), f'{where}.cost', weights)
    return TaskReward(weights, topic, *_termination(r.get('termination', {}),
                                                    f'{where}.termination'))


def _cost(cost: object, where: str, weights: dict[str, float]) -> None:
    """Fill ``weights`` from the cost mapping: w_e, w_v, w_u >= 0, at least one > 0."""
    if not isinstance(cost, dict) or not cost:
        raise ConfigError(f'{where}: expected weights of {list(COSTS)}')
    _unknown(cost, set(COSTS), where)
    for k in COSTS:
        w = _number(cost.get(k, 0.0), f'{where}.{k}')
        if w < 0:
            raise ConfigError(f'{where}.{k}: a cost weight must be >= 0, got {w!r}')
        weights[k] = w
    if not any(weights.values()):
        raise ConfigError(f'{where}: at least one weight must be > 0')


def _termination(term: object, where: str) -> tuple[bool, float, float]:
    """Return (terminate at the joint limits, their margin, the penalty) of ``termination``."""
    if not isinstance(term, dict):
        raise ConfigError(f'{where}: expected a mapping')
    _unknown(term, {'joint_limits', 'margin', 'penalty'}, where)
    at_limits = term.get('joint_limits', False)
    if not isinstance(at_limits, bool):
        raise ConfigError(f'{where}.joint_limits: expected true or false')
    margin = _number(term.get('margin', 0.0), f'{where}.margin')
    penalty = _number(term.get('penalty', 0.0), f'{where}.penalty')
    if margin < 0 or penalty < 0:
        raise ConfigError(f'{where}: margin and penalty must be >= 0')
    return at_limits, margin, penalty
