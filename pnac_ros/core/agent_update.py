"""
The actor's update point of NACAgent: theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k) (eq. 6).

Numerics (pnac_ros.core.numerics). An estimate (w, G) or a new theta that is non-finite or
above ``state_bound`` gives no actor step ('update_rejected' or 'step_not_finite'): theta,
the actor's step count and the critic's data are kept.
Settling: with ``settle_angle`` > 0 the step waits until w is within that many degrees of
the previous update point's estimate ('not_settled').
Step size (pnac_ros.core.step_size): ``step_data`` keeps the learned episodes' lengths
(T of the episode trust region ``kl_episode``) and, for the episodic critics, their
gradient contributions u_i; with ``significance`` > 0 an estimate whose sign-flip
p-value is at or above it gives no step ('not_significant': theta and the critic's data
are kept, the batch grows), a smaller p-value a step scaled down towards it.
``shrink_steps`` / ``grow_steps`` set the actor's ``step_scale`` (checkpointed).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pnac_ros.core.actor import Actor, ActorStep
from pnac_ros.core.numerics import exceeds
from pnac_ros.core.step_size import significance_scale

if TYPE_CHECKING:       # the agent imports this module
    from pnac_ros.core.agent import NACAgent
    from pnac_ros.core.array_types import FloatArray

__all__ = ['grow_steps', 'kept', 'policy_update', 'settled', 'shrink_steps', 'significance']


def policy_update(agent: NACAgent) -> ActorStep | None:
    """theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k), then the critic forgets."""
    agent.since_update = agent.episodes_since_update = 0
    if agent.episode < agent.config.warmup_episodes:
        return None
    try:
        est = agent.critic.estimate()
        reason = None if est is None else (exceeds('w', est.w, agent.critic.bound) or
                                           exceeds('G', est.G, agent.critic.bound))
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        est, reason = None, f'{type(exc).__name__}: {exc}'
    k, last_w = agent.actor.k, agent.last_w
    if reason is not None:
        res = kept(agent, 'update_rejected', f'no actor step: {reason}')
    elif est is None or not settled(agent, est.w):
        res = kept(agent, 'no_estimate' if est is None else 'not_settled',
                   'no actor step: theta kept')
    elif (scale := significance(agent, est.G)) == 0.0:    # keep theta and the data
        res = kept(agent, 'not_significant', 'no actor step: the estimate is noise')
    else:
        res = agent.actor.step(agent._theta, est.w, est.G,
                               agent.step_data.steps_per_episode(agent.t), scale)
        reason = res.message if res.status == 'step_not_finite' else \
            exceeds('theta', res.theta, agent.critic.bound)
        if reason is not None:          # theta, k, last_w and the critic's data stay
            agent.actor.k, agent.last_w = k, last_w
            if res.status != 'step_not_finite':
                res = kept(agent, 'update_rejected', f'theta kept: {reason}')
        else:
            step, agent._theta = res.theta - agent._theta, res.theta.copy()
            agent._next_score = None
            agent.critic.after_step(step)        # eNAC re-scores its window (enac.py)
            agent.step_data.on_policy_update()
            agent.numerics.accept('update')
    if reason is not None:
        agent.numerics.reject('update', f'actor step {agent.actor.k}: {reason}')
    for key, item in (('theta', res.theta.copy()), ('status', res.status),
                      ('episode', agent.episode), ('feasible', res.feasible)):
        agent._append(agent.history[key], item)
    return res


def settled(agent: NACAgent, w: FloatArray) -> bool:
    """Return True when w is within settle_angle degrees of the previous estimate."""
    prev, agent.last_w = agent.last_w, w.copy()
    if agent.config.settle_angle <= 0.0:
        return True
    if prev is None:
        return False
    norms = float(np.linalg.norm(w) * np.linalg.norm(prev))
    if not norms > 0.0:
        return False
    cos = min(1.0, max(-1.0, float(w @ prev) / norms))
    return math.degrees(math.acos(cos)) <= agent.config.settle_angle


def significance(agent: NACAgent, G: FloatArray) -> float:
    """Return the step's factor from the sign-flip test of its batch (core.step_size)."""
    if agent.config.significance <= 0.0 or agent.critic.incremental:
        return 1.0
    return significance_scale(agent.step_data.pvalue(G), agent.config.significance)


def kept(agent: NACAgent, status: str, message: str) -> ActorStep:
    """Return the ActorStep of no step: theta_k kept."""
    theta = agent._theta
    return ActorStep(theta.copy(), theta.copy(), agent.actor.k, 0.0, status,
                     agent.actor.is_feasible(theta) if agent.actor.A is not None else None,
                     message)


def shrink_steps(actor: Actor, factor: float) -> float:
    """Multiply the actor's step_scale by factor in (0, 1] (a failed candidate)."""
    if not 0.0 < factor <= 1.0:
        raise ValueError(f'shrink factor must be in (0, 1], got {factor!r}')
    actor.step_scale = max(actor.step_scale * factor, 1e-12)
    return actor.step_scale


def grow_steps(actor: Actor, factor: float, ceiling: float = 1.0) -> float:
    """Multiply step_scale by factor >= 1, up to ceiling <= 1 (a deployed candidate)."""
    if not (factor >= 1.0 and 0.0 < ceiling <= 1.0):
        raise ValueError(f'need factor >= 1 and ceiling in (0, 1], got {factor!r}, '
                         f'{ceiling!r}')
    actor.step_scale = max(actor.step_scale, min(ceiling, actor.step_scale * factor))
    return actor.step_scale
