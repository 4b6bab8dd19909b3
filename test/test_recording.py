"""Bags of real runs: recording, plain-reader compatibility, audit, relearn, replay, kill -9."""

import json
import os
import signal
import subprocess
import sys
import time

from bag_helpers import copy_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from pnac_ros.bags.reader import BagError, read_bag
from pnac_ros.cli import main
from pnac_ros.wire import qos
from pnac_ros.wire.gains_auth import split_mac
from pnac_ros.wire.tags import seq_of
from processes import Bringup, Deadline, gone
import pytest
import yaml

EPISODES = 3


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One multi-process bringup run (uBot, pnac, 3 episodes) recorded to run.mcap."""
    from domain_coordinator import domain_id
    out = tmp_path_factory.mktemp('recorded') / 'run'
    with domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1',
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        with Bringup(['--episodes', str(EPISODES), '--out', str(out)], env) as run:
            assert run.wait(100) == 0, '\n'.join(run.lines)
    summary = json.loads((out / 'summary.json').read_text())
    return out / 'run.mcap', summary


def test_bag_reads_with_the_plain_mcap_readers(recorded):
    path, summary = recorded
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header, info = reader.get_header(), reader.get_summary()
        decoded = {}
        for _, channel, _, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    types = {c.topic: info.schemas[c.schema_id].name for c in info.channels.values()}
    # /parameter_events holds what the recorder heard once matched: the nodes' startup
    # declarations when it matched them in time, else nothing (no channel)
    assert types.pop('/parameter_events', 'rcl_interfaces/msg/ParameterEvent') == \
        'rcl_interfaces/msg/ParameterEvent'
    assert types == {'/clock': 'rosgraph_msgs/msg/Clock',
                     '/joint_states': 'sensor_msgs/msg/JointState',
                     '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
                     '/pnac/step': 'sensor_msgs/msg/JointState',
                     '/pnac/command': 'std_msgs/msg/Float64MultiArray',
                     '/pnac/gains': 'std_msgs/msg/Float64MultiArray',
                     '/pnac/applied_gains': 'std_msgs/msg/Float64MultiArray',
                     '/pnac/safe_region': 'std_msgs/msg/Float64MultiArray',
                     '/pnac/deployment': 'std_msgs/msg/Float64MultiArray',
                     '/pnac/recorded': 'std_msgs/msg/Float64MultiArray'}
    # The recorder acknowledged each gains message it wrote, once, in order, signed
    gains_seqs = [seq_of(m.layout.dim[0].label) for m in decoded['/pnac/gains']]
    acks = [m.layout.dim[0].label for m in decoded['/pnac/recorded']]
    assert [seq_of(a) for a in acks] == gains_seqs and all(' mac=' in a for a in acks)
    assert {s.encoding for s in info.schemas.values()} == {'ros2msg'}
    assert 'MSG: std_msgs/Header' in next(s.data.decode() for s in info.schemas.values()
                                          if s.name == 'sensor_msgs/msg/JointState')
    assert {c.message_encoding for c in info.channels.values()} == {'cdr'}
    # Statistics agree with the messages actually in the file ...
    counts = {info.channels[c].topic: n
              for c, n in info.statistics.channel_message_counts.items()}
    assert counts == {t: len(m) for t, m in decoded.items()}
    assert info.statistics.message_count == sum(counts.values())
    # ... and with what the graph published (the bringup summary, from its own subscriber)
    steps = summary['steps']
    assert counts['/pnac/step'] == steps + EPISODES
    # one command per non-final state, and the controller's last act, the safe command
    tags = [split_mac(m.layout.dim[0].label)[0] for m in decoded['/pnac/command']]
    assert all(' mac=' in m.layout.dim[0].label for m in decoded['/pnac/command'])  # signed
    assert sum(' step=' in t for t in tags) == steps
    assert [t for t in tags if ' step=' not in t] == ['command safe=1 final=1']
    assert tags[-1] == 'command safe=1 final=1'
    assert counts['/joint_states'] == steps + EPISODES
    # /clock in lock-step (clock_period's default): every 0.1 s of sim time, from 0 to the
    # last state's stamp (the uBot's 10 ms step divides 0.1 s).
    clock = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in decoded['/clock']]
    end = max(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for m in decoded['/pnac/step'])
    assert clock == list(range(0, end + 1, 100_000_000)) and end > 0
    assert [list(m.data) for m in decoded['/pnac/gains']] == summary['published_gains']
    assert [list(m.data) for m in decoded['/pnac/applied_gains']] == summary['applied_gains']
    # the controller's startup gains, then one answer per gains message (all accepted)
    assert summary['applied_gains'] == [[35.0, 6.0]] + summary['published_gains']
    qos = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles'])
           for c in info.channels.values()}
    assert qos['/pnac/gains'][0]['durability'] == 'transient_local'
    assert qos['/pnac/step'][0]['durability'] == 'volatile'
    assert {p['reliability'] for q in qos.values() for p in q} == {'reliable'}
    region = meta['pnac_safe_region']
    assert json.loads(region['gain_names']) == ['kp', 'kd'] and len(json.loads(region['b'])) == 5
    assert len(json.loads(region['A'])) == 5
    run = meta['pnac_run']
    assert (run['task'], run['algorithm'], run['seed']) == ('ubot', 'pnac', '0')
    assert 'safe_region_file: ubot_safe_region.yaml' in run['parameters_yaml']
    assert 'initial_gains: {kp: 35, kd: 6}' in run['safe_region_yaml']


def test_bag_reads_with_rosbags_the_independent_rosbag2_reader(recorded):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_types_from_msg, Stores, get_typestore
    path, summary = recorded
    store = get_typestore(Stores.EMPTY)
    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns['/pnac/step'].msgtype == 'sensor_msgs/msg/JointState'
        assert conns['/pnac/gains'].ext.offered_qos_profiles[0].durability.name == \
            'TRANSIENT_LOCAL'
        for c in reader.connections:      # the schema text parses with its own msg parser
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        gains = [list(store.deserialize_cdr(raw, c.msgtype).data)
                 for c, _, raw in reader.messages([conns['/pnac/gains']])]
        total = reader.message_count
    assert gains == summary['published_gains']
    assert total == read_bag(path).statistics.message_count


def test_recorded_run_passes_the_audit(recorded, capsys):
    path, summary = recorded
    assert main(['audit', str(path), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['checked'] == len(summary['published_gains']) + len(summary['applied_gains'])
    assert result['safe'] and result['worst_margin']['margin'] >= 0


def test_relearn_reproduces_the_recorded_gains(recorded, capsys):
    path, summary = recorded
    assert main(['relearn', str(path), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['equal'] and result['compared'] == EPISODES + 1
    assert result['final_gains'] == summary['final_gains']


def _copy_with_parameters(src, dst, change):
    """Rewrite a bag with its pnac_run parameters changed (everything else as recorded)."""
    def metadata(name, record):
        if name == 'pnac_run':
            params = json.loads(record['parameters'])
            params.update(change)
            record['parameters'] = json.dumps(params)
        return record
    return copy_bag(src, dst, metadata)


def test_relearn_reports_the_first_divergence(recorded, tmp_path, capsys):
    path, _ = recorded
    _copy_with_parameters(path, tmp_path / 'changed.mcap', {'actor_alpha': 0.31})
    assert main(['relearn', str(tmp_path / 'changed.mcap')]) == 1
    out = capsys.readouterr().out
    assert "DIVERGED at message 1: computed 'gains episode=1'" in out


def test_replay_reaches_a_subscriber_with_the_recorded_qos(recorded, ros_context, ros_env):
    from graph_helpers import Spinner
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    path, _ = recorded
    bag = read_bag(path)
    n_steps, n_clock = bag.counts['/pnac/step'], bag.counts['/clock']
    node = Node('replay_listener', context=ros_context)
    got = {'/pnac/step': [], '/pnac/gains': [], '/clock': []}
    latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    for topic, cls, profile in (('/pnac/step', JointState, QoSProfile(depth=100000)),
                                ('/pnac/gains', Float64MultiArray, latched),
                                ('/clock', Clock, QoSProfile(depth=100000))):
        node.create_subscription(cls, topic, lambda data, t=topic: got[t].append(data),
                                 profile, raw=True)
    spinner = Spinner(ros_context, [node])
    replay = subprocess.Popen([sys.executable, '-m', 'pnac_ros.cli', 'replay', str(path),
                               '--rate', '20', '--topics', '/pnac/step', '/pnac/gains',
                               '--delay', '2', '--loop'], env=ros_env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # --loop: a subscriber matched late (discovery under load) misses the start of the
        # first round (and a latched topic keeps only its latest message); two rounds' worth
        # of messages then hold one whole round
        spinner.wait_for(lambda: len(got['/pnac/step']) >= 2 * n_steps and len(
            got['/clock']) >= 2 * n_clock, 90, 'a whole round of the replay')
        offered = node.get_publishers_info_by_topic('/pnac/gains')   # the loop still runs
        assert [i.node_name for i in offered] == ['replay']
        assert offered[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert offered[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
        replay.send_signal(signal.SIGINT)
        out, _ = replay.communicate(timeout=30)
        assert replay.returncode == 130 and 'replay: interrupted' in out, out   # --loop
    finally:
        if replay.poll() is None:
            replay.kill()
        spinner.close()
    recorded_bytes = {t: [m.data for m in bag.messages if m.topic == t] for t in got}
    assert _holds_a_round([bytes(d) for d in got['/pnac/step']], recorded_bytes['/pnac/step'])
    assert _holds_a_round([bytes(d) for d in got['/pnac/gains']], recorded_bytes['/pnac/gains'])
    assert _holds_a_round([bytes(d) for d in got['/clock']], recorded_bytes['/clock'])


def test_replay_in_process_sends_the_gains_and_leaves_no_signal_handlers(recorded, ros_context,
                                                                         capfd, monkeypatch):
    from graph_helpers import Spinner
    from pnac_ros.bags import replay
    from rclpy.node import Node
    from rclpy.signals import get_current_signal_handlers_options, SignalHandlerOptions
    from std_msgs.msg import Float64MultiArray
    path, summary = recorded
    listener = Node('gains_listener', context=ros_context)
    got = []
    listener.create_subscription(Float64MultiArray, '/pnac/gains', got.append,
                                 qos.LATCHED_LOG, raw=True)

    class MatchedPlayer(replay.Player):
        """The player, once its publishers have matched the listener (not after a delay)."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            spinner.wait_for(lambda: all(p.get_subscription_count() >= 1
                                         for p in self.publishers.values()), 30,
                             "the player's publisher to match the listener")
    monkeypatch.setattr(replay, 'Player', MatchedPlayer)
    spinner = Spinner(ros_context, [listener])
    recorded_gains = [m.data for m in read_bag(path).messages if m.topic == '/pnac/gains']
    try:
        assert main(['replay', str(path), '--topics', '/pnac/gains', '--no-clock', '--rate',
                     '1000', '--delay', '0']) == 0
        # it waits until its reliable readers have each latched message before the next
        # (at most 1 s), and at the end until all are acknowledged
        spinner.wait_for(lambda: len(got) >= len(recorded_gains), 10, 'every gains message')
    finally:
        spinner.close()
    sent = len(summary['published_gains'])
    assert f'replayed {sent} messages on 1 topics (/pnac/gains)' in capfd.readouterr().out
    assert [bytes(d) for d in got] == recorded_gains           # byte for byte, in order
    assert get_current_signal_handlers_options() == SignalHandlerOptions.NO


def _holds_a_round(received, recorded):
    """Return True if `received` holds all of `recorded`, in order, without a gap."""
    n = len(recorded)
    return n > 0 and any(received[j] == recorded[0] and received[j:j + n] == recorded
                         for j in range(len(received) - n + 1))


@pytest.mark.timeout(120)
def test_single_process_recording_to_a_given_file(ros_env, tmp_path):
    bag = tmp_path / 'elsewhere.mcap'
    with Bringup(['--single-process', '--task', 'arm', '--episodes', '2', '--record',
                  str(bag), '--out', str(tmp_path / 'run')], ros_env) as run:
        assert run.wait(50) == 0, '\n'.join(run.lines)
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    contents = read_bag(bag)
    assert contents.complete and summary['bag'] == str(bag)
    assert contents.counts['/pnac/step'] == summary['steps'] + 2
    assert contents.counts['/pnac/gains'] == len(summary['published_gains'])
    assert not (tmp_path / 'run' / 'run.mcap').exists()
    before = bag.read_bytes()
    with Bringup(['--single-process', '--task', 'arm', '--episodes', '1', '--record',
                  str(bag), '--out', str(tmp_path / 'run2')], ros_env) as again:
        assert again.wait(50) == 1
    assert any('the file exists; not overwritten' in x for x in again.lines)
    assert bag.read_bytes() == before


@pytest.mark.timeout(150)
def test_a_recorder_killed_hard_leaves_an_auditable_bag(ros_env, tmp_path, capsys):
    bag = tmp_path / 'run' / 'run.mcap'

    def recorded_gains():
        try:
            return read_bag(bag, partial=True).counts.get('/pnac/gains', 0)
        except BagError:                # not there yet
            return 0
    budget = Deadline(120)
    with Bringup(['--task', 'arm', '--episodes', '500', '--out', str(tmp_path / 'run')],
                 ros_env) as run:
        run.wait_for(r'episode 3/500', budget.left())
        pid = run.pids()['recorder']
        # the recorder, a process of its own, may lag under load: kill it once the file
        # holds what the audit below must find (gains are flushed as they arrive)
        end = time.monotonic() + budget.left()
        while recorded_gains() < 3:
            assert time.monotonic() < end, 'the bag never held three gains messages'
            time.sleep(0.1)
        os.kill(pid, signal.SIGKILL)                # a process this test started
        assert run.wait(budget.left()) == 1
        assert gone(pid)
    assert main(['audit', str(bag)]) == 2
    assert 'truncated' in capsys.readouterr().err
    assert main(['audit', str(bag), '--partial', '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['safe'] and result['checked_by_topic']['/pnac/gains'] >= 3
    assert 'truncated' in result['problem']
