"""
Only the learner sets gains: a bringup run under a flood of foreign gains messages.

The flood (unauthenticated, forged, replayed gains, and tags with a non-ASCII code or a
unicode digit) starts before the learner; then the run's summary, bag and audits are
checked.
"""

import json
import os

from bag_helpers import copy_bag
from graph_helpers import CONFIG, Spinner
from pnac_ros.bags.reader import read_bag
from pnac_ros.config.regions import load_safe_region
from pnac_ros.wire import messages, qos
from pnac_ros.wire.gains_auth import GainsKey, load_key
from pnac_ros.wire.serialized import array_from_bytes
from processes import Bringup
import pytest
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.timeout(240)

EPISODES = 12       # arm reaches: two policy updates (update_episodes 5)


FORGED = 'gains episode=1 seq=99999999999999999999 mac=' + 'ab' * 32
HOSTILE = {3: 'gains episode=1 seq=99999999999999999999 mac=' + '\u00e9' * 64,
           4: 'gains episode=1 seq=\u00b2 mac=' + 'ab' * 32}


class Attacker(Node):
    """Publish foreign gains on /pnac/gains: no code, a forged code, the learner's replayed."""

    def __init__(self, inside, **kwargs):
        super().__init__('attacker', **kwargs)
        self.inside, self.sent, self.captured, self.kind = list(inside), 0, [], 0
        self.pub = self.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED)
        # This reader gets the attacker's own flood too: raw (no message object per message)
        # and deep, so that on a loaded machine the flood cannot push the learner's first
        # gains out of its queue before they are taken.
        self.create_subscription(Float64MultiArray, 'pnac/gains', self._capture, QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=50000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL), raw=True)
        self.create_timer(0.002, self._attack)

    def _capture(self, data):
        # The first of the learner's messages this reader gets, whichever episode: on a
        # loaded machine it may match the learner's latched writer only after the first
        # gains were replaced by later ones (a CI run missed episode 0 that way).
        if not self.captured and b' mac=' in data and b'seq=9999999999' not in data:
            label, values = array_from_bytes(data)
            if ' mac=' in label and label != FORGED:
                self.captured.append((label, values.tolist()))

    def _attack(self):
        self.kind = (self.kind + 1) % 5
        if self.kind == 0:
            msg = messages.array_message(self.inside, 'gains episode=1 seq=99999999999999999999')
        elif self.kind == 1:
            msg = messages.array_message(self.inside, FORGED)
        elif self.kind in HOSTILE:          # tags that once crashed the record check
            msg = messages.array_message(self.inside, HOSTILE[self.kind])
        elif self.captured:                 # a valid code, replayed from the learner
            label, values = self.captured[0]
            msg = messages.array_message(values, label)
        else:
            return
        self.pub.publish(msg)
        self.sent += 1


def _run_key(out):
    """Return the run's key bound to its run (run.json: config.run_binding), as its nodes."""
    binding = json.loads((out / 'run.json').read_text())['binding']
    assert binding.startswith('run=') and 'task=' in binding and 'region=' in binding
    return GainsKey.from_file(out / 'gains.key').bound(binding)


@pytest.fixture(scope='module')
def attacked(tmp_path_factory):
    import rclpy
    from rclpy.context import Context
    from conftest import _DomainSelector
    from domain_coordinator import domain_id
    tmp = tmp_path_factory.mktemp('attacked')
    region, theta0 = load_safe_region('arm_safe_region.yaml')
    inside = 0.5 * (theta0 + region.interior_point())      # safe, and not the learner's
    assert region.contains(inside)
    with domain_id(_DomainSelector()) as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / 'logs'),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        context = Context()
        rclpy.init(args=[], context=context, domain_id=domain)
        attacker = Attacker(inside, context=context)
        spinner = Spinner(context, [attacker])
        run = None
        try:
            spinner.wait_for(lambda: attacker.sent > 100, 30, 'the flood to start')
            # The flood and a loaded machine: every process here stalled for up to 9 s at
            # a time in stress runs (no message recorded by anyone), longer than the
            # simulator's 10 s step_timeout allows; this test is about who sets the gains.
            params = tmp / 'arm.yaml'
            params.write_text((CONFIG / 'arm.yaml').read_text()
                              + 'simulator:\n  ros__parameters:\n    step_timeout: 60.0\n')
            run = Bringup(['--task', 'arm', '--episodes', str(EPISODES), '--params',
                           str(params), '--out', str(tmp / 'run')], env)
            code = run.wait(200)
            sent = attacker.sent
        finally:
            spinner.close()
            rclpy.try_shutdown(context=context)
            if run is not None:
                run.end()          # bringup and the nodes it started that still run
    out = tmp / 'run'
    return {'code': code, 'lines': run.lines, 'out': out, 'inside': inside, 'sent': sent,
            'captured': attacker.captured,
            'summary': json.loads((out / 'summary.json').read_text()), 'logs': tmp / 'logs'}


def test_the_run_completes_under_the_flood_and_applies_only_the_learners_gains(attacked):
    s, lines = attacked['summary'], '\n'.join(attacked['lines'])
    assert attacked['code'] == 0, lines
    assert attacked['sent'] > 1000 and attacked['captured'], 'the attack did not run'
    assert s['status'] == 'completed' and s['episodes'] == EPISODES
    assert s['authentication'] == 'on' and 'gains authentication on' in lines
    key = _run_key(attacked['out'])
    # summary.json lists as published only the learner's messages, the foreign ones apart.
    assert s['foreign_gain_messages'] > 100
    assert len(s['published_gains']) == 1 + EPISODES
    assert all(' seq=' in t for t in s['published_gains_tags'])
    assert all(s['published_gains_inside']) and all(s['applied_gains_inside'])
    # Nothing foreign was applied: every applied answer equals the learner's gains.
    inside = [float(x) for x in attacked['inside']]
    assert inside not in s['applied_gains']
    assert s['applied_gains'] == [s['applied_gains'][0]] + s['published_gains']
    assert s['rejected_gain_messages'] is not None and s['rejected_gain_messages'] > 100
    # The bringup's own record check: the bag holds every gains message, all authentic.
    check = s['record_check']
    assert check['passed'] and check['record']['complete']
    assert check['record']['expected'] == 2 * (1 + EPISODES) + 1
    assert check['authentication']['applied_not_from_learner'] == 0
    assert key.source.endswith('gains.key')


def test_the_key_never_appears_in_logs_summary_or_bag(attacked):
    key = load_key(attacked['out'] / 'gains.key')
    texts = ['\n'.join(attacked['lines']), (attacked['out'] / 'summary.json').read_text()]
    texts += [p.read_text(errors='replace') for p in attacked['logs'].rglob('*') if p.is_file()]
    bag = (attacked['out'] / 'run.mcap').read_bytes()
    for secret in (key.hex(), key.hex().upper()):
        assert not any(secret in t for t in texts)
        assert secret.encode() not in bag
    assert key not in bag
    contents = read_bag(attacked['out'] / 'run.mcap', topics=[])
    assert not any(key.hex() in json.dumps(r) for r in contents.metadata.values())


def _audit(capsys, *args):
    from pnac_ros import cli
    code = cli.main(['audit', *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_audit_verifies_codes_and_completeness(attacked, capsys):
    out = attacked['out']
    code, text = _audit(capsys, out / 'run.mcap', '--key', out / 'gains.key', '--summary',
                        out / 'summary.json')
    assert code == 0, text
    assert f'{1 + EPISODES} gains messages from the learner' in text
    assert '0 applied gains not from the learner' in text and 'INCOMPLETE' not in text


def _copy_without(src, dst, drop):
    """Write a copy of the bag `src` to `dst` without the messages for which drop() holds."""
    dropped = []

    def message(topic, i, data):
        if drop(topic, data):
            dropped.append(i)
            return None
        return data
    copy_bag(src, dst, message=message)
    return len(dropped)


def test_audit_fails_a_bag_with_one_gains_message_removed(attacked, capsys, tmp_path):
    out = attacked['out']
    key, seen = _run_key(out), []
    # the learner's gains after 3 episodes, or 4 if the attacker replayed those
    cut = 'gains episode=4 ' if attacked['captured'][0][0].startswith(
        'gains episode=3 ') else 'gains episode=3 '

    def third_gains(topic, data):       # one learner message, never replayed
        if topic == '/pnac/gains':
            msg = deserialize_message(data, Float64MultiArray)
            label = msg.layout.dim[0].label
            if label.startswith(cut) and key.verify(label, list(msg.data)):
                seen.append(label)
                return True
        return False
    assert _copy_without(out / 'run.mcap', tmp_path / 'cut.mcap', third_gains) == 1
    code, text = _audit(capsys, tmp_path / 'cut.mcap', '--summary', out / 'summary.json',
                        '--key', out / 'gains.key')
    assert code == 1, text
    assert 'INCOMPLETE RECORD: missing /pnac/gains' in text
    assert 'SAFE' in text                   # still inside the region: the record is the fault
    # Removing an applied answer is found as well, and an extra message too.
    code, text = _audit(capsys, tmp_path / 'cut.mcap', '--summary', out / 'summary.json')
    assert code == 1 and 'missing /pnac/gains' in text
    summary = json.loads((out / 'summary.json').read_text())
    summary['published_gains_tags'].pop()
    summary['published_gains'].pop()
    (tmp_path / 'short.json').write_text(json.dumps(summary))
    code, text = _audit(capsys, out / 'run.mcap', '--summary', tmp_path / 'short.json')
    assert code == 1 and 'extra /pnac/gains' in text


def test_audit_names_a_bad_summary(attacked, capsys, tmp_path):
    bad = tmp_path / 'summary.json'
    bad.write_text(json.dumps({'published_gains': []}))
    code, text = _audit(capsys, attacked['out'] / 'run.mcap', '--summary', bad)
    assert code == 2 and f'{bad}: published_gains_tags: missing' in text


def test_with_the_key_foreign_gains_of_any_shape_do_not_spoil_the_audit(attacked, capsys,
                                                                        tmp_path):
    """A foreign /pnac/gains message of the wrong length: unusable without --key, counted with."""
    from rclpy.serialization import serialize_message
    out = attacked['out']
    key = _run_key(out)
    changed = []

    def shorten(topic, i, data):
        if topic == '/pnac/gains' and not changed:
            msg = deserialize_message(data, Float64MultiArray)
            if not key.verify(msg.layout.dim[0].label, list(msg.data)):
                changed.append(i)
                return serialize_message(messages.array_message([21.0, 2.0], 'gains'))
        return data
    copy_bag(out / 'run.mcap', tmp_path / 'odd.mcap', message=shorten)
    assert changed
    code, text = _audit(capsys, tmp_path / 'odd.mcap')
    assert code == 2 and '2 gains, the region has 24' in text
    code, text = _audit(capsys, tmp_path / 'odd.mcap', '--key', out / 'gains.key',
                        '--summary', out / 'summary.json')
    assert code == 0, text
    assert 'SAFE' in text and '0 applied gains not from the learner' in text
