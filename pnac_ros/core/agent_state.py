"""
The agent's checkpoint state: one flat dict of numpy arrays and Python scalars.

Checkpoints written before the numerics fields (NUMERICS_FIELDS of AgentConfig, the
``numerics.*`` and ``door.*`` entries) existed still load when those fields have their
defaults: the rejection counters and the door's data scales then start at zero. So do
checkpoints from before the step-size fields (STEP_FIELDS, ``step_data.*``,
``actor.step_scale``): step_scale 1, no kept episode sums.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, fields
from typing import TYPE_CHECKING

import numpy as np
from pnac_ros.core.array_types import State, StateIn

if TYPE_CHECKING:       # the agent imports this module
    from pnac_ros.core.agent import NACAgent
    from pnac_ros.core.agent_config import AgentConfig

__all__ = ['agent_state', 'load_agent_state']

_PARTS = ('critic', 'actor', 'buffer', 'policy', 'numerics', 'door', 'step_data')
NUMERICS_FIELDS = ('reward_bound', 'feature_bound', 'bound_multiple', 'state_bound',
                   'numerics_error_after')
STEP_FIELDS = ('kl_episode', 'significance')


def agent_state(agent: NACAgent, statuses: Sequence[str]) -> State:
    """Return the flat state of ``agent`` (np.savez-friendly; no generators)."""
    n = agent.policy.n_params
    out = {'theta': agent._theta.copy(), 'episode': agent.episode, 'steps': agent.steps,
           'since_update': agent.since_update,
           'episodes_since_update': agent.episodes_since_update,
           'in_episode': agent.in_episode, 'done': agent.done, 't': agent.t, 'rho': agent.rho,
           'ep_return': agent.ep_return, 'ep_disc_return': agent.ep_disc_return,
           'last_w': np.zeros(0) if agent.last_w is None else agent.last_w.copy(),
           'returns': np.array(agent.returns, dtype=float),
           'disc_returns': np.array(agent.disc_returns, dtype=float),
           'history_theta': np.array(agent.history['theta'], dtype=float).reshape(-1, n),
           'history_status': np.array([statuses.index(s) for s in agent.history['status']],
                                      dtype=int),
           'history_episode': np.array(agent.history['episode'], dtype=int),
           'history_feasible': np.array([-1 if f is None else int(f)
                                         for f in agent.history['feasible']], dtype=int)}
    for part in _PARTS:
        for key, value in getattr(agent, part).state_dict().items():
            out[f'{part}.{key}'] = value
    out['config'] = repr(asdict(agent.config))
    return out


def _config_reprs(config: AgentConfig) -> list[str]:
    """Return the config reprs a checkpoint of this agent may carry (also pre-numerics)."""
    d = asdict(config)
    out = [repr(d)]
    defaults = {f.name: f.default for f in fields(config)}
    at_default = [group for group in (STEP_FIELDS, NUMERICS_FIELDS)
                  if all(d[k] == defaults[k] for k in group)]
    for i in range(len(at_default)):        # the newer group first, then both
        dropped = {k for group in at_default[:i + 1] for k in group}
        out.append(repr({k: v for k, v in d.items() if k not in dropped}))
    return out


def _part(state: StateIn, part: str) -> State:
    p = f'{part}.'
    return {k[len(p):]: v for k, v in state.items() if k.startswith(p)}


def load_agent_state(agent: NACAgent, state: StateIn, statuses: Sequence[str]) -> None:
    """Restore ``agent`` from ``agent_state`` output (config and policy must match)."""
    if str(state['config']) not in _config_reprs(agent.config):
        raise ValueError('state config does not match this agent')
    for part in ('policy', 'critic', 'actor', 'buffer', 'numerics', 'door', 'step_data'):
        getattr(agent, part).load_state_dict(_part(state, part))
    theta = np.array(state['theta'], dtype=float)
    if theta.shape != agent._theta.shape or not np.all(np.isfinite(theta)):
        raise ValueError(f'state theta must be finite with shape {agent._theta.shape}')
    agent._theta = theta
    agent._next_score = None
    last_w = np.array(state['last_w'], dtype=float)
    agent.last_w = last_w if last_w.size else None
    agent.episode, agent.steps = int(state['episode']), int(state['steps'])
    agent.since_update = int(state['since_update'])
    agent.episodes_since_update = int(state['episodes_since_update'])
    agent.in_episode, agent.done = bool(state['in_episode']), bool(state['done'])
    agent.t, agent.rho = int(state['t']), float(state['rho'])
    agent.ep_return, agent.ep_disc_return = float(state['ep_return']), \
        float(state['ep_disc_return'])
    agent.returns = [float(x) for x in state['returns']]
    agent.disc_returns = [float(x) for x in state['disc_returns']]
    agent.history = {
        'theta': [np.array(x, dtype=float) for x in state['history_theta']],
        'status': [statuses[int(i)] for i in state['history_status']],
        'episode': [int(i) for i in state['history_episode']],
        'feasible': [None if int(f) < 0 else bool(f) for f in state['history_feasible']]}
