"""Every critic through the ROS graph: lock-step equals run_trial; relearn equals the bag."""

import json

from pnac_ros.cli import main
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import config_path
from pnac_ros.experiment.trial import run_trial
from processes import Bringup
import pytest
import yaml

EPISODES = 4
# Settings that make actor steps within EPISODES uBot episodes (eNAC: from episode 3 on).
CRITICS = {
    'sarsa': {'critic': 'sarsa', 'gamma': 0.98, 'critic_alpha': 0.001, 'normalise': 'fisher'},
    'enac': {'critic': 'enac', 'gamma': 1.0, 'window': 3, 'normalise': 'fisher'},
    'lstd': {'critic': 'lstd', 'gamma': 0.99, 'lambda': 1.0, 'forgetting': 0.5,
             'normalise': 'fisher'},
    'npg': {'critic': 'npg', 'gamma': 0.99, 'update_episodes': 1, 'normalise': 'fisher',
            'trust_region': 0.05},
}
FIXED = {'update_every': 0, 'warmup_episodes': 0, 'actor_alpha': 0.1, 'actor_alpha_tau': 0.0}


def parameter_file(path, settings):
    """Write config/ubot.yaml with the learner settings replaced; return its path."""
    data = yaml.safe_load(config_path('ubot.yaml').read_text())
    data['learner']['ros__parameters'].update(settings)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.timeout(150)
@pytest.mark.parametrize('name', sorted(CRITICS))
def test_lockstep_bringup_equals_run_trial_and_relearn_equals_the_bag(name, ros_env, tmp_path,
                                                                      capsys):
    settings = dict(FIXED, **CRITICS[name])
    params = parameter_file(tmp_path / f'{name}.yaml', settings)
    run = Bringup(['--single-process', '--episodes', str(EPISODES), '--params', str(params),
                   '--out', str(tmp_path / 'run')], ros_env)
    assert run.wait(120) == 0, '\n'.join(run.lines)
    record = run_trial(load_parameters(params), 0, EPISODES)
    moved = [s for s in record['statuses'] if s in ('inside', 'projected')]
    assert len(moved) >= 1, f'{name}: no actor step in the reference run'
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['published_gains'] == record['gains'] + [record['final_gains']]
    assert summary['returns'] == record['returns']
    assert main(['relearn', str(tmp_path / 'run' / 'run.mcap'), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['equal'] and result['compared'] == EPISODES + 1
    assert result['final_gains'] == record['final_gains']
