"""
The critic family of the natural actor-critic (paper sec. 8: any NAC, then the projection).

    sarsa   NAC-Sarsa, unbiased gamma^t or biased form (the paper's instance)
    enac    episodic NAC: regression of episode returns on summed scores
    lstd    NAC-LSTD-Q(lambda)
    npg     natural policy gradient, per-step (GPOMDP) estimator with a state baseline

``make_critic`` builds one from an AgentConfig; the agent, checkpoints, relearn and the
nodes only ever see the Critic interface (pnac_ros.core.critics.base); every update of
every critic is a transaction (undone, NumericsError, when its state would become
non-finite or exceed ``config.state_bound``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pnac_ros.core.critics.base import Critic, Estimate
from pnac_ros.core.critics.enac import EpisodicNAC
from pnac_ros.core.critics.lstd import LSTDQNAC
from pnac_ros.core.critics.npg import NaturalPolicyGradient, reward_to_go
from pnac_ros.core.critics.sarsa import SarsaNAC
from pnac_ros.core.policy import GaussianLinearPolicy

if TYPE_CHECKING:       # pnac_ros.core.agent_config imports this package (CRITICS)
    from pnac_ros.core.agent_config import AgentConfig

__all__ = ['CRITICS', 'Critic', 'Estimate', 'EpisodicNAC', 'LSTDQNAC', 'make_critic',
           'NaturalPolicyGradient', 'reward_to_go', 'SarsaNAC']

CRITICS = ('sarsa', 'enac', 'lstd', 'npg')


def make_critic(config: AgentConfig, n_phi: int, policy: GaussianLinearPolicy) -> Critic:
    """Return the critic named by ``config.critic`` for the policy's n parameters."""
    critic = _make(config, n_phi, policy)
    critic.bound = float(config.state_bound)
    return critic


def _make(config: AgentConfig, n_phi: int, policy: GaussianLinearPolicy) -> Critic:
    n = policy.n_params
    closed = policy if config.fisher_closed_form else None
    if config.critic == 'sarsa':
        return SarsaNAC(n_phi, n, config, policy)
    if config.critic == 'enac':
        return EpisodicNAC(n, config.gamma, config.window, config.forgetting, config.ridge,
                           closed, policy)
    if config.critic == 'lstd':
        return LSTDQNAC(n_phi, n, config.gamma, config.lam, config.forgetting, config.ridge,
                        closed)
    if config.critic == 'npg':
        return NaturalPolicyGradient(n_phi, n, config.gamma, config.ridge, closed)
    raise ValueError(f'critic must be one of {CRITICS}, got {config.critic!r}')
