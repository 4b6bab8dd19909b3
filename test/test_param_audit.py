"""`pnac audit` of a tuned controller's /parameter_events, on bags crafted here."""

import json

from pnac_ros.bags import metadata
from pnac_ros.bags.audit import audit_bag
from pnac_ros.bags.writer import BagWriter
from pnac_ros.config.regions import load_safe_region
from pnac_ros.wire import messages
import pytest
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from rclpy.serialization import serialize_message
from std_msgs.msg import String

NODE = '/joint_trajectory_controller'
NAMES = ['gains.joint_1.p', 'gains.joint_1.d', 'gains.joint_2.p', 'gains.joint_2.d']
REGION, INITIAL = load_safe_region('two_joint_safe_region.yaml')
OUTSIDE = [float(v) for v in INITIAL * 1000.0]


def _param(name, value):
    if isinstance(value, str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    return Parameter(name=name, value=pv)


class _Bag:
    """A tuner's bag, message by message, one millisecond apart."""

    def __init__(self, path):
        self.w = BagWriter(path)
        self.w.add_metadata(metadata.SAFE_REGION, metadata.safe_region_record(REGION, INITIAL))
        for topic, kind in (('/parameter_events', 'rcl_interfaces/msg/ParameterEvent'),
                            ('/pnac/param_requests', 'std_msgs/msg/Float64MultiArray'),
                            ('/pnac/param_readback', 'std_msgs/msg/String')):
            self.w.channel(topic, kind)
        self.t, self.seq = 1_000_000_000, 0

    def _write(self, topic, msg):
        self.t += 1_000_000
        self.w.write(topic, serialize_message(msg), self.t)

    def readback(self, values):
        self._write('/pnac/param_readback', String(data=json.dumps(
            {'seq': self.seq, 'node': NODE, 'parameters': NAMES, 'values': values})))

    def request(self, theta, purpose=0):
        self.seq += 1
        self._write('/pnac/param_requests', messages.array_message(theta, messages.tag(
            'param_set', seq=self.seq, episode=self.seq, purpose=purpose)))

    def event(self, values, node=NODE):
        self._write('/parameter_events', ParameterEvent(node=node, changed_parameters=[
            _param(k, v) for k, v in values.items()]))

    def tuned(self, theta):
        """Write an atomic set the tuner asked for: request, event, read-back."""
        self.request(theta)
        self.event(dict(zip(NAMES, theta)))
        self.readback(dict(zip(NAMES, theta)))

    def close(self):
        self.w.close()
        return self.w.path


def _start(path):
    bag = _Bag(path)
    bag.readback(dict(zip(NAMES, INITIAL.tolist())))
    return bag


def _section(path):
    result = audit_bag(path)
    return result, result['parameters']


def test_a_clean_tuning_bag_passes(tmp_path):
    bag = _start(tmp_path / 'clean.mcap')
    bag.tuned((INITIAL * 1.05).tolist())
    bag.tuned(INITIAL.tolist())
    result, p = _section(bag.close())
    assert result['passed'] and p['ok'] and p['held_vectors_checked'] == 3
    assert p['outside'] == [] and p['unattributed'] == [] and p['events_missing'] == []


def test_an_event_that_holds_a_vector_outside_the_region_fails_the_audit(tmp_path):
    bag = _start(tmp_path / 'outside.mcap')
    bag.tuned((INITIAL * 1.05).tolist())
    bag.event(dict(zip(NAMES, OUTSIDE)))            # set by someone else
    result, p = _section(bag.close())
    assert not result['passed'] and not p['ok']
    assert len(p['outside']) == 1 and p['outside'][0]['gains'] == OUTSIDE
    assert p['outside'][0]['violated_rows']
    assert p['unattributed'] == [{'log_time_ns': p['outside'][0]['log_time_ns'],
                                  'values': dict(zip(NAMES, OUTSIDE))}]


def test_parameters_set_one_at_a_time_pass_through_vectors_the_audit_sees(tmp_path):
    # a non-atomic set (set_parameters applies a list one parameter at a time): the
    # intermediate vector with only the new kp is held too, and it is outside
    bag = _start(tmp_path / 'one_by_one.mcap')
    bag.request(OUTSIDE[:1] + INITIAL.tolist()[1:])
    bag.event({NAMES[0]: OUTSIDE[0]})
    bag.readback(dict(zip(NAMES, OUTSIDE[:1] + INITIAL.tolist()[1:])))
    result, p = _section(bag.close())
    assert not p['ok'] and p['outside'][0]['gains'][0] == OUTSIDE[0]
    assert p['unattributed'] == []              # the tuner asked for it: attributed


def test_a_group_the_controller_skips_keeps_the_held_gains(tmp_path):
    # outside gains sent together with clamps control_toolbox refuses: never held
    bag = _start(tmp_path / 'skipped.mcap')
    bag.request(OUTSIDE)
    bag.event(dict(zip(NAMES, OUTSIDE), **{'gains.joint_1.u_clamp_min': 5.0,
                                           'gains.joint_1.u_clamp_max': 1.0,
                                           'gains.joint_2.u_clamp_min': 5.0,
                                           'gains.joint_2.u_clamp_max': 1.0}))
    result, p = _section(bag.close())
    assert p['outside'] == [] and {s['group'] for s in p['skipped_groups']} == {
        'gains.joint_1', 'gains.joint_2'}
    assert 'must be less' in p['skipped_groups'][0]['why']


def test_a_set_without_its_event_is_not_proven(tmp_path):
    bag = _start(tmp_path / 'missing.mcap')
    bag.tuned((INITIAL * 1.02).tolist())
    bag.request((INITIAL * 1.05).tolist())      # no event recorded for it
    bag.readback(dict(zip(NAMES, (INITIAL * 1.05).tolist())))
    bag.tuned(INITIAL.tolist())
    result, p = _section(bag.close())
    assert not result['passed'] and p['events_missing'] == [
        'param_set seq=2 episode=2 purpose=0']
    assert '1 sets of the tuner have no parameter event' in p['problem']


def test_sets_before_the_first_recorded_event_rest_on_their_read_backs(tmp_path):
    # the recorder's reader matched the target's writer late: the first two events lost
    bag = _start(tmp_path / 'late.mcap')
    for theta, purpose in ((INITIAL, 3), (INITIAL * 1.02, 0)):
        bag.request(theta.tolist(), purpose)
        bag.readback(dict(zip(NAMES, theta.tolist())))
    bag.tuned((INITIAL * 1.05).tolist())
    result, p = _section(bag.close())
    assert result['passed'] and p['events_missing'] == []
    assert p['before_first_event'] == ['param_set seq=1 episode=1 purpose=3',
                                       'param_set seq=2 episode=2 purpose=0']
    bag = _start(tmp_path / 'late_outside.mcap')        # such a read-back is checked too
    bag.request(OUTSIDE)
    bag.readback(dict(zip(NAMES, OUTSIDE)))
    bag.tuned(INITIAL.tolist())
    result, p = _section(bag.close())
    assert not p['ok'] and p['outside'][0]['why'] == 'a read-back before the first event'


def test_events_of_other_nodes_are_not_the_target(tmp_path):
    bag = _start(tmp_path / 'other.mcap')
    bag.event(dict(zip(NAMES, OUTSIDE)), node='/another_controller')
    result, p = _section(bag.close())
    assert p['ok'] and p['held_vectors_checked'] == 1


def test_a_bag_of_a_learner_run_has_no_parameter_section(tmp_path):
    from pnac_ros.bags.param_audit import audit_parameter_events
    from pnac_ros.bags.reader import read_bag
    w = BagWriter(tmp_path / 'x.mcap')
    w.channel('/pnac/param_requests', 'std_msgs/msg/Float64MultiArray')
    w.close()
    assert audit_parameter_events(read_bag(tmp_path / 'x.mcap'), REGION) is None
    with pytest.raises(ValueError, match='no /pnac/gains'):
        audit_bag(tmp_path / 'x.mcap', config='two_joint_safe_region.yaml')
