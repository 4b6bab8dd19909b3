"""
A learner that survives its numerics (pnac_ros.core.numerics), for every critic.

Transitions with non-finite or absurd values are rejected at the agent's door and change
nothing; an update that would make a state non-finite or too large is undone exactly;
the counters say so (WARN, then ERROR after N in a row); learning goes on and still
improves the exact return of the linear plant of test/lq_plant.py.
"""

from dataclasses import asdict
import io

import lq_plant as P
import numpy as np
from pnac_ros.core import AgentConfig, Episode, Estimate, make_critic, NACAgent, NumericsError
from pnac_ros.core import SafeRegionBuilder
from pnac_ros.core.agent_state import NUMERICS_FIELDS, STEP_FIELDS
from pnac_ros.wire.messages import StepRecord
from pnac_ros.wire.transitions import TransitionLearner
import pytest
from test_critics import LEARNING

REGION = SafeRegionBuilder(['kp', 'kd']).bounds('kp', -6, 0).bounds('kd', -3, 0).build()
# As test_critics.py: each critic recovers >= 0.7 of the return in 60 episodes.
CRITICS = sorted(LEARNING)
POISONS = ('huge reward', 'nan reward', 'huge feature', 'nan e', 'inf action')


def make(name, **overrides):
    cfg = dict(LEARNING[name], actor_alpha=0.1, normalise='fisher')
    cfg.update(overrides)
    return NACAgent(P.POLICY, P.THETA, P.N_PHI, AgentConfig(**cfg), REGION.A, REGION.b)


def drive(agent, rng, n_episodes, hook=None, at_end=None):
    """Run lq_plant.drive's episodes (same draws), calling hook before each observe."""
    for k in range(n_episodes):
        x = rng.multivariate_normal(np.zeros(2), P.S0)
        agent.begin_episode()
        a = P.POLICY.sample(agent.theta, x, rng)
        for t in range(P.H):
            r = -(x @ P.Q @ x + P.RHO * a[0] ** 2)
            x2 = P.AD @ x + P.BD * a[0] + rng.multivariate_normal(np.zeros(2), P.W)
            a2 = None if t == P.H - 1 else P.POLICY.sample(agent.theta, x2, rng)
            args = (P.features(x), x, a, r, P.features(x2), x2, a2, False)
            if hook is not None:
                hook(agent, k, t, args)
            agent.observe(*args)
            x, a = x2, a2
        if at_end is not None:
            at_end(agent, k)
        agent.end_episode()


def poison(kind, args):
    """Return the transition ``args`` with one value made non-finite or absurd."""
    phi, e, a, r, phi2, e2, a2, done = args
    if kind in ('huge reward', 'nan reward'):
        r = 1e300 if kind == 'huge reward' else np.nan
    elif kind == 'huge feature':
        phi = np.where(np.arange(len(phi)) == 1, 1e200, phi)
    elif kind == 'nan e':
        e = np.array([e[0], np.nan])
    elif kind == 'inf action':
        a = np.array([np.inf])
    elif kind == 'blow-up':     # admitted by feature_bound=1e9: psi ~ 1e13 overflows G
        e = 5e6 * e
    return phi, e, a, r, phi2, e2, a2, done


def assert_same(s1, s2, skip=('numerics.',)):
    keys = [k for k in s1 if not k.startswith(skip)]
    assert keys == [k for k in s2 if not k.startswith(skip)]
    for k in keys:
        assert np.array_equal(np.asarray(s1[k]), np.asarray(s2[k])), k


def spy(critic, method, undone):
    """Record (state before, state after) of every update of ``critic`` that is undone."""
    inner = getattr(critic, method)

    def wrapped(*args):
        before = critic.state_dict()
        try:
            inner(*args)
        except NumericsError:
            undone.append((before, critic.state_dict()))
            raise
    setattr(critic, method, wrapped)


@pytest.mark.parametrize('name', CRITICS)
def test_poisoned_transitions_are_rejected_at_the_door_and_change_nothing(name):
    clean, dirty = make(name), make(name)
    drive(clean, np.random.default_rng(0), 10)

    def hook(agent, k, t, args):
        if t == 3 + 3 * k:
            before = agent.state_dict()
            assert agent.observe(*poison(POISONS[k % len(POISONS)], args)) is None
            assert_same(before, agent.state_dict())           # exactly as it was
    drive(dirty, np.random.default_rng(0), 10, hook)
    assert (dirty.numerics.rejected_transitions, dirty.numerics.rejected_updates) == (10, 0)
    assert_same(clean.state_dict(), dirty.state_dict())        # the same learning
    assert {'inside', 'projected'} & set(dirty.history['status'])
    assert dirty.numerics.level == 'OK' and 'transition rejected' in \
        dirty.numerics.last_reason


@pytest.mark.parametrize('name', CRITICS)
def test_a_nan_past_the_door_is_undone_by_the_critic(name, monkeypatch):
    agent = make(name, update_episodes=100)            # no actor step at the episode's end
    drive(agent, np.random.default_rng(1), 3)
    monkeypatch.setattr(agent.door, 'check', lambda r, arrays: (None, 0.0))   # no door
    undone = []
    spy(agent.critic, 'step' if name == 'sarsa' else 'end_episode', undone)
    drive(agent, np.random.default_rng(2), 1,
          lambda ag, k, t, args: t == 10 and ag.observe(*poison('nan reward', args)))
    assert len(undone) == 1 and agent.numerics.rejected_updates == 1
    assert_same(*undone[0])
    monkeypatch.undo()
    # Called directly, the critic undoes the update too and says so.
    before = agent.critic.state_dict()
    psi = np.array([[1.0, np.nan]])
    with pytest.raises(NumericsError, match='finite'):
        if name == 'sarsa':
            agent.critic.step(np.ones(P.N_PHI), psi[0], 1.0, np.ones(P.N_PHI), psi[0],
                              False, 0, np.ones(2))
        else:
            agent.critic.end_episode(Episode(psi, np.ones((1, 2)), np.ones((1, P.N_PHI)),
                                             np.ones(1)))
    assert_same(before, agent.critic.state_dict())
    w = agent.w
    drive(agent, np.random.default_rng(3), 4)               # and it goes on learning
    assert agent.numerics.rejected_updates == 1 and agent.numerics.level == 'OK'
    assert np.all(np.isfinite(agent.w)) and not np.array_equal(w, agent.w)


@pytest.mark.parametrize('bad', [{'r': 1e300}, {'phi': [1e200, 1.0]}])
def test_a_finite_but_absurd_transition_no_longer_poisons_sarsa(bad):
    critic = make_critic(AgentConfig(critic='sarsa', gamma=0.99, lam=0.0, critic_alpha=0.1),
                         2, P.POLICY)
    step = {'phi': [0.5, 1.0], 'psi': [0.2, -0.1], 'r': -1.0, 'phi_next': [0.4, 1.0],
            'psi_next': [0.1, 0.3], 'done': False, 't': 0, 'e': [0.5, 0.1]}
    critic.begin_episode()
    critic.step(**step)
    before = critic.state_dict()
    with pytest.raises(NumericsError, match='sarsa critic update undone'):
        critic.step(**dict(step, **bad))
    assert_same(before, critic.state_dict())
    for _ in range(300):                     # before the fix c stayed near 1e299
        critic.step(**step)
    assert np.all(np.abs(critic.td.c) < 10.0)


@pytest.mark.parametrize('name', CRITICS)
def test_an_update_that_would_blow_up_is_undone_exactly(name):
    agent = make(name, feature_bound=1e9, update_episodes=100)
    undone = []
    spy(agent.critic, 'step' if name == 'sarsa' else 'end_episode', undone)
    drive(agent, np.random.default_rng(4), 3,
          lambda ag, k, t, args: t == 20 and ag.observe(*poison('blow-up', args)))
    assert len(undone) == 3 and agent.numerics.rejected_updates == 3
    assert agent.numerics.rejected_transitions == 0               # the door let them in
    for before, after in undone:
        assert_same(before, after)
    assert 'critic update undone' in agent.numerics.last_reason


def test_an_absurd_estimate_or_theta_gives_no_actor_step(monkeypatch):
    agent = make('npg', variant='nac', normalise='none', actor_alpha=10.0,
                 update_episodes=100)
    drive(agent, np.random.default_rng(5), 2)
    before = agent.state_dict()

    def raising():
        raise np.linalg.LinAlgError('SVD did not converge')
    estimates = [lambda: Estimate(np.array([np.nan, 0.0]), np.eye(2)),
                 lambda: Estimate(np.array([1.0, 0.0]), np.full((2, 2), np.inf)),
                 lambda: Estimate(np.array([1e13, 0.0]), np.eye(2)),
                 lambda: Estimate(np.array([9e11, 0.0]), np.eye(2)),     # theta ~ 9e12
                 raising]
    for i, estimate in enumerate(estimates, 1):
        monkeypatch.setattr(agent.critic, 'estimate', estimate)
        res = agent._policy_update()
        assert res.status == 'update_rejected' and res.kept and agent.numerics.level == \
            ('WARN' if i < 5 else 'ERROR')
        assert agent.numerics.rejected_updates == i
        assert_same(before, agent.state_dict(),
                    skip=('numerics.', 'history_', 'since_update', 'episodes_since_update'))
    monkeypatch.undo()
    assert agent._policy_update().status == 'unconstrained'     # a real w: a real step
    assert agent.numerics.level == 'OK' and agent.actor.k == 1


@pytest.mark.parametrize('name', ['sarsa', 'npg'])
def test_rejections_in_a_row_warn_then_error_and_an_accepted_one_clears_them(name):
    agent = make(name, numerics_error_after=3)
    levels = []

    def hook(ag, k, t, args):
        if k == 1 and t == 10:
            for _ in range(4):
                ag.observe(*poison('nan reward', args))
                levels.append((ag.numerics.level, ag.numerics.consecutive))
        if k == 1 and t == 11:
            levels.append((ag.numerics.level, ag.numerics.consecutive))
    drive(agent, np.random.default_rng(6), 2, hook)
    assert levels == [('WARN', 1), ('WARN', 2), ('ERROR', 3), ('ERROR', 4), ('OK', 0)]
    summary = agent.numerics.summary()
    assert summary['rejected transitions'] == 4 and summary['numerics'] == 'OK'


@pytest.mark.parametrize('name', ['enac', 'lstd', 'npg'])
def test_episode_updates_undone_in_a_row_reach_error_though_transitions_pass(name):
    agent = make(name, numerics_error_after=3, feature_bound=1e9)
    levels = []                             # before each end_episode: after the last one
    drive(agent, np.random.default_rng(6), 5,
          lambda ag, k, t, args: t == 5 and k < 3 and ag.observe(*poison('blow-up', args)),
          lambda ag, k: levels.append(ag.numerics.level))
    assert levels == ['OK', 'WARN', 'WARN', 'ERROR', 'OK'] and agent.numerics.level == 'OK'
    assert agent.numerics.rejected_updates == 3 and agent.numerics.rejected_transitions == 0


@pytest.mark.timeout(120)
@pytest.mark.parametrize('name', CRITICS)
def test_after_rejections_every_critic_still_improves_the_return(name):
    grid = [np.array([a, b]) for a in np.linspace(-6, 0, 31) for b in np.linspace(-3, 0, 16)]
    J0, best = P.exact_return(P.THETA), max(P.exact_return(k) for k in grid)
    fractions = []

    def hook(ag, k, t, args):
        if t == 3 + k % 30:                                 # one poison every episode
            ag.observe(*poison(POISONS[k % len(POISONS)], args))
        if k in (10, 11, 12) and t == 30:                   # three updates that blow up
            ag.observe(*poison('blow-up', args))
        if k == 20 and t == 15:                             # a burst: ERROR
            for _ in range(5):
                ag.observe(*poison('nan reward', args))
            levels.append(ag.numerics.level)
    for seed in range(5):
        levels = []
        agent = make(name, feature_bound=1e9)
        drive(agent, np.random.default_rng(seed), 60, hook)
        assert agent.numerics.rejected_transitions == 65 and levels == ['ERROR']
        assert agent.numerics.rejected_updates == 3 and agent.numerics.level == 'OK'
        assert REGION.contains(agent.theta)
        fractions.append((P.exact_return(agent.theta) - J0) / (best - J0))
    assert np.median(fractions) >= 0.7, (name, fractions)


def test_the_counters_survive_a_checkpoint_and_older_checkpoints_still_load():
    agent = make('npg')
    drive(agent, np.random.default_rng(7), 3,
          lambda ag, k, t, args: t == 4 and ag.observe(*poison('nan reward', args)))
    buf = io.BytesIO()
    np.savez(buf, **agent.state_dict())
    buf.seek(0)
    clone = make('npg')
    clone.load_state_dict(dict(np.load(buf, allow_pickle=False)))
    assert clone.numerics == agent.numerics and clone.numerics.rejected_transitions == 3
    scales = agent.door.state_dict()
    assert clone.door.state_dict() == scales and min(scales.values()) > 0.0
    # written before the numerics fields, and so before the later step-size fields too
    old = {k: v for k, v in agent.state_dict().items()
           if not k.startswith(('numerics.', 'door.', 'step_data.'))}
    old['config'] = repr({k: v for k, v in asdict(agent.config).items()
                          if k not in NUMERICS_FIELDS + STEP_FIELDS})
    fresh = make('npg')
    fresh.load_state_dict(old)                      # written before these fields existed
    assert fresh.numerics.rejected_transitions == 0 and np.array_equal(fresh.theta,
                                                                       agent.theta)
    with pytest.raises(ValueError, match='config'):
        make('npg', state_bound=1e9).load_state_dict(old)


@pytest.mark.parametrize('name', CRITICS)
def test_the_transition_stream_and_the_in_process_loop_reject_alike(name):
    class Spec:
        features = staticmethod(lambda obs: obs)
        baseline_features = staticmethod(P.features)
    loop, node = make(name), make(name)
    stream, rng = TransitionLearner(node, Spec()), np.random.default_rng(8)
    records = []
    for k in range(6):                      # trial.py's calls; records as /pnac/step has
        x = rng.multivariate_normal(np.zeros(2), P.S0)
        loop.begin_episode()
        records.append(StepRecord(k, 0, 0.0, False, False, False, False, np.zeros(1), x))
        e, a = x, P.POLICY.sample(loop.theta, x, rng)
        for t in range(P.H):
            r = np.nan if t == 2 * k else -(x @ P.Q @ x + P.RHO * a[0] ** 2)
            x = P.AD @ x + P.BD * a[0] + rng.multivariate_normal(np.zeros(2), P.W)
            obs = np.array([x[0], np.inf]) if t == 3 * k + 1 else x
            last = t == P.H - 1
            records.append(StepRecord(k, t + 1, r, False, last, False, True, a, obs))
            a2 = None if last else P.POLICY.sample(loop.theta, x, rng)
            loop.observe(P.features(e), e, a, r, P.features(obs), obs, a2, False)
            e, a = obs, a2
        loop.end_episode()
    for rec in records:
        stream.feed(rec)
    assert loop.numerics.rejected_transitions >= 12
    assert_same(loop.state_dict(), node.state_dict(), skip=())


def test_the_numerics_fields_are_checked():
    for field, value in (('reward_bound', -1.0), ('feature_bound', np.nan),
                         ('bound_multiple', 0.5), ('state_bound', 0.0),
                         ('numerics_error_after', 0)):
        with pytest.raises(ValueError, match=field):
            make('npg', **{field: value})
    make('npg', reward_bound=np.inf, feature_bound=10.0, state_bound=np.inf)
