"""The safe-region YAML loader: a valid file loads; every kind of bad input names file and key."""

from pathlib import Path

import numpy as np
from pnac_ros.config.regions import config_path, ConfigError, load_safe_region
import pytest

VALID = """
safe_region:
  gains: [kp, kd]
  constraints:
    - {bounds: kp, lower: 10.0, upper: 60.0}
    - {bounds: kd, lower: 0.5, upper: 8}
    - {l1_pair: [kp, kd], limit: 65.0}
    - {row: {kp: 1.0, kd: 4.0}, upper: 80.0, label: energy budget}
  initial_gains: {kp: 20.0, kd: 3.0}
"""


def write(tmp_path, text, name='region.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_valid_file_loads(tmp_path):
    region, theta0 = load_safe_region(write(tmp_path, VALID))
    assert region.gain_names == ['kp', 'kd']
    assert region.A.shape == (9, 2)
    assert region.row_labels[-1] == 'energy budget'
    assert np.array_equal(theta0, [20.0, 3.0]) and region.contains(theta0)
    assert not region.contains([62.0, 3.0]) and not region.contains([59.0, 6.0])


@pytest.mark.parametrize('old, new, match', [
    ('safe_region:', 'region:', 'missing top-level key safe_region'),
    ('gains: [kp, kd]', 'gains: [kp, kp]', 'safe_region.gains: names repeat'),
    ('gains: [kp, kd]', 'gains: kp', 'safe_region.gains: expected a list'),
    ('{bounds: kp, lower: 10.0, upper: 60.0}', '{bounds: ki, lower: 1, upper: 2}',
     r'constraints\[0\].bounds: unknown gain .ki.'),
    ('lower: 10.0, upper: 60.0', 'lower: 10.0, upper: .nan', r'constraints\[0\].upper'),
    ('lower: 10.0, upper: 60.0', "lower: 10.0, upper: 'sixty'", 'expected a finite number'),
    ('lower: 10.0, upper: 60.0', 'lower: 60.0, upper: 10.0', 'not below'),
    ('{l1_pair: [kp, kd], limit: 65.0}', '{l1_pair: [kp], limit: 65.0}', 'two gains'),
    ('{l1_pair: [kp, kd], limit: 65.0}', '{l1_pair: [kp, kd]}', 'needs a limit'),
    ('{l1_pair: [kp, kd], limit: 65.0}', '{l1_pair: [kp, kd], limit: 6, upper: 3}',
     "unknown key 'upper'"),
    ('upper: 80.0, label', 'lower: 80.0, label', "unknown key 'lower'"),
    ('{kp: 20.0, kd: 3.0}', '{kp: 20.0}', 'initial_gains: expected a value for every'),
    ('{kp: 20.0, kd: 3.0}', '{kp: 70.0, kd: 3.0}', r'outside the safe region \(violates kp'),
    ('    - {bounds: kd, lower: 0.5, upper: 8}\n    - {l1_pair: [kp, kd], limit: 65.0}\n', '',
     'unbounded along'),
    ('lower: 10.0, upper: 60.0', 'lower: 79.0, upper: 90.0', 'empty'),
    ('  initial_gains', '  initial_gain', 'safe_region.initial_gain: unknown key'),
    ('constraints:', 'constraints: []\n  other:', 'unknown key'),
])
def test_bad_files_name_file_and_key(tmp_path, old, new, match):
    assert old in VALID
    path = write(tmp_path, VALID.replace(old, new))
    with pytest.raises(ConfigError, match=match) as err:
        load_safe_region(path)
    assert str(path) in str(err.value)


def test_not_yaml_and_missing_file(tmp_path):
    path = write(tmp_path, 'safe_region: [unclosed')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_safe_region(path)
    with pytest.raises(ConfigError, match='no_such_region.yaml: no such file'):
        load_safe_region('no_such_region.yaml')


def test_package_config_files_resolve_by_name():
    for path in sorted((Path(__file__).resolve().parents[1] / 'config').glob('*_region.yaml')):
        assert config_path(path.name).resolve() == path.resolve()
        region, theta0 = load_safe_region(path.name)
        assert theta0 is None or region.contains(theta0)
