"""MCAP bags without a graph: schemas, QoS metadata, the writer, the reader and the audit."""

import json

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from pnac_ros.bags import metadata, qos_yaml, schema
from pnac_ros.bags.audit import audit_bag
from pnac_ros.bags.reader import BagError, read_bag
from pnac_ros.bags.writer import BagWriter
from pnac_ros.cli import main
from pnac_ros.config.regions import load_safe_region
from pnac_ros.wire import messages, qos
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

ARRAY = 'std_msgs/msg/Float64MultiArray'
T0 = 1_800_000_000_000_000_000


def _samples():
    diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='x',
                                                    values=[KeyValue(key='k', value='v')])])
    diag.header.stamp = Time(sec=3, nanosec=7)
    joints = JointState(name=['a', 'b'], position=[1.5, -2.0], velocity=[0.25])
    joints.header.stamp, joints.header.frame_id = Time(sec=4, nanosec=9), 'base'
    diag.header.frame_id = 'diag'
    return [joints, messages.array_message([35.0, 6.0], 'gains episode=3'), diag,
            Clock(clock=Time(sec=12, nanosec=5))]


def _assert_same(decoded, msg, where='msg'):
    """Assert that `decoded` holds every field of the rclpy message `msg`, recursively."""
    if hasattr(msg, 'get_fields_and_field_types'):
        fields = list(msg.get_fields_and_field_types())
        assert fields, where
        for field in fields:
            _assert_same(getattr(decoded, field), getattr(msg, field), f'{where}.{field}')
    elif isinstance(msg, bytes):            # a byte field (DiagnosticStatus.level)
        assert decoded == msg[0] if len(msg) == 1 else bytes(decoded) == msg, where
    elif isinstance(msg, str) or not hasattr(msg, '__len__'):
        assert decoded == msg and type(decoded) is type(msg), (where, decoded, msg)
    else:                                   # a sequence or array
        assert len(decoded) == len(msg), where
        for i, (got, want) in enumerate(zip(decoded, msg)):
            _assert_same(got, want, f'{where}[{i}]')


@pytest.mark.parametrize('msg', _samples(), ids=lambda m: type(m).__name__)
@pytest.mark.parametrize('source', ['msg file', 'python class'])
def test_schema_text_decodes_what_rclpy_serializes(msg, source, monkeypatch):
    if source == 'python class':
        monkeypatch.setattr(schema, '_msg_file', lambda package, name: None)
    name = schema.type_name(type(msg))
    text = schema.definition(name)
    assert text.count('MSG: ') == len(set(text.split('MSG: ')[1:]))      # each dependency once
    from mcap_ros2._dynamic import generate_dynamic
    decoded = generate_dynamic(name, text)[name](serialize_message(msg))
    _assert_same(decoded, msg)              # every field: headers, layout, stamps too


def test_unknown_types_are_refused_by_name():
    with pytest.raises(ValueError, match='no_such_msgs/msg/Thing is not installed'):
        schema.definition('no_such_msgs/msg/Thing')
    with pytest.raises(ValueError, match='not a message type name'):
        schema.message_class('std_msgs/Float64')


def test_qos_yaml_round_trip_and_rosbag2_integer_format():
    for profile in (qos.LATCHED, qos.STEP, qos.STATE):
        back = qos_yaml.decode(qos_yaml.encode([profile]))[0]
        assert (back.reliability, back.durability) == (profile.reliability, profile.durability)
    older = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline: {sec: 0,'
             ' nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n'
             '  liveliness_lease_duration: {sec: 0, nsec: 0}\n'
             '  avoid_ros_namespace_conventions: false\n')
    p = qos_yaml.decode(older)[0]
    assert p.reliability == ReliabilityPolicy.RELIABLE
    assert p.durability == DurabilityPolicy.TRANSIENT_LOCAL
    latched = qos_yaml.replay_profile([p])
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    mixed = qos_yaml.replay_profile([p, qos.STEP])
    assert mixed.durability == DurabilityPolicy.VOLATILE
    deep = qos_yaml.replay_profile([qos.STEP])
    assert (deep.history, deep.depth) == (HistoryPolicy.KEEP_LAST, 10000)
    best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert qos_yaml.replay_profile([best_effort]).reliability == ReliabilityPolicy.BEST_EFFORT
    with pytest.raises(ValueError, match=r'/x: offered_qos_profiles\[0\]: reliability'):
        qos_yaml.decode(older.replace('reliability: 1', 'reliability: sometimes'),
                        '/x: offered_qos_profiles')


def make_bag(path, gains=(), applied=(), region_file='ubot_safe_region.yaml', meta=True,
             flush_every=False):
    """Write a bag of Float64MultiArray gains (lists of values) like the recorder does."""
    region, theta0 = load_safe_region(region_file)
    bag = BagWriter(path)
    if meta:
        bag.add_metadata(metadata.SAFE_REGION, metadata.safe_region_record(region, theta0))
    latched = qos_yaml.encode([qos.LATCHED])
    t = T0
    for topic, items in (('/pnac/gains', gains), ('/pnac/applied_gains', applied)):
        bag.channel(topic, ARRAY, latched)
        for k, values in enumerate(items):
            t += 1_000_000
            data = serialize_message(messages.array_message(values, f'gains episode={k}'))
            bag.write(topic, data, t)
            if flush_every:
                bag.flush()
    return bag


SAFE = [[35.0, 6.0], [36.0, 6.5], [40.0, 7.0]]


def test_writer_output_reads_with_the_plain_mcap_readers(tmp_path):
    make_bag(tmp_path / 'a.mcap', SAFE, SAFE[:2]).close()
    with open(tmp_path / 'a.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 5
        assert {s.name: s.encoding for s in summary.schemas.values()} == {ARRAY: 'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        values = [list(m.data) for _, c, _, m in reader.iter_decoded_messages(
            topics=['/pnac/gains'])]
        assert values == SAFE
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert json.loads(meta['pnac_safe_region']['gain_names']) == ['kp', 'kd']


def test_writer_never_replaces_a_file(tmp_path):
    path = tmp_path / 'a.mcap'
    path.write_bytes(b'precious')
    with pytest.raises(FileExistsError, match='not overwritten'):
        BagWriter(path)
    assert path.read_bytes() == b'precious'


def audit(args, capsys):
    code = main(['audit'] + [str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_audit_of_a_safe_bag(tmp_path, capsys):
    make_bag(tmp_path / 'a.mcap', SAFE, SAFE).close()
    code, out, _ = audit([tmp_path / 'a.mcap'], capsys)
    assert code == 0 and 'checked 6 gain messages' in out and 'SAFE' in out
    result = audit_bag(tmp_path / 'a.mcap')
    assert result['first_violation'] is None and result['worst_margin']['margin'] > 0
    # the smallest margin over the six messages, computed independently
    region, _ = load_safe_region('ubot_safe_region.yaml')
    assert result['worst_margin']['margin'] == pytest.approx(
        min(min(region.b - region.A @ g) for g in SAFE))


def test_audit_finds_the_first_unsafe_gain(tmp_path, capsys):
    unsafe = SAFE + [[19.0, 2.0], [200.0, 6.0]]     # kp < 20, then kp > 160
    make_bag(tmp_path / 'a.mcap', unsafe, SAFE).close()
    code, out, _ = audit([tmp_path / 'a.mcap', '--json'], capsys)
    result = json.loads(out)
    assert code == 1 and not result['safe']
    v = result['first_violation']
    assert v['topic'] == '/pnac/gains' and v['gains'] == [19.0, 2.0]
    assert [r['label'] for r in v['violated_rows']] == ['kp >= 20 (lean)']
    assert result['worst_margin']['margin'] == pytest.approx(-40.0)
    code, out, _ = audit([tmp_path / 'a.mcap'], capsys)
    assert code == 1 and 'VIOLATION: first at' in out and "'kp >= 20 (lean)'" in out


def test_audit_counts_non_finite_gains_as_violations(tmp_path):
    make_bag(tmp_path / 'a.mcap', SAFE, [[35.0, float('nan')]]).close()
    result = audit_bag(tmp_path / 'a.mcap')
    assert not result['safe'] and result['first_violation']['finite'] is False


def test_audit_refuses_gains_of_the_wrong_length(tmp_path, capsys):
    make_bag(tmp_path / 'a.mcap', SAFE + [[35.0, 6.0, 1.0]]).close()
    code, _, err = audit([tmp_path / 'a.mcap'], capsys)
    assert code == 2 and '/pnac/gains' in err and '3 gains, the region has 2' in err


def test_audit_needs_a_region_and_config_wins(tmp_path, capsys):
    make_bag(tmp_path / 'a.mcap', SAFE, meta=False).close()
    code, _, err = audit([tmp_path / 'a.mcap'], capsys)
    assert code == 2 and 'no pnac_safe_region metadata' in err and '--config' in err
    code, out, _ = audit([tmp_path / 'a.mcap', '--config', 'ubot_safe_region.yaml'], capsys)
    assert code == 0 and 'region from --config' in out
    strict = tmp_path / 'strict.yaml'       # a region that the last gains leave
    strict.write_text('safe_region:\n  gains: [kp, kd]\n  constraints:\n'
                      '    - {bounds: kp, lower: 20, upper: 38}\n'
                      '    - {bounds: kd, lower: 1, upper: 10}\n')
    make_bag(tmp_path / 'b.mcap', SAFE).close()                 # metadata says safe
    code, out, _ = audit([tmp_path / 'b.mcap', '--config', strict], capsys)
    assert code == 1 and '[40.0, 7.0]' in out
    code, _, err = audit([tmp_path / 'b.mcap', '--config', tmp_path / 'none.yaml'], capsys)
    assert code == 2 and 'none.yaml' in err


def test_truncated_bag_is_an_error_unless_partial(tmp_path, capsys):
    bag = make_bag(tmp_path / 'a.mcap', SAFE, SAFE, flush_every=True)
    bag.writer.add_message(bag.channels['/pnac/gains'], T0 + 10**9, b'\0' * 64, T0 + 10**9)
    full = tmp_path / 'a.mcap'
    bag.stream.flush()
    cut = tmp_path / 'cut.mcap'         # what a SIGKILL leaves: no footer, a chunk half done
    data = full.read_bytes()
    cut.write_bytes(data[:len(data) - 5])
    code, _, err = audit([cut], capsys)
    assert code == 2 and 'truncated' in err and 'cut.mcap' in err
    code, out, _ = audit([cut, '--partial'], capsys)
    assert code == 0 and 'checked 6 gain messages' in out and 'PARTIAL' in out
    with pytest.raises(BagError, match='truncated'):
        read_bag(cut)


@pytest.mark.parametrize('where', [0.3, 0.5, 0.7, 0.9])
def test_damaged_bytes_anywhere_are_an_error(tmp_path, capsys, where):
    make_bag(tmp_path / 'a.mcap', SAFE * 50, SAFE).close()
    data = bytearray((tmp_path / 'a.mcap').read_bytes())
    at = int(len(data) * where)
    data[at:at + 4] = bytes(b ^ 0x5a for b in data[at:at + 4])
    (tmp_path / 'bad.mcap').write_bytes(bytes(data))
    code, _, err = audit([tmp_path / 'bad.mcap'], capsys)
    assert code == 2 and 'bad.mcap' in err


def test_foreign_and_missing_files_are_errors(tmp_path, capsys):
    (tmp_path / 'text.mcap').write_text('not a bag at all\n')
    code, _, err = audit([tmp_path / 'text.mcap'], capsys)
    assert code == 2 and 'not an MCAP file' in err
    code, _, err = audit([tmp_path / 'missing.mcap'], capsys)
    assert code == 2 and 'no such bag file' in err


def test_audit_of_a_bag_without_gains_is_an_error(tmp_path, capsys):
    make_bag(tmp_path / 'a.mcap').close()
    code, _, err = audit([tmp_path / 'a.mcap'], capsys)
    assert code == 2 and 'no /pnac/gains or /pnac/applied_gains message' in err
