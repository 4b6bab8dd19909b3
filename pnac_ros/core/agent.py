"""
PNAC-Sarsa as a pure, deterministic, transition-driven learner (paper sec. 9, notes sec. 3).

Per transition (s_t, a_t, r_t, s_{t+1}, a_{t+1}) the agent computes psi_t = score(theta, e_t,
a_t), folds psi_t (or e_t) into the Fisher estimate G at episode time t, takes one
Sarsa(lambda) critic step, and every ``update_every`` steps (or at each episode end) takes
the actor step theta <- Pi_Theta^G(theta + alpha w).  It owns no simulator and no random
generator: the caller samples a_t = policy.sample(theta, e_t, rng) itself, so an in-process
simulator loop and ROS topic callbacks (state features, applied action, reward) drive it
identically.  Usage:

    agent.begin_episode()
    for each step: agent.observe(phi, e, a, r, phi_next, e_next, a_next, done)
    agent.end_episode()       # also after a time-limit truncation (done=False)
"""

from dataclasses import asdict, dataclass

import numpy as np

from pnac_ros.core.actor import Actor
from pnac_ros.core.critic import SarsaCritic
from pnac_ros.core.fisher import FisherEstimate

__all__ = ['AgentConfig', 'NACSarsaAgent', 'STATUSES']

STATUSES = ('unconstrained', 'inside', 'projected', 'projection_failed', 'verification_failed',
            'step_not_finite')
_PARTS = ('critic', 'fisher', 'actor')


@dataclass
class AgentConfig:
    """
    Hyper-parameters (names as in the paper; schedules as numbers or dicts).

    ``update_every`` is 'episode' or a step count; ``warmup_episodes`` episodes pass before
    the first actor step; ``fisher_discounted`` None means "same as ``unbiased``";
    ``history_len`` bounds the stored update and return history.
    """

    gamma: float = 0.99
    lam: float = 1.0
    critic_alpha: object = 0.01
    actor_alpha: object = 0.01
    variant: str = 'pnac'
    unbiased: bool = True
    normalise: str = 'none'
    update_every: object = 'episode'
    warmup_episodes: int = 0
    w_after_update: str = 'keep'
    w_decay: float = 0.5
    fisher_beta: float = 1.0
    fisher_mu: object = 0.01
    fisher_discounted: object = None
    fisher_closed_form: bool = False
    fisher_reset_on_update: bool = False
    history_len: int = 100000


class NACSarsaAgent:
    """The PNAC-Sarsa learner: policy score, critic, Fisher estimate and actor (sec. 9)."""

    def __init__(self, policy, theta0, n_phi, config=None, A=None, b=None):
        self.policy = policy
        self.config = config = config if config is not None else AgentConfig()
        n = policy.n_params
        ue = config.update_every
        if ue != 'episode' and (isinstance(ue, bool) or not isinstance(ue, int) or ue < 1):
            raise ValueError(f"update_every must be 'episode' or an int >= 1, got {ue!r}")
        if int(config.history_len) < 1 or int(config.warmup_episodes) < 0:
            raise ValueError('history_len must be >= 1 and warmup_episodes >= 0')
        self.critic = SarsaCritic(n_phi, n, config.gamma, config.lam, config.critic_alpha,
                                  config.unbiased, config.w_after_update, config.w_decay)
        disc = config.unbiased if config.fisher_discounted is None else \
            config.fisher_discounted
        self.fisher = FisherEstimate(n, config.fisher_beta, config.fisher_mu,
                                     config.gamma if disc else None,
                                     policy if config.fisher_closed_form else None,
                                     config.fisher_reset_on_update)
        self.actor = Actor(n, config.variant, config.actor_alpha, A, b, config.normalise)
        theta0 = np.array(theta0, dtype=float)
        if theta0.shape != (n,) or not np.all(np.isfinite(theta0)):
            raise ValueError(f'theta0 must be a finite vector of shape ({n},)')
        if config.variant != 'nac' and not self.actor.is_feasible(theta0):
            raise ValueError(f'theta0 is outside the safe region A theta <= b; '
                             f'{config.variant!r} needs a safe start')
        self._theta = theta0
        self._next_score = None
        self.episode = self.steps = self.since_update = 0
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
        """Return the critic's natural-gradient estimate (a copy of critic.w)."""
        return self.critic.w

    @property
    def G(self):
        """Return the Fisher estimate G used by the projection (a copy)."""
        return self.fisher.G.copy()

    def begin_episode(self):
        """Start an episode: zero the critic trace and restart the episode clock t."""
        if self.in_episode:
            raise RuntimeError('begin_episode() called twice; call end_episode() first')
        self.critic.begin_episode()
        self.in_episode = True
        self.ep_return = self.ep_disc_return = 0.0

    def observe(self, phi, e, a, r, phi_next=None, e_next=None, a_next=None, done=False):
        """
        Learn from one transition; returns the ActorStep if theta was updated, else None.

        ``phi`` are the critic's state features, ``e`` the policy features, ``a`` the action
        sampled from pi(. | s, theta) (unclipped).  The next-step arguments are ignored when
        ``done`` (terminal); after done only ``end_episode`` may follow.  For a time-limit
        truncation pass ``a_next=None``: the target bootstraps from the expected value
        E_a[Q(s', a)] = v^T phi(s') (E[psi] = 0), so no action is drawn for the last state.
        """
        if not self.in_episode or not self.critic.in_episode:
            raise RuntimeError('observe() outside an episode: call begin_episode() first')
        t, rho = self.critic.t, self.critic.rho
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
        self.critic.step(phi, psi, r, phi_next, psi_next, bool(done))
        self.fisher.update(psi=psi, t=t, e=e)
        self.ep_return += float(r)
        self.ep_disc_return += rho * float(r)
        self.steps += 1
        self.since_update += 1
        ue = self.config.update_every
        if ue != 'episode' and self.since_update >= ue:
            return self._policy_update()
        return None

    def end_episode(self):
        """Close the episode (terminal or truncated); returns the ActorStep or None."""
        if not self.in_episode:
            raise RuntimeError('end_episode() without begin_episode()')
        self.in_episode = False
        self.critic.in_episode = False
        self._append(self.returns, self.ep_return)
        self._append(self.disc_returns, self.ep_disc_return)
        self.episode += 1
        if self.config.update_every == 'episode':
            return self._policy_update()
        return None

    def abort_episode(self):
        """Discard the episode in progress (a broken transition stream): no return, no step."""
        self.in_episode = False
        self.critic.in_episode = False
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

    def _policy_update(self):
        """theta_{k+1} = Pi_Theta^G(theta_k + alpha_k w_k), then the w and G options."""
        self.since_update = 0
        if self.episode < self.config.warmup_episodes:
            return None
        res = self.actor.step(self._theta, self.critic.w, self.fisher.G)
        self._theta = res.theta.copy()
        self._next_score = None
        self.critic.on_policy_update()
        self.fisher.on_policy_update()
        for key, item in (('theta', res.theta.copy()), ('status', res.status),
                          ('episode', self.episode), ('feasible', res.feasible)):
            self._append(self.history[key], item)
        return res

    def state_dict(self):
        """Flat dict of numpy arrays and Python scalars (np.savez-friendly); no generators."""
        out = {'theta': self._theta.copy(), 'episode': self.episode, 'steps': self.steps,
               'since_update': self.since_update, 'in_episode': self.in_episode,
               'ep_return': self.ep_return, 'ep_disc_return': self.ep_disc_return,
               'returns': np.array(self.returns, dtype=float),
               'disc_returns': np.array(self.disc_returns, dtype=float),
               'history_theta': np.array(self.history['theta'], dtype=float).reshape(
                   -1, self.policy.n_params),
               'history_status': np.array([STATUSES.index(s) for s in self.history['status']],
                                          dtype=int),
               'history_episode': np.array(self.history['episode'], dtype=int),
               'history_feasible': np.array([-1 if f is None else int(f)
                                             for f in self.history['feasible']], dtype=int)}
        for part in _PARTS:
            for key, value in getattr(self, part).state_dict().items():
                out[f'{part}.{key}'] = value
        for key, value in self.policy.state_dict().items():
            out[f'policy.{key}'] = value
        out['config'] = repr(asdict(self.config))
        return out

    def load_state_dict(self, state):
        """Restore from ``state_dict`` output (config and policy must match this agent)."""
        if str(state['config']) != repr(asdict(self.config)):
            raise ValueError('state config does not match this agent')
        self.policy.load_state_dict({k[7:]: v for k, v in state.items()
                                     if k.startswith('policy.')})
        for part in _PARTS:
            p = f'{part}.'
            getattr(self, part).load_state_dict(
                {k[len(p):]: v for k, v in state.items() if k.startswith(p)})
        theta = np.array(state['theta'], dtype=float)
        if theta.shape != self._theta.shape or not np.all(np.isfinite(theta)):
            raise ValueError(f'state theta must be finite with shape {self._theta.shape}')
        self._theta = theta
        self._next_score = None
        self.episode, self.steps = int(state['episode']), int(state['steps'])
        self.since_update = int(state['since_update'])
        self.in_episode = bool(state['in_episode'])
        self.ep_return, self.ep_disc_return = float(state['ep_return']), \
            float(state['ep_disc_return'])
        self.returns = [float(x) for x in state['returns']]
        self.disc_returns = [float(x) for x in state['disc_returns']]
        self.history = {
            'theta': [np.array(x, dtype=float) for x in state['history_theta']],
            'status': [STATUSES[int(i)] for i in state['history_status']],
            'episode': [int(i) for i in state['history_episode']],
            'feasible': [None if int(f) < 0 else bool(f) for f in state['history_feasible']]}
