"""Learner checkpoints: exact round trip, atomic replacement, refusal of a foreign one."""

import numpy as np
from pnac_ros.config import checkpoint
from pnac_ros.config.params import agent_config, load_parameters
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.run_config import load_region
from pnac_ros.core import NACAgent
import pytest


def _agent(**overrides):
    p = load_parameters('ubot.yaml', overrides=overrides)
    spec, region, theta0 = load_region(p)
    policy = spec.make_policy(p['sigma'])
    return p, region, NACAgent(policy, theta0, spec.n_baseline, agent_config(p),
                               region.A, region.b)


def _train(agent, episodes, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(episodes):
        agent.begin_episode()
        phi, e = rng.normal(size=5), rng.normal(size=2)
        for t in range(40):
            a = agent.policy.sample(agent.theta, e, rng)
            phi2, e2 = rng.normal(size=5), rng.normal(size=2)
            a2 = agent.policy.sample(agent.theta, e2, rng)
            agent.observe(phi, e, a, -float(e @ e), phi2, e2, a2)
            phi, e = phi2, e2
        agent.observe(phi, e, a2, -1.0, done=True)
        agent.end_episode()


def _same(a, b):
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        assert np.array_equal(np.asarray(sa[k]), np.asarray(sb[k])), k


CRITIC_SETTINGS = {'sarsa': {'critic': 'sarsa'}, 'enac': {'critic': 'enac', 'window': 4},
                   'lstd': {'critic': 'lstd', 'forgetting': 0.5},
                   'npg': {'critic': 'npg', 'update_episodes': 2}}


@pytest.mark.parametrize('critic', sorted(CRITIC_SETTINGS))
def test_round_trip_restores_the_whole_agent_and_the_continuation(tmp_path, critic):
    settings = dict(CRITIC_SETTINGS[critic], warmup_episodes=0)
    p, region, agent = _agent(**settings)
    theta0 = agent.theta
    _train(agent, 5)
    path = tmp_path / 'ckpt.npz'
    checkpoint.save(path, agent, p, region, next_episode=5)
    _, _, fresh = _agent(**settings)
    assert checkpoint.load(path, fresh, p, region) == 5
    _same(agent, fresh)
    assert fresh.theta.tolist() != theta0.tolist()      # trained: not the initial gains
    _train(agent, 3, seed=9)                    # both continue identically
    _train(fresh, 3, seed=9)
    _same(agent, fresh)
    assert agent.history['theta'][-1].tolist() == fresh.history['theta'][-1].tolist()


def test_a_checkpoint_of_another_run_is_refused(tmp_path):
    p, region, agent = _agent()
    _train(agent, 2)
    path = tmp_path / 'ckpt.npz'
    checkpoint.save(path, agent, p, region, next_episode=2)
    q, _, other = _agent(seed=7)
    with pytest.raises(ConfigError, match=r'ckpt.npz: meta.seed is .*another run'):
        checkpoint.load(path, other, q, region)
    q, _, other = _agent(algorithm='nac')
    with pytest.raises(ConfigError, match='meta.algorithm'):
        checkpoint.load(path, other, q, region)
    (tmp_path / 'junk.npz').write_bytes(b'not a checkpoint')
    with pytest.raises(ConfigError, match='junk.npz: not a readable checkpoint'):
        checkpoint.load(tmp_path / 'junk.npz', agent, p, region)


def test_unsafe_gains_in_a_checkpoint_are_not_resumed(tmp_path):
    p, region, agent = _agent()
    agent._theta = np.array([500.0, 6.0])
    checkpoint.save(tmp_path / 'ckpt.npz', agent, p, region, next_episode=1)
    _, _, fresh = _agent()
    with pytest.raises(ConfigError, match='outside the safe region; not resumed'):
        checkpoint.load(tmp_path / 'ckpt.npz', fresh, p, region)


def test_a_save_that_fails_midway_leaves_the_old_checkpoint(tmp_path, monkeypatch):
    p, region, agent = _agent()
    path = tmp_path / 'ckpt.npz'
    checkpoint.save(path, agent, p, region, next_episode=0)
    before = path.read_bytes()
    _train(agent, 1)

    def torn(f, **arrays):
        f.write(b'PK half a file')
        raise OSError('disk full')
    monkeypatch.setattr(checkpoint.np, 'savez', torn)
    with pytest.raises(OSError, match='disk full'):
        checkpoint.save(path, agent, p, region, next_episode=1)
    assert path.read_bytes() == before
    assert [x.name for x in tmp_path.iterdir()] == ['ckpt.npz']     # no temporary left


def test_a_save_removes_temporaries_that_a_kill_left_behind(tmp_path):
    p, region, agent = _agent()
    path = tmp_path / 'ckpt.npz'
    (tmp_path / 'ckpt.npz.k3j9x1.tmp').write_bytes(b'PK torn by SIGKILL')
    (tmp_path / 'other.npz.abc.tmp').write_bytes(b'not ours')
    checkpoint.save(path, agent, p, region, next_episode=0)
    assert sorted(x.name for x in tmp_path.iterdir()) == ['ckpt.npz', 'other.npz.abc.tmp']
