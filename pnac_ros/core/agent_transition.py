"""
One transition of NACAgent handed to an incremental critic (sarsa; paper sec. 9).

The compatible features psi_t = grad_theta log pi(a_t | s_t, theta) of the transition and
psi_{t+1} of its successor: None at a terminal step, zero at a time-limit truncation (the
Sarsa target bootstraps from E_a[Q(s', a)] = v^T phi(s') since E[psi] = 0). psi_{t+1} is
cached on the agent (``_next_score``): the next transition usually scores the same (e, a)
under the same theta.
"""

from __future__ import annotations

from typing import cast, TYPE_CHECKING

import numpy as np
from pnac_ros.core.array_types import ArrayLike

if TYPE_CHECKING:       # the agent imports this module
    from pnac_ros.core.agent import NACAgent
    from pnac_ros.core.array_types import FloatArray

__all__ = ['score', 'step_incremental']


def step_incremental(agent: NACAgent, phi: ArrayLike, e: ArrayLike, a: ArrayLike, r: float,
                     phi_next: ArrayLike | None, e_next: ArrayLike | None,
                     a_next: ArrayLike | None, done: bool) -> None:
    """Hand (phi_t, psi_t, r_t, phi_{t+1}, psi_{t+1}) at episode time t to the critic."""
    psi = score(agent, e, a)
    if done:
        psi_next = None
    elif a_next is None:    # truncation: E_a[Q(s', a)] = v^T phi(s') since E[psi] = 0
        psi_next = np.zeros(agent.policy.n_params)
    else:
        psi_next = agent.policy.score(agent._theta, cast(ArrayLike, e_next), a_next)
        # The next observe() usually scores this same (e, a) under the same theta.
        agent._next_score = (np.array(e_next, dtype=float), np.array(a_next, dtype=float),
                             psi_next)
    agent.critic.step(phi, psi, r, phi_next, psi_next, bool(done), agent.t, e)


def score(agent: NACAgent, e: ArrayLike, a: ArrayLike) -> FloatArray:
    """Return psi(e, a) under theta, reusing the previous step's psi_next when equal."""
    cached, agent._next_score = agent._next_score, None
    if cached is not None and np.array_equal(cached[0], e) and np.array_equal(cached[1], a):
        return cached[2]
    return agent.policy.score(agent._theta, e, a)
