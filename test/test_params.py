"""ROS parameter YAML: the shared table, the merge order and errors that name file and key."""

from pnac_ros.config.params import agent_config, load_parameters, PARAMETERS
from pnac_ros.config.regions import ConfigError
import pytest

BASE = """
/**:
  ros__parameters:
    task: ubot
    seed: 3
controller:
  ros__parameters:
    sigma: 0.5
learner:
  ros__parameters:
    algorithm: pnac-e
    actor_alpha: 0.25
    critic_alpha: 0.02
    critic_alpha_tau: 100.0
    update_every: 0
"""


def write(tmp_path, text):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    return path


def test_merge_and_types(tmp_path):
    p = load_parameters(write(tmp_path, BASE))
    assert p['task'] == 'ubot' and p['seed'] == 3 and p['sigma'] == 0.5
    assert p['algorithm'] == 'pnac-e' and p['actor_alpha'] == 0.25
    assert p['gamma'] == PARAMETERS['gamma'].default        # not in the file: default
    config = agent_config(p)
    assert config.variant == 'pnac-e' and config.update_every == 'episode'
    assert config.critic_alpha == {'kind': 'decaying', 'alpha_0': 0.02, 'tau': 100.0}
    assert config.actor_alpha == 0.25


def test_overrides_win_and_none_is_ignored(tmp_path):
    p = load_parameters(write(tmp_path, BASE), overrides={'seed': 9, 'task': None})
    assert p['seed'] == 9 and p['task'] == 'ubot'


@pytest.mark.parametrize('old, new, match', [
    ('actor_alpha: 0.25', 'actor_alfa: 0.25', r'learner.ros__parameters: actor_alfa: unknown'),
    ('algorithm: pnac-e', 'algorithm: ppo', 'algorithm: must be one of'),
    ('task: ubot', 'task: cartpole', 'task: must be one of'),
    ('seed: 3', "seed: 'three'", r'/\*\*.ros__parameters: seed: expected int'),
    ('sigma: 0.5', 'sigma: -1.0', 'sigma: must be >='),
    ('sigma: 0.5', 'sigma: .inf', 'sigma: must be finite'),
    ('update_every: 0', 'update_every: true', 'update_every: expected int'),
    ('update_every: 0', 'critic: sac',
     r"critic: must be one of \['sarsa', 'enac', 'lstd', 'npg'\]"),
    ('update_every: 0', 'critic: 3', 'critic: expected str'),
    ('update_every: 0', 'update_episodes: 0', 'update_episodes: must be >= 1'),
    ('update_every: 0', 'window: -1', 'window: must be >= 0'),
    ('update_every: 0', 'forgetting: 1.5', 'forgetting: must be <= 1.0'),
    ('update_every: 0', 'ridge: -0.1', 'ridge: must be >= 0.0'),
    ('update_every: 0', 'settle_angle: 200.0', 'settle_angle: must be <= 180.0'),
    ('update_every: 0', 'trust_region: .nan', 'trust_region: must be finite'),
    ('update_every: 0', 'gamma: 1.01', 'gamma: must be <= 1.0'),
    ('learner:\n  ros__parameters:', 'learner:\n  parameters:', 'expected a ros__parameters'),
])
def test_bad_files_name_file_and_key(tmp_path, old, new, match):
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new))
    with pytest.raises(ConfigError, match=match) as err:
        load_parameters(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize('name', ['ubot.yaml', 'arm.yaml', 'ubot_paper.yaml', 'arm_paper.yaml'])
def test_shipped_parameter_files_load_with_every_value_as_written(name):
    from pathlib import Path
    import yaml
    text = (Path(__file__).resolve().parents[1] / 'config' / name).read_text()
    written = {}
    for section in ('/**', 'learner', 'controller'):        # the merge order, by hand
        written.update(yaml.safe_load(text).get(section, {}).get('ros__parameters', {}))
    assert written
    p = load_parameters(name)
    for key, value in written.items():
        assert p[key] == value, key
    for key in set(PARAMETERS) - set(written):
        assert p[key] == PARAMETERS[key].default, key
    assert p['task'] == name.split('.')[0].split('_')[0]
    config = agent_config(p)
    assert config.variant == p['algorithm'] and config.critic == p['critic']
    assert config.update_episodes == p['update_episodes']


@pytest.mark.parametrize('change, match', [
    ({'critic': 'ppo'}, 'critic must be one of'),
    ({'critic': 'npg', 'update_every': 100}, 'needs an incremental critic'),
    ({'critic': 'enac', 'window': 2}, r'window must be >= n \+ 1 = 3'),
    ({'update_episodes': 0}, 'update_episodes must be an integer >= 1'),
    ({'forgetting': -0.5}, r'forgetting must be a finite number in \[0.0, 1.0\]'),
    ({'settle_angle': float('nan')}, 'settle_angle must be a finite number'),
    ({'trust_region': -1.0}, 'trust_region must be a finite number'),
])
def test_the_agent_rejects_bad_critic_settings_naming_the_field(change, match):
    from pnac_ros.core import AgentConfig, GaussianLinearPolicy, NACAgent
    with pytest.raises(ValueError, match=match):
        NACAgent(GaussianLinearPolicy(1, 2, 1.0), [0.0, 0.0], 3, AgentConfig(**change))
