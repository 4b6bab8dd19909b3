"""pnac joint-region's coupled check: velocity limits from the URDF, shrinking, refusing."""

import copy
import xml.etree.ElementTree as ElementTree

import numpy as np
from pnac_ros.config.regions import load_yaml
from pnac_ros.config.task_file import parse_task
from pnac_ros.sims.urdf import robot_path
from pnac_ros.sims.urdf_region import derive
import pytest
import yaml

CHEAP = {'points': 3, 'seeds': 1}      # the cheap configuration: two joints, 1.5 s episodes


def _urdf_velocity_limits(task):
    root = ElementTree.parse(robot_path(task.robot['urdf'], 'test')).getroot()
    by_name = {j.get('name'): float(j.find('limit').get('velocity')) for j in root.iter('joint')
               if j.find('limit') is not None}
    return np.array([by_name[j] for j in task.joints])


@pytest.fixture(scope='module')
def two_joint():
    return derive('two_joint_task.yaml', **CHEAP)


def test_the_check_reads_the_urdfs_velocity_limit_and_prints_its_figures(two_joint):
    path, data = load_yaml('two_joint_task.yaml')
    limits = _urdf_velocity_limits(parse_task(data, path))
    np.testing.assert_array_equal([r['velocity_limit'] for r in two_joint['rows']], limits)
    assert two_joint['history'] == []           # nothing failed: no shrinking
    # the initial gains passed with the margin, every other point within the bounds
    assert np.all(two_joint['initial']['velocity'] <= 0.5 * limits)
    assert np.all(two_joint['worst']['corner']['velocity'] <= limits)
    assert two_joint['corners'] >= 4 and two_joint['points'] == two_joint['corners'] + 3


def test_a_corner_past_the_velocity_bound_shrinks_the_region_until_it_passes(two_joint):
    # a bound between the initial gains' peak (with margin) and the worst corner's peak
    limits = np.array([r['velocity_limit'] for r in two_joint['rows']])
    worst = two_joint['worst']['corner']['velocity'] / limits
    start = two_joint['initial']['velocity'] / limits
    j = int(np.argmax(worst))
    fraction = float(min(0.8 * worst[j], 1.0))
    assert 2 * start.max() < fraction       # the initial gains still pass with margin 0.5
    d = derive('two_joint_task.yaml', velocity_fraction=fraction, **CHEAP)
    name = two_joint['rows'][j]['joint']
    assert any(name in h and 'velocity' in h for h in d['history'])
    shrunk = [r['shrink'] for r in d['rows']]
    assert shrunk[j] < 1.0
    for fig in d['worst'].values():
        assert np.all(fig['velocity'] <= fraction * limits)
    with pytest.raises(ValueError, match=rf'joint {name}: the region fails the velocity check '
                                         r'after 0 shrinking rounds .*nothing written'):
        derive('two_joint_task.yaml', velocity_fraction=fraction, rounds=0, **CHEAP)


def test_initial_gains_that_fail_with_margin_are_refused_and_nothing_is_written(tmp_path, capsys):
    from pnac_ros.cli import main
    out = tmp_path / 'region.yaml'
    code = main(['joint-region', 'two_joint_task.yaml', '--points', '2', '--seeds', '1',
                 '--velocity-fraction', '0.05', '--write', str(out)])
    assert code == 1 and not out.exists()
    err = capsys.readouterr().err
    assert 'the initial gains fail the velocity check with a margin of 0.5' in err
    for joint in ('joint_1', 'joint_2'):    # every failing joint, not only the first
        assert f'joint {joint}: the initial gains fail the velocity check' in err
    assert 'nothing written' in err


def test_a_written_region_carries_the_model_that_auto_sigma_reads(tmp_path):
    from pnac_ros.cli import main
    out = tmp_path / 'region.yaml'
    code = main(['joint-region', 'two_joint_task.yaml', '--points', '2', '--seeds', '1',
                 '--write', str(out)])
    assert code == 0
    text = out.read_text()
    assert '--points 2 --seeds 1 --write' in text.splitlines()[1]
    data = yaml.safe_load(text)
    assert sorted(data['model']['joints']) == ['joint_1', 'joint_2']
    path, task_data = load_yaml('two_joint_task.yaml')
    task_data = copy.deepcopy(task_data)
    task_data['task']['exploration_sigma'] = 'auto'
    task_data['task']['safe_region'] = str(out)
    task = parse_task(task_data, path)
    assert np.all(task.resolve_sigma() > 0) and len(task.sigma_reasons) == 2


def test_a_faster_region_moves_only_the_velocity_rows_and_says_so(two_joint, tmp_path):
    from pnac_ros.cli import main
    from pnac_ros.config.joint_region import DESIGN, design_at_speed
    out = tmp_path / 'region.yaml'
    code = main(['joint-region', 'two_joint_task.yaml', '--points', '3', '--seeds', '1',
                 '--speed-fraction', '0.75', '--write', str(out)])
    assert code == 0
    text = out.read_text()
    assert '--speed-fraction 0.75' in text.splitlines()[1]
    assert 'step-velocity rows at v_d = 0.75 x the URDF velocity limit' in text
    limits = np.array([r['velocity_limit'] for r in two_joint['rows']])
    region = yaml.safe_load(text)['safe_region']
    rows = [c for c in region['constraints'] if 'step velocity' in c.get('label', '')]
    assert len(rows) == 2
    for row, limit in zip(rows, limits):
        kd = [v for g, v in row['row'].items() if g.startswith('kd_')][0]
        assert kd == pytest.approx(-0.75 * limit, rel=1e-3)   # v_d, to the file's digits
    # the initial gains start no faster than the default region's: 0.3 of the limit
    for r, joint in zip(two_joint['rows'], ('joint_1', 'joint_2')):
        kp, kd = (region['initial_gains'][f'{k}_{joint}'] for k in ('kp', 'kd'))
        assert r['e_max'] * kp / kd <= 0.3 * r['velocity_limit'] * (1 + 1e-3)
    assert design_at_speed(DESIGN['speed_fraction'])['initial_speed'] == DESIGN['initial_speed']
    assert design_at_speed(0.75)['initial_speed'] == pytest.approx(0.4)   # 0.3 / 0.75
    assert design_at_speed(0.25)['initial_speed'] == DESIGN['initial_speed']  # not above 0.6
    with pytest.raises(ValueError, match='speed fraction must be in'):
        design_at_speed(1.5)
    assert main(['joint-region', 'two_joint_task.yaml', '--speed-fraction', '0']) == 2
