"""
pnac-ps through the ROS graph: the learner node explores in parameter space.

`pnac bringup --task two_joint --algorithm pnac-ps --episodes 24` (config/joint.yaml: one
deployment test of 8 pairs at plant episode 8). Lock-step, so the training episodes before
the test are the in-process trial's episodes bit for bit; every gains message is tagged
noise=0 and the controller applied K e exactly; the test's certificate and the deployed
gains are audited. A learner killed with SIGKILL resumes its schedule from the checkpoint
and publishes the very gains it had asked for.
"""

import json
import os
import signal

from graph_helpers import CONFIG, mean_action_residuals
import numpy as np
from pnac_ros.cli import main
from pnac_ros.config.params import load_parameters
from pnac_ros.config.run_config import load_region
from pnac_ros.experiment.param_trial import run_param_trial
from pnac_ros.wire import messages
from pnac_ros.wire.tags import seq_of
from processes import Bringup, Deadline
import pytest

EPISODES = 24
ARGS = ['--task', 'two_joint', '--algorithm', 'pnac-ps', '--episodes', str(EPISODES)]


def _params():
    return load_parameters(CONFIG / 'joint.yaml',
                           overrides={'task': 'two_joint', 'algorithm': 'pnac-ps'})


def _by_episode(summary):
    """Return [(fields, values)] of the learner's gains messages, in publication order."""
    return [(messages.parse_label(label)[1], values) for label, values in
            zip(summary['published_gains_tags'], summary['published_gains'])]


@pytest.fixture(scope='module')
def ps_run(tmp_path_factory):
    from conftest import _DomainSelector
    from domain_coordinator import domain_id
    tmp = tmp_path_factory.mktemp('pnac_ps')
    with domain_id(_DomainSelector()) as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / 'logs'),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        with Bringup(ARGS + ['--out', str(tmp / 'run')], env) as run:
            code = run.wait(200)
    assert code == 0, '\n'.join(run.lines)
    return tmp / 'run', json.loads((tmp / 'run' / 'summary.json').read_text()), run.lines


@pytest.mark.timeout(260)
def test_the_training_episodes_are_the_in_process_trials_episodes(ps_run):
    _, s, lines = ps_run
    assert s['algorithm'] == 'pnac-ps' and s['status'] == 'completed'
    assert any('pnac-ps on two_joint' in x for x in lines)
    reference = run_param_trial(_params(), 0, EPISODES)
    first_test = min(c['at_episode'] - 2 * c['episodes'] for c in s['deployments'])
    assert first_test == 8
    gains = _by_episode(s)
    for e in range(first_test):                 # the same gains, the same plant returns
        assert gains[e][0] == {'episode': e, 'noise': 0, 'seq': gains[e][0]['seq']}
        assert gains[e][1] == reference['gains'][e]
        assert s['returns'][e] == reference['returns'][e]
    # the pairs: mu + s eps, mu - s eps around one mean
    assert np.allclose(np.add(gains[0][1], gains[1][1]) / 2,
                       np.add(gains[2][1], gains[3][1]) / 2)


@pytest.mark.timeout(260)
def test_every_episode_ran_noise_free_gains_inside_the_region(ps_run):
    out, s, _ = ps_run
    spec, region, _ = load_region(_params())
    gains = {}
    for fields, values in _by_episode(s):
        assert fields['noise'] == 0 and region.contains(np.array(values))
        if 'episode' in fields:
            gains[fields['episode']] = np.array(values)
    residuals = mean_action_residuals(out / 'run.mcap', spec, gains)
    assert sorted(residuals) == list(range(EPISODES))
    assert all(len(r) == 150 for r in residuals.values())
    assert max(max(r) for r in residuals.values()) == 0.0     # K e exactly, every step


@pytest.mark.timeout(260)
def test_the_test_episodes_and_the_deployment_are_certified_and_audited(ps_run, capsys):
    out, s, _ = ps_run
    (c,) = s['deployments']
    tests = [(f, v) for f, v in _by_episode(s) if f.get('certify') == 1]
    assert [f['episode'] for f, _ in tests] == list(range(8, 24))
    assert [f['candidate'] for f, _ in tests] == [1, 0] * 8
    assert [v for f, v in tests if f['candidate']] == [c['candidate']] * 8
    assert [s['returns'][f['episode']] for f, _ in tests if f['candidate']] \
        == c['candidate_returns']
    final = _by_episode(s)[-1]
    assert final[0]['episode'] == EPISODES and final[0]['deployed'] == 1
    assert final[1] == s['deployed_gains'] == c['deployed_gains']
    assert s['record_check']['passed']
    assert main(['audit', str(out / 'run.mcap'), '--key', str(out / 'gains.key'),
                 '--summary', str(out / 'summary.json'), '--json']) == 0
    audit = json.loads(capsys.readouterr().out)
    assert audit['safe'] and audit['deployment']['ok']
    assert audit['deployment']['certificates'] == 1


@pytest.mark.timeout(300)
def test_a_killed_pnac_ps_learner_resumes_its_schedule_from_the_checkpoint(
        ros_env, tmp_path, capsys):
    out = tmp_path / 'run'
    budget = Deadline(240)
    with Bringup(ARGS + ['--respawn', '1', '--out', str(out)], ros_env) as run:
        run.wait_for(r'episode 5/24', budget.left())
        os.kill(run.pids()['learner'], signal.SIGKILL)      # a process this test started
        resumed = run.wait_for(r'resumed from .*: (\d+) episodes told, mean .*, next '
                               r'episode (\d+)', budget.left())
        assert run.wait(budget.left()) == 0, '\n'.join(run.lines)
    s = json.loads((out / 'summary.json').read_text())
    assert s['status'] == 'completed' and s['episodes'] == EPISODES
    told, next_episode = int(resumed.group(1)), int(resumed.group(2))
    assert told == next_episode >= 4           # no test before episode 8: all told
    gains = _by_episode(s)
    epoch = seq_of(s['published_gains_tags'][0]) >> 32
    killed = [(f, v) for f, v in gains if f['seq'] >> 32 == epoch]
    (first, values), = [(f, v) for f, v in gains if f.get('resumed')]
    # the killed learner published the gains of its checkpoint's episode, or was killed
    # between the checkpoint and that publication: then it is the next one
    assert first['episode'] == next_episode in (killed[-1][0]['episode'],
                                                killed[-1][0]['episode'] + 1)
    if first['episode'] == killed[-1][0]['episode']:
        assert values == killed[-1][1]          # the very gains it had asked for
    # and they are the uninterrupted in-process run's (lock-step; every episode before
    # was told, no test before episode 8): the schedule resumed whole
    assert values == run_param_trial(_params(), 0, EPISODES)['gains'][next_episode]
    spec, region, _ = load_region(_params())
    assert all(f['noise'] == 0 and region.contains(np.array(v)) for f, v in gains)
    assert main(['audit', str(out / 'run.mcap'), '--key', str(out / 'gains.key'),
                 '--summary', str(out / 'summary.json'), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['safe']


def test_relearn_refuses_a_pnac_ps_bag_by_name(ps_run, capsys):
    out, _, _ = ps_run
    assert main(['relearn', str(out / 'run.mcap')]) != 0
    assert 'a pnac-ps run' in capsys.readouterr().err
