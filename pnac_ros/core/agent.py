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
"""

import math

import numpy as np
from pnac_ros.core.actor import Actor, ActorStep
from pnac_ros.core.agent_config import AgentConfig, check_config
from pnac_ros.core.agent_state import agent_state, load_agent_state
from pnac_ros.core.checks import all_finite
from pnac_ros.core.critics import make_critic
from pnac_ros.core.episode import EpisodeBuffer

__all__ = ['AgentConfig', 'NACAgent', 'STATUSES']

STATUSES = ('unconstrained', 'inside', 'projected', 'projection_failed', 'verification_failed',
            'step_not_finite', 'no_estimate', 'not_settled')


class NACAgent:
    """The PNAC learner: policy score, a critic with its Fisher metric, and the actor."""

    def __init__(self, policy, theta0, n_phi, config=None, A=None, b=None):
        self.policy = policy
        self.config = config = config if config is not None else AgentConfig()
        check_config(config)
        n = policy.n_params
        self.critic = make_critic(config, n_phi, policy)
        if config.update_every != 'episode' and not self.critic.incremental:
            raise ValueError(f'update_every {config.update_every!r} (steps) needs an '
                             f'incremental critic (sarsa), not {config.critic!r}')
        self.actor = Actor(n, config.variant, config.actor_alpha, A, b, config.normalise,
                           config.trust_region)
        self.buffer = EpisodeBuffer(n_phi, policy.n_features, policy.n_actions)
        self._shapes = ((n_phi,), (policy.n_features,), (policy.n_actions,))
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
    def theta(self):
        """Return the current policy parameters theta_k (a copy)."""
        return self._theta.copy()

    @property
    def w(self):
        """Return the critic's current natural-gradient estimate w, or None."""
        est = self.critic.estimate()
        return None if est is None else est.w

    @property
    def G(self):
        """Return the Fisher metric G the projection would use now, or None."""
        est = self.critic.estimate()
        return None if est is None else est.G

    def set_step_sizes(self, actor_alpha, critic_alpha):
        """Change the actor's (and the critic's own, if any) step-size schedules."""
        self.actor.alpha = actor_alpha
        self.critic.set_alpha(critic_alpha)

    def begin_episode(self):
        """Start an episode: restart the episode clock t and the critic's trace."""
        if self.in_episode:
            raise RuntimeError('begin_episode() called twice; call end_episode() first')
        self.critic.begin_episode()
        self.buffer.clear()
        self.in_episode, self.done = True, False
        self.t, self.rho = 0, 1.0
        self.ep_return = self.ep_disc_return = 0.0

    def observe(self, phi, e, a, r, phi_next=None, e_next=None, a_next=None, done=False):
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
        if self.critic.incremental:
            self._step_incremental(phi, e, a, r, phi_next, e_next, a_next, done)
        else:
            for x, shape, name in zip((phi, e, a), self._shapes, ('phi', 'e', 'a')):
                if np.shape(x) != shape:
                    raise ValueError(f'{name} must have shape {shape}, got {np.shape(x)}')
            self.buffer.append(phi, e, a, r)
        self.ep_return += r
        self.ep_disc_return += self.rho * r
        self.rho *= self.config.gamma
        self.t += 1
        self.steps += 1
        self.since_update += 1
        self.done = bool(done)
        ue = self.config.update_every
        if ue != 'episode' and self.since_update >= ue:
            return self._policy_update()
        return None

    def _step_incremental(self, phi, e, a, r, phi_next, e_next, a_next, done):
        psi = self._score(e, a)
        if done:
            psi_next = None
        elif a_next is None:    # truncation: E_a[Q(s', a)] = v^T phi(s') since E[psi] = 0
            psi_next = np.zeros(self.policy.n_params)
        else:
            psi_next = self.policy.score(self._theta, e_next, a_next)
            # The next observe() usually scores this same (e, a) under the same theta.
            self._next_score = (np.array(e_next, dtype=float), np.array(a_next, dtype=float),
                                psi_next)
        self.critic.step(phi, psi, r, phi_next, psi_next, bool(done), self.t, e)

    def end_episode(self):
        """Close the episode (terminal or truncated); returns the ActorStep or None."""
        if not self.in_episode:
            raise RuntimeError('end_episode() without begin_episode()')
        if not self.critic.incremental and self.buffer.t:
            ep = self.buffer.episode(self.policy, self._theta, self.done)
            if not (all_finite(ep.psi) and all_finite(ep.phi) and all_finite(ep.r)):
                raise ValueError('the episode has non-finite features, actions or rewards')
            self.critic.end_episode(ep)
        self.in_episode = False
        self._append(self.returns, self.ep_return)
        self._append(self.disc_returns, self.ep_disc_return)
        self.episode += 1
        if self.config.update_every == 'episode':
            self.episodes_since_update += 1
            if self.episodes_since_update >= self.config.update_episodes:
                return self._policy_update()
        return None

    def abort_episode(self):
        """Discard the episode in progress (a broken transition stream): no return, no step."""
        self.in_episode = False
        self.buffer.clear()
        self._next_score = None

    def _append(self, lst, item):
        lst.append(item)
        if len(lst) > self.config.history_len:
            del lst[0]

    def _score(self, e, a):
        """Return psi(e, a) under theta, reusing the previous step's psi_next when equal."""
        cached, self._next_score = self._next_score, None
        if cached is not None and np.array_equal(cached[0], e) and np.array_equal(cached[1], a):
            return cached[2]
        return self.policy.score(self._theta, e, a)

    def _settled(self, w):
        """Return True when w is within settle_angle degrees of the previous estimate."""
        prev, self.last_w = self.last_w, w.copy()
        if self.config.settle_angle <= 0.0:
            return True
        if prev is None:
            return False
        norms = float(np.linalg.norm(w) * np.linalg.norm(prev))
        if not norms > 0.0:
            return False
        cos = min(1.0, max(-1.0, float(w @ prev) / norms))
        return math.degrees(math.acos(cos)) <= self.config.settle_angle

    def _policy_update(self):
        """theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k), then the critic forgets."""
        self.since_update = self.episodes_since_update = 0
        if self.episode < self.config.warmup_episodes:
            return None
        est = self.critic.estimate()
        if est is None or not self._settled(est.w):
            res = ActorStep(self._theta.copy(), self._theta.copy(), self.actor.k, 0.0,
                            'no_estimate' if est is None else 'not_settled',
                            self.actor.is_feasible(self._theta) if self.actor.A is not None
                            else None, 'no actor step: theta kept')
        else:
            res = self.actor.step(self._theta, est.w, est.G)
            self._theta = res.theta.copy()
            self._next_score = None
            self.critic.on_policy_update()
        for key, item in (('theta', res.theta.copy()), ('status', res.status),
                          ('episode', self.episode), ('feasible', res.feasible)):
            self._append(self.history[key], item)
        return res

    def state_dict(self):
        """Flat dict of numpy arrays and Python scalars (np.savez-friendly); no generators."""
        return agent_state(self, STATUSES)

    def load_state_dict(self, state):
        """Restore from ``state_dict`` output (config and policy must match this agent)."""
        load_agent_state(self, state, STATUSES)
