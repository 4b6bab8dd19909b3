"""
Projected natural actor-critic as a pure, deterministic, transition-driven learner (sec. 9).

Any critic of the family (pnac_ros.core.critics: sarsa, enac, lstd, npg) estimates w ~ G^-1
grad J and reports the Fisher metric G; at an update point the actor takes the step
theta <- Pi_Theta^G(theta + alpha w) (paper eq. 6). Per transition the agent either hands
(phi_t, psi_t, r_t, ...) to an incremental critic (sarsa, which also folds psi_t into its
Fisher estimate at episode time t) or appends (phi_t, e_t, a_t, r_t) to the episode's arrays
for an episodic one, which scores the whole episode in one vectorised pass at its end.
Update points: every ``update_every`` steps (incremental critics only) or after every
``update_episodes`` episodes. It owns no simulator and no random generator: the caller
samples a_t = policy.sample(theta, e_t, rng) itself, so an in-process loop and ROS topic
callbacks drive it identically. Usage:

    agent.begin_episode()
    for each step: agent.observe(phi, e, a, r, phi_next, e_next, a_next, done)
    agent.end_episode()       # also after a time-limit truncation (done=False)

Numerics (pnac_ros.core.numerics; counters in ``agent.numerics``). A transition that fails
the door (non-finite, or above ``reward_bound`` / ``feature_bound``), or whose Sarsa
update is undone, is skipped: as if it had not been observed (no step of the episode
clock t, of gamma^t or of the return; only ``done`` is taken), so the in-process runner
and the ROS learner, which make the same calls, stay identical. An episodic critic's
update that is undone drops that episode from learning: it neither feeds the critic nor
counts toward ``update_episodes`` (its return is still recorded).
Update points (the actor step, its numerics checks, settling and the step size):
pnac_ros.core.agent_update.
"""

from typing import Any

import numpy as np
from pnac_ros.core import agent_transition, agent_update
from pnac_ros.core.actor import Actor, ActorStep
from pnac_ros.core.agent_config import AgentConfig, check_config
from pnac_ros.core.agent_state import agent_state, load_agent_state
from pnac_ros.core.array_types import ArrayLike, FloatArray, State, StateIn
from pnac_ros.core.critics import make_critic
from pnac_ros.core.episode import EpisodeBuffer
from pnac_ros.core.numerics import Door, Numerics, NumericsError
from pnac_ros.core.policy import GaussianLinearPolicy
from pnac_ros.core.schedules import Schedule
from pnac_ros.core.step_size import StepData

__all__ = ['AgentConfig', 'NACAgent', 'STATUSES']

STATUSES = ('unconstrained', 'inside', 'projected', 'projection_failed', 'verification_failed',
            'step_not_finite', 'no_estimate', 'not_settled', 'update_rejected',
            'not_significant')


class NACAgent:
    """
    The PNAC learner: policy score, a critic with its Fisher metric, and the actor.

    Shapes: theta (n,) with n = policy.n_params, A (m, n), b (m,); per step phi (n_phi,),
    e (policy.n_features,), a (policy.n_actions,); G (n, n).
    """

    episode: int
    steps: int
    since_update: int
    episodes_since_update: int
    t: int
    rho: float
    done: bool
    ep_return: float
    ep_disc_return: float
    returns: list[float]
    disc_returns: list[float]
    # theta, status, episode and feasible of every update point (the latest history_len)
    history: dict[str, list[Any]]
    _next_score: tuple[FloatArray, FloatArray, FloatArray] | None
    last_w: FloatArray | None

    def __init__(self, policy: GaussianLinearPolicy, theta0: ArrayLike, n_phi: int,
                 config: AgentConfig | None = None, A: ArrayLike | None = None,
                 b: ArrayLike | None = None) -> None:
        self.policy = policy
        self.config = config = config if config is not None else AgentConfig()
        check_config(config)
        n = policy.n_params
        self.critic = make_critic(config, n_phi, policy)
        if config.update_every != 'episode' and not self.critic.incremental:
            raise ValueError(f'update_every {config.update_every!r} (steps) needs an '
                             f'incremental critic (sarsa), not {config.critic!r}')
        self.actor = Actor(n, config.variant, config.actor_alpha, A, b, config.normalise,
                           config.trust_region, config.solver, config.kl_episode)
        # episode lengths T and contributions u_i for the step's size (core.step_size)
        self.step_data = StepData(n, n_phi, config.gamma, (config.window or n + 1)
                                  if config.critic == 'enac' else 0, config.ridge)
        self.buffer = EpisodeBuffer(n_phi, policy.n_features, policy.n_actions)
        shapes = {'phi': (n_phi,), 'e': (policy.n_features,), 'a': (policy.n_actions,)}
        self._shapes = {**shapes, **{k + '_next': v for k, v in shapes.items()}}
        self.numerics = Numerics(config.numerics_error_after)
        self.door = Door(config.reward_bound, config.feature_bound, config.bound_multiple)
        theta0 = np.array(theta0, dtype=float)
        if theta0.shape != (n,) or not np.all(np.isfinite(theta0)):
            raise ValueError(f'theta0 must be a finite vector of shape ({n},)')
        if config.variant != 'nac' and not self.actor.is_feasible(theta0):
            raise ValueError(f'theta0 is outside the safe region A theta <= b; '
                             f'{config.variant!r} needs a safe start')
        self._theta = theta0
        self._next_score = None
        self.last_w = None                  # w of the latest update point's estimate
        self.episode = self.steps = self.since_update = self.episodes_since_update = 0
        self.t, self.rho, self.done = 0, 1.0, False
        self.in_episode = False
        self.ep_return = self.ep_disc_return = 0.0
        self.history = {'theta': [], 'status': [], 'episode': [], 'feasible': []}
        self.returns, self.disc_returns = [], []

    @property
    def theta(self) -> FloatArray:
        """Return the current policy parameters theta_k (a copy)."""
        return self._theta.copy()

    @property
    def w(self) -> FloatArray | None:
        """Return the critic's current natural-gradient estimate w, or None."""
        est = self.critic.estimate()
        return None if est is None else est.w

    @property
    def G(self) -> FloatArray | None:
        """Return the Fisher metric G the projection would use now, or None."""
        est = self.critic.estimate()
        return None if est is None else est.G

    def set_step_sizes(self, actor_alpha: Schedule, critic_alpha: Schedule) -> None:
        """Change the actor's (and the critic's own, if any) step-size schedules."""
        self.actor.alpha = actor_alpha
        self.critic.set_alpha(critic_alpha)

    def set_theta(self, theta: ArrayLike) -> None:
        """
        Move to theta at once (an operator's roll-back): theta_k := theta.

        For pnac and pnac-e theta must lie inside A theta <= b. The episode in progress is
        discarded and the critic forgets what it gathered for the old theta (as after an
        actor step), so the next natural-gradient estimate is of theta alone.
        """
        theta = np.array(theta, dtype=float)
        if theta.shape != self._theta.shape or not np.all(np.isfinite(theta)):
            raise ValueError(f'theta must be a finite vector of shape {self._theta.shape}')
        if self.config.variant != 'nac' and not self.actor.is_feasible(theta):
            raise ValueError('theta is outside the safe region A theta <= b')
        if self.in_episode:
            self.abort_episode()
        self._theta, self._next_score = theta, None
        self.since_update = self.episodes_since_update = 0
        self.critic.on_policy_update()
        self.step_data.on_policy_update()

    def shrink_steps(self, factor: float) -> float:
        """Multiply the actor's step_scale by factor in (0, 1] (a failed candidate)."""
        return agent_update.shrink_steps(self.actor, factor)

    def grow_steps(self, factor: float, ceiling: float = 1.0) -> float:
        """Multiply step_scale by factor >= 1, up to ceiling <= 1 (a deployed candidate)."""
        return agent_update.grow_steps(self.actor, factor, ceiling)

    def begin_episode(self) -> None:
        """Start an episode: restart the episode clock t and the critic's trace."""
        if self.in_episode:
            raise RuntimeError('begin_episode() called twice; call end_episode() first')
        self.critic.begin_episode()
        self.buffer.clear()
        self.in_episode, self.done = True, False
        self.t, self.rho = 0, 1.0
        self.ep_return = self.ep_disc_return = 0.0

    def observe(self, phi: ArrayLike, e: ArrayLike, a: ArrayLike, r: float,
                phi_next: ArrayLike | None = None, e_next: ArrayLike | None = None,
                a_next: ArrayLike | None = None, done: bool = False) -> ActorStep | None:
        """
        Learn from one transition; returns the ActorStep if theta was updated, else None.

        ``phi`` are the critic's state features, ``e`` the policy features, ``a`` the action
        sampled from pi(. | s, theta) (unclipped).  The next-step arguments are ignored when
        ``done`` (terminal) and by the episodic critics; after done only ``end_episode`` may
        follow.  For a time-limit truncation pass ``a_next=None``: the Sarsa target
        bootstraps from E_a[Q(s', a)] = v^T phi(s') (E[psi] = 0).
        """
        if not self.in_episode or self.done:
            raise RuntimeError('observe() outside an episode: call begin_episode() first')
        r = float(r)
        arr = self._array
        named = [('phi', arr('phi', phi)), ('e', arr('e', e)), ('a', arr('a', a))]
        incremental = self.critic.incremental
        if incremental and not done:
            named.append(('phi_next', arr('phi_next', phi_next)))
            if a_next is not None:
                named += [('e_next', arr('e_next', e_next)), ('a_next', arr('a_next', a_next))]
        reason, m = self.door.check(r, named)
        if reason is not None:
            return self._skip('transition', reason, done)
        self.numerics.accept('transition')
        if incremental:
            try:
                with np.errstate(over='ignore', invalid='ignore'):
                    agent_transition.step_incremental(self, phi, e, a, r, phi_next,
                                                      e_next, a_next, done)
            except NumericsError as exc:
                return self._skip('update', str(exc), done)
            self.numerics.accept('update')
        else:
            self.buffer.append(named[0][1], named[1][1], named[2][1], r)
        self.door.admit(r, m)
        self.ep_return += r
        self.ep_disc_return += self.rho * r
        self.rho *= self.config.gamma
        self.t += 1
        self.steps += 1
        self.since_update += 1
        self.done = bool(done)
        ue = self.config.update_every
        if ue != 'episode' and self.since_update >= ue:     # type: ignore[operator]  # an int
            return self._policy_update()
        return None

    def _array(self, name: str, x: ArrayLike | None) -> FloatArray:
        """Return x as a float array of the shape of ``name`` (phi, e, a; or their _next)."""
        x = np.asarray(x, dtype=float)
        shape = self._shapes[name]
        if x.shape != shape:
            raise ValueError(f'{name} must have shape {shape}, got {x.shape}')
        return x

    def _skip(self, kind: str, reason: str, done: bool) -> ActorStep | None:
        """Count a rejected transition (or undone update); only ``done`` is taken from it."""
        self.numerics.reject(kind, f'episode {self.episode} step {self.t}: {reason}')
        self.done = bool(done)
        return None

    def end_episode(self) -> ActorStep | None:
        """Close the episode (terminal or truncated); returns the ActorStep or None."""
        if not self.in_episode:
            raise RuntimeError('end_episode() without begin_episode()')
        learned = True
        if not self.critic.incremental and self.buffer.t:
            with np.errstate(over='ignore', invalid='ignore'):
                ep = self.buffer.episode(self.policy, self._theta, self.done)
            try:
                self.critic.end_episode(ep)
                self.numerics.accept('update')
                self.step_data.add(ep)
            except NumericsError as exc:
                self.numerics.reject('update', f'episode {self.episode}: {exc}')
                learned = False
        elif self.critic.incremental and self.t:
            self.step_data.add_length(self.t)
        self.in_episode = False
        self._append(self.returns, self.ep_return)
        self._append(self.disc_returns, self.ep_disc_return)
        self.episode += 1
        if self.config.update_every == 'episode' and learned:
            self.episodes_since_update += 1
            if self.episodes_since_update >= self.config.update_episodes:
                return self._policy_update()
        return None

    def abort_episode(self) -> None:
        """Discard the episode in progress (a broken transition stream): no return, no step."""
        self.in_episode = False
        self.buffer.clear()
        self._next_score = None

    def _append(self, lst: list[Any], item: Any) -> None:
        lst.append(item)
        if len(lst) > self.config.history_len:
            del lst[0]

    def _policy_update(self) -> ActorStep | None:
        """theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k), then the critic forgets."""
        return agent_update.policy_update(self)

    def state_dict(self) -> State:
        """Flat dict of numpy arrays and Python scalars (np.savez-friendly); no generators."""
        return agent_state(self, STATUSES)

    def load_state_dict(self, state: StateIn) -> None:
        """Restore from ``state_dict`` output (config and policy must match this agent)."""
        load_agent_state(self, state, STATUSES)
