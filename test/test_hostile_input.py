"""
Hostile input costs nothing and breaks nothing: tags, codes, the gate's cheap checks, bags.

A stranger's tag may hold non-ASCII characters, digits that are not ASCII (``seq=²``:
``'²'.isdigit()`` is True and ``int('²')`` raises), a code of the wrong form, or be huge;
none of these may raise in a reader, cost an HMAC, or stop `pnac audit` from giving its
verdict.
"""

import json

from pnac_ros.bags import metadata, qos_yaml
from pnac_ros.bags.audit import audit_bag
from pnac_ros.bags.writer import BagWriter
from pnac_ros.cli import main
from pnac_ros.config.regions import load_safe_region
from pnac_ros.nodes.gate import GainsGate
from pnac_ros.wire import messages, qos, tags
from pnac_ros.wire.certificates import certificate_text, read_certificate
from pnac_ros.wire.gains_auth import create_key_file, GainsKey, learners_messages
import pytest
from rclpy.serialization import serialize_message

HOSTILE_LABELS = [
    'gains episode=1 seq=² mac=' + 'ab' * 32,             # a unicode digit
    'gains episode=1 seq=5 mac=' + 'é' * 64,             # a non-ASCII code
    'gains episode=1 seq=5 mac=' + 'AB' * 32,            # upper-case hex
    'gains episode=1 seq=5 mac=' + 'ab' * 31,            # too short
    'gains episode=1 seq=5 mac=' + 'ab' * 32 + 'x',      # too long
    'gains episode=١ seq=5 mac=' + 'ab' * 32,            # Arabic-Indic digit
    'gains episode=1 episode=2 seq=5 mac=' + 'ab' * 32,  # a key twice
    'gains\tepisode=1 seq=5 mac=' + 'ab' * 32,           # not a single space
    'gains episode=1 seq=5 ' + 'x=1 ' * 200 + 'mac=' + 'ab' * 32,   # over MAX_LABEL
    '', ' ', 'mac=' + 'ab' * 32, '\x00gains seq=5',
]


@pytest.fixture
def key(tmp_path):
    return GainsKey.from_file(create_key_file(tmp_path / 'gains.key'))


@pytest.fixture
def region():
    return load_safe_region('ubot_safe_region.yaml')[0]


def test_the_grammar_takes_the_learners_tags_and_nothing_else(key):
    for head in ('gains episode=3 seq=17', 'gains rollback=1 seq=9', 'applied episode=2 seq=0',
                 'command episode=4 step=-1', 'deployment tests=2 test=1 deployed=0 seq=3'):
        assert tags.well_formed(head) and tags.well_formed(key.sign(head, [1.0]))
    for label in HOSTILE_LABELS:
        assert not tags.well_formed(label), label


@pytest.mark.parametrize('label', HOSTILE_LABELS)
def test_hostile_tags_parse_without_raising_and_never_verify(key, label):
    kind, fields = tags.parse_label(label)
    assert all(isinstance(v, int) for v in fields.values())
    assert '²' not in str(fields) and tags.seq_of(label) in (0, 5)
    assert key.verify(label, [50.0, 5.0]) is False
    assert learners_messages([(label, [50.0, 5.0])], key) == []


def test_verify_is_false_for_values_that_are_not_numbers(key):
    label = key.sign('gains episode=1 seq=1', [50.0, 5.0])
    assert key.verify(label, [50.0, 5.0])
    for values in (['a', 'b'], [[1.0], [2.0, 3.0]], None, [object()]):
        assert key.verify(label, values) is False


def test_a_certificate_with_a_hostile_code_reads_as_unsigned(key):
    text = certificate_text({'deployed_gains': [50.0, 5.0], 'pairs': 3}, key)
    assert read_certificate(text, key)[1]
    for mac in ('é' * 64, 'AB' * 32, 7, None, ['ab']):
        forged = json.dumps(dict(json.loads(text), mac=mac))
        assert read_certificate(forged, key)[1] is False


class Exploding:
    """A message's data of 10 million values that must not be copied or read."""

    def __len__(self):
        return 10_000_000

    def __iter__(self):
        raise AssertionError('the gate read the values of a malformed message')

    def __array__(self, *args, **kwargs):
        raise AssertionError('the gate copied the values of a malformed message')


@pytest.mark.parametrize('with_key', [True, False])
def test_the_gate_refuses_malformed_messages_before_any_copy_or_code(key, region, with_key):
    gate = GainsGate(region, 2, True, key if with_key else None, max_rate=1e6)
    good = key.sign('gains episode=1 seq=5', [50.0, 5.0]) if with_key else 'gains episode=1'
    verdict, theta = gate.check(Exploding(), good)
    assert verdict.foreign == with_key and 'wrong length 10000000, expected 2' in verdict.reason
    assert theta is None
    hostile = HOSTILE_LABELS[:2] if with_key else []     # without a key: any ASCII tag
    for label in hostile + ['x' * 10_000, 'gains seq=1 ' + 'é' * 600]:
        verdict, theta = gate.check(Exploding(), label)
        assert verdict.foreign == with_key and verdict.reason.startswith('malformed tag')
        assert theta is None and gate.last_seq == 0
    verdict, theta = gate.check([50.0, 5.0], good)        # the learner's own still passes
    assert verdict.reason == '' and theta.tolist() == [50.0, 5.0]


def _bag(path, gains, applied):
    """Write a bag of /pnac/gains and /pnac/applied_gains messages: (label, values) pairs."""
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    bag = BagWriter(path)
    bag.add_metadata(metadata.SAFE_REGION, metadata.safe_region_record(region, theta0))
    latched, t = qos_yaml.encode([qos.LATCHED]), 1_800_000_000_000_000_000
    for topic, items in (('/pnac/gains', gains), ('/pnac/applied_gains', applied)):
        bag.channel(topic, 'std_msgs/msg/Float64MultiArray', latched)
        for label, values in items:
            t += 1_000_000
            bag.write(topic, serialize_message(messages.array_message(values, label)), t)
    bag.close()
    return path


def test_audit_gives_its_verdict_on_a_bag_with_hostile_codes(key, tmp_path, capsys):
    learner = [key.sign(f'gains episode={k} seq={k + 1}', g)
               for k, g in enumerate([[35.0, 6.0], [36.0, 6.5]])]
    gains = [(learner[0], [35.0, 6.0])] + [(label, [50.0, 5.0]) for label in HOSTILE_LABELS] \
        + [(learner[1], [36.0, 6.5])]
    applied = [(key.sign('applied episode=0 seq=1', [35.0, 6.0]), [35.0, 6.0]),
               (key.sign('applied episode=1 seq=2', [36.0, 6.5]), [36.0, 6.5]),
               ('applied episode=1 seq=²', [500.0, 6.5]),      # foreign, outside: not checked
               ('applied episode=1 seq=2 mac=' + 'é' * 64, [500.0, 6.5])]
    bag = _bag(tmp_path / 'hostile.mcap', gains, applied)
    result = audit_bag(bag, key=key)
    auth = result['authentication']
    assert result['passed'] and result['safe'] and result['checked'] == 4
    assert auth['learner_gains'] == 2 and auth['foreign_gains'] == len(HOSTILE_LABELS)
    assert auth['foreign_applied_gains'] == 2
    code = main(['audit', str(bag), '--key', key.source])
    out = capsys.readouterr().out
    assert code == 0 and f'{len(HOSTILE_LABELS)} foreign' in out and 'SAFE' in out
    # Without the key nothing tells them apart: every message is checked.
    assert not audit_bag(bag)['safe']
    # A signed applied answer outside the region is a violation.
    outside = key.sign('applied episode=2 seq=3', [500.0, 5.0])
    bad = _bag(tmp_path / 'bad.mcap', gains, applied + [(outside, [500.0, 5.0])])
    assert main(['audit', str(bad), '--key', key.source]) == 1
    assert 'VIOLATION' in capsys.readouterr().out
