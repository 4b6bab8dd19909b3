"""
``sarsa``: NAC-Sarsa (paper sec. 9) behind the Critic interface.

The Sarsa(lambda) critic of pnac_ros.core.critic with the running Fisher estimate of
pnac_ros.core.fisher.

Kept to reproduce the paper: the unbiased gamma^t form climbs the discounted return from the
episode's start state (G_gamma^-1 grad J_gamma), the biased form the unweighted one.

One transaction covers both the TD step and the Fisher update (base.Critic): a TD step that
succeeds is undone when the Fisher update after it fails, and either's result is checked
for magnitude (a finite reward of 1e300 would otherwise leave c at ~1e298, and every later
step would overflow).
"""

from __future__ import annotations

from typing import Any, TYPE_CHECKING

import numpy as np
from pnac_ros.core.array_types import ArrayLike, State, StateIn
from pnac_ros.core.critic import SarsaCritic
from pnac_ros.core.critics.base import Critic, Estimate, StateArrays
from pnac_ros.core.fisher import FisherEstimate
from pnac_ros.core.numerics import magnitude
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import Schedule

if TYPE_CHECKING:       # pnac_ros.core.agent_config imports this package (CRITICS)
    from pnac_ros.core.agent_config import AgentConfig

__all__ = ['SarsaNAC']


class SarsaNAC(Critic):
    """NAC-Sarsa: TD critic on [phi; psi] plus the section-9 Fisher estimate."""

    name = 'sarsa'
    incremental = True

    def __init__(self, n_phi: int, n: int, config: AgentConfig,
                 policy: GaussianLinearPolicy) -> None:
        self.td = SarsaCritic(n_phi, n, config.gamma, config.lam, config.critic_alpha,
                              config.unbiased, config.w_after_update, config.w_decay)
        disc = config.unbiased if config.fisher_discounted is None else \
            config.fisher_discounted
        self.fisher = FisherEstimate(n, config.fisher_beta, config.fisher_mu,
                                     config.gamma if disc else None,
                                     policy if config.fisher_closed_form else None,
                                     config.fisher_reset_on_update)

    def begin_episode(self) -> None:
        """Zero the trace, restart the episode clock."""
        self.td.begin_episode()

    def _step(self, phi: ArrayLike, psi: ArrayLike, r: float, phi_next: ArrayLike | None,
              psi_next: ArrayLike | None, done: bool, t: int, e: ArrayLike) -> None:
        """One Sarsa(lambda) step and one Fisher update at episode time t."""
        self.td.step(phi, psi, r, phi_next, psi_next, done)
        self.fisher.update(psi=psi, t=t, e=e)

    def _snapshot(self) -> tuple[Any, ...]:
        td, f = self.td, self.fisher
        return (td.c.copy(), td.trace.copy(), td.t, td.rho, td.k, td.in_episode,
                f._G.copy(), f.S.copy(), f._eig_bounds, f.k, f.n_regularised,
                f.last_regularised)

    def _restore(self, saved: Any) -> None:
        td, f = self.td, self.fisher
        (td.c, td.trace, td.t, td.rho, td.k, td.in_episode, f._G, f.S, f._eig_bounds, f.k,
         f.n_regularised, f.last_regularised) = saved

    def check(self) -> str | None:
        """Return why the state is unusable, or None (one reduction when it is usable)."""
        td, f = self.td, self.fisher
        if magnitude(np.concatenate((td.c, td.trace, f._G.ravel(), f.S.ravel()))) <= \
                self.bound:
            return None
        return super().check()

    def _state(self) -> StateArrays:
        return (('c', self.td.c, 1.0), ('trace', self.td.trace, 1.0),
                ('G', self.fisher._G, 1.0), ('fisher S', self.fisher.S, 1.0))

    def estimate(self) -> Estimate:
        """Return (w, G): the TD critic's w and the running Fisher estimate."""
        return Estimate(self.td.w, np.array(self.fisher.G))

    def on_policy_update(self) -> None:
        """Apply w_after_update and the Fisher's reset_on_update."""
        self.td.on_policy_update()
        self.fisher.on_policy_update()

    def set_alpha(self, alpha: Schedule) -> None:
        """Set the TD step-size schedule."""
        self.td.alpha = alpha

    @property
    def n_regularised(self) -> int:
        """Return the Fisher estimate's floor count."""
        return self.fisher.n_regularised

    def state_dict(self) -> State:
        """Return the TD critic's and the Fisher estimate's states."""
        out = {f'td.{k}': v for k, v in self.td.state_dict().items()}
        out.update({f'fisher.{k}': v for k, v in self.fisher.state_dict().items()})
        return out

    def load_state_dict(self, state: StateIn) -> None:
        """Restore both parts."""
        self.td.load_state_dict({k[3:]: v for k, v in state.items() if k.startswith('td.')})
        self.fisher.load_state_dict({k[7:]: v for k, v in state.items()
                                     if k.startswith('fisher.')})
