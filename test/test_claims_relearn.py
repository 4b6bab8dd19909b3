"""`pnac relearn` claims that had no test: update_every > 0, --tolerance, exit 2."""

import json
import os

from bag_helpers import copy_bag
from pnac_ros.bags.reader import decode, read_bag
from pnac_ros.cli import main
from pnac_ros.config.regions import config_path
from processes import Bringup
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray
import yaml

SARSA = {'critic': 'sarsa', 'gamma': 0.98, 'critic_alpha': 0.001, 'normalise': 'fisher',
         'update_every': 300, 'warmup_episodes': 0, 'actor_alpha': 0.1,
         'actor_alpha_tau': 0.0}


@pytest.fixture(scope='module')
def sarsa_bag(tmp_path_factory):
    """Record a single-process uBot run: 2 episodes, sarsa updating every 300 steps."""
    from domain_coordinator import domain_id
    folder = tmp_path_factory.mktemp('relearn')
    data = yaml.safe_load(config_path('ubot.yaml').read_text())
    data['learner']['ros__parameters'].update(SARSA)
    data.setdefault('controller', {}).setdefault('ros__parameters', {})[
        'max_gains_rate'] = 1000.0                                      # none rejected
    (folder / 'sarsa.yaml').write_text(yaml.safe_dump(data))
    with domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1',
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   ROS_LOG_DIR=str(folder / 'ros_logs'))
        run = Bringup(['--single-process', '--episodes', '2', '--params',
                       str(folder / 'sarsa.yaml'), '--out', str(folder / 'run')], env)
        assert run.wait(100) == 0, '\n'.join(run.lines)
    return folder / 'run' / 'run.mcap'


def _relearn(capsys, *args):
    code = main(['relearn', *[str(a) for a in args]])
    out = capsys.readouterr()
    return code, out.out, out.err


def _recorded_gains(path):
    return [(decode(m).layout.dim[0].label, list(decode(m).data))
            for m in read_bag(path, topics=('/pnac/gains',)).messages]


@pytest.mark.timeout(120)
def test_relearn_reproduces_a_run_with_updates_in_the_middle_of_episodes(sarsa_bag, capsys):
    recorded = _recorded_gains(sarsa_bag)
    middle = [i for i, (label, _) in enumerate(recorded) if 'transition=' in label]
    assert len(middle) >= 10, [label for label, _ in recorded]   # 4000 steps / 300
    assert len({tuple(recorded[i][1]) for i in middle}) >= 10   # each update moved theta
    code, out, err = _relearn(capsys, sarsa_bag, '--json')
    assert code == 0, out + err
    result = json.loads(out)
    assert result['equal'] and result['compared'] == result['recorded'] == len(recorded)
    states = read_bag(sarsa_bag, topics=()).counts['/pnac/step']
    assert result['episodes'] == 2 and result['transitions'] == states - 2
    assert result['final_gains'] == recorded[-1][1]


def _copy_bag(src, dst, skip_metadata=(), skip_topics=(), change=None):
    """Rewrite a bag: leave out metadata records or topics; change(topic, i, data) -> data."""
    def message(topic, i, data):
        if topic in skip_topics:
            return None
        return data if change is None else change(topic, i, data)
    return copy_bag(src, dst, lambda name, record: None if name in skip_metadata else record,
                    message)


@pytest.mark.timeout(120)
def test_relearn_tolerance_decides_how_close_the_gains_must_be(sarsa_bag, tmp_path, capsys):
    recorded = _recorded_gains(sarsa_bag)
    index = next(i for i, (label, _) in enumerate(recorded) if 'transition=' in label)
    delta = 3e-8

    def nudge(topic, i, data):
        if topic != '/pnac/gains' or i != index:
            return data
        msg = deserialize_message(data, Float64MultiArray)
        msg.data[1] += delta
        return serialize_message(msg)
    bag = _copy_bag(sarsa_bag, tmp_path / 'nudged.mcap', change=nudge)
    moved = _recorded_gains(bag)[index][1][1] - recorded[index][1][1]
    assert moved == pytest.approx(delta, rel=1e-6)
    code, out, _ = _relearn(capsys, bag, '--json')          # default 1e-9
    result = json.loads(out)
    assert code == 1 and not result['equal'] and result['tolerance'] == 1e-9
    first = result['first_divergence']
    assert first['index'] == index and first['max_abs_difference'] == pytest.approx(moved)
    assert first['computed_tag'] == first['recorded_tag']     # the values, not the tag
    code, out, _ = _relearn(capsys, bag, '--tolerance', '1e-8')
    assert code == 1 and f'DIVERGED at message {index}' in out
    code, out, _ = _relearn(capsys, bag, '--tolerance', '1e-7', '--json')
    assert code == 0 and json.loads(out)['equal']
    for bad in ('0', '-1e-3', 'nan', 'x'):
        code, out, err = _relearn(capsys, bag, '--tolerance', bad)
        assert code == 2 and out == '' and '--tolerance' in err, (bad, err)


@pytest.mark.timeout(120)
def test_relearn_exits_2_on_a_bag_it_cannot_use(sarsa_bag, tmp_path, capsys):
    cases = {
        'missing.mcap': (tmp_path / 'missing.mcap', 'missing.mcap'),
        'no run metadata': (_copy_bag(sarsa_bag, tmp_path / 'no_run.mcap',
                                      skip_metadata=('pnac_run',)), 'no pnac_run metadata'),
        'no region metadata': (_copy_bag(sarsa_bag, tmp_path / 'no_region.mcap',
                                         skip_metadata=('pnac_safe_region',)),
                               'no pnac_safe_region metadata'),
        'no gains': (_copy_bag(sarsa_bag, tmp_path / 'no_gains.mcap',
                               skip_topics=('/pnac/gains',)), 'no /pnac/gains message'),
    }
    data = sarsa_bag.read_bytes()
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 2])
    cases['truncated'] = (tmp_path / 'cut.mcap', 'truncated')
    (tmp_path / 'text.mcap').write_text('not a bag\n')
    cases['not a bag'] = (tmp_path / 'text.mcap', 'text.mcap')
    for what, (path, message) in cases.items():
        code, out, err = _relearn(capsys, path)
        assert code == 2 and out == '', (what, code, out, err)
        assert err.startswith('pnac relearn: error: ') and message in err, (what, err)
        assert 'Traceback' not in err
