"""Records and commands read from their serialized bytes equal rclpy's reading, bit for bit."""

from hypothesis import given, settings, strategies as st
import numpy as np
from pnac_ros.wire import messages
from pnac_ros.wire.serialized import array_from_bytes, SerializedStepDecoder
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _same(a, b):
    """Return True if two StepRecords hold the same values, bit for bit."""
    return all(np.asarray(x).tobytes() == np.asarray(y).tobytes() for x, y in zip(a, b))


@settings(max_examples=60, deadline=None)
@given(n_act=st.integers(0, 4), n_obs=st.integers(0, 9), frames=st.lists(
    st.text('abcdefgh_', max_size=7), min_size=1, max_size=3), data=st.data())
def test_records_from_bytes_equal_rclpys_reading(n_act, n_obs, frames, data):
    fast, reference = SerializedStepDecoder(), messages.StepDecoder()
    names = messages.step_names(n_act, n_obs)
    for k in range(8):                  # a few records per writer, writers interleaved
        frame = frames[k % len(frames)]         # frame_id lengths move the alignment
        enc = messages.StepEncoder(names, frame)
        action = np.array(data.draw(st.lists(doubles, min_size=n_act, max_size=n_act)))
        obs = np.array(data.draw(st.lists(doubles, min_size=n_obs, max_size=n_obs)))
        msg = enc.encode(messages.time_msg(data.draw(st.integers(0, 2**62))), k % 3, k,
                         data.draw(doubles), (k % 2, 0, 0, 1), action, obs)
        assert _same(fast.decode(serialize_message(msg)), reference.decode(msg))
        assert fast.frame_id == frame             # read from the bytes on the fast path
        assert fast.values.tobytes() == np.asarray(msg.position, dtype=float).tobytes()
    # Only a change of the fixed bytes (frame_id's length; its characters are not fixed: an
    # authenticated state's code) deserializes again.
    lengths = [len(frames[k % len(frames)]) for k in range(8)]
    assert fast.slow == 1 + sum(a != b for a, b in zip(lengths, lengths[1:]))
    assert fast.fast == 8 - fast.slow


def test_a_new_layout_is_checked_and_bad_input_refused():
    decoder = SerializedStepDecoder(n_actions=1)
    enc = messages.StepEncoder(messages.step_names(1, 6), 'ubot')
    good = serialize_message(enc.encode(messages.time_msg(1), 0, 1, -0.5, (0, 0, 0, 1),
                                        [0.25], np.arange(6.0)))
    rec = decoder.decode(good)
    assert (rec.episode, rec.step, rec.reward, rec.action.tolist()) == (0, 1, -0.5, [0.25])
    assert decoder.decode(good).obs.tolist() == list(range(6)) and decoder.fast == 1
    two = messages.StepEncoder(messages.step_names(2, 5), 'ubot')
    with pytest.raises(ValueError, match='2 actions, the task has 1'):
        decoder.decode(serialize_message(two.encode(messages.time_msg(2), 0, 2, 0.0,
                                                    (0, 0, 0, 1), [0, 0], [0] * 5)))
    wrong = messages.StepEncoder(['a'] * 13, 'ubot')     # not the step layout's names
    with pytest.raises(ValueError, match='names must start with'):
        decoder.decode(serialize_message(wrong.encode(messages.time_msg(3), 0, 3, 0.0,
                                                      (0, 0, 0, 1), [0], [0] * 6)))
    with pytest.raises(ValueError, match='not a sensor_msgs/JointState'):
        decoder.decode(good[:30])
    # another frame_id of the same length (an authenticated state's code) stays fast, and
    # is read from the bytes
    other = serialize_message(messages.StepEncoder(messages.step_names(1, 6), 'ubox').encode(
        messages.time_msg(4), 1, 0, 0.0, (0, 0, 0, 0), [0.0], np.ones(6)))
    slow = decoder.slow
    assert decoder.decode(other).episode == 1 and decoder.slow == slow
    assert decoder.frame_id == 'ubox'
    # names of the same byte length but other text take the slow path, which refuses them
    names = messages.step_names(1, 6)
    names[-1] = 'obs_x'
    renamed = serialize_message(messages.StepEncoder(names, 'ubot').encode(
        messages.time_msg(5), 1, 1, 0.0, (0, 0, 0, 1), [0.0], np.ones(6)))
    with pytest.raises(ValueError, match='names must be the fields'):
        decoder.decode(renamed)
    assert decoder.slow == slow + 1
    # the off switch: every message through rclpy, the same record
    off = SerializedStepDecoder(n_actions=1, fast=False)
    for _ in range(3):
        assert _same(off.decode(good), rec) and off.frame_id == 'ubot'
    assert (off.fast, off.slow) == (0, 3)


def test_the_padding_between_the_fixed_fields_is_not_compared():
    # The serializer leaves CDR padding uninitialised: its bytes must not force the slow path.
    enc = messages.StepEncoder(messages.step_names(1, 6), 'ub')       # 'ub\0': 1 byte pad
    decoder = SerializedStepDecoder(1)
    first = serialize_message(enc.encode(messages.time_msg(1), 0, 1, 0.0, (0, 0, 0, 1),
                                         [0.5], np.ones(6)))
    decoder.decode(first)
    data = bytearray(serialize_message(enc.encode(messages.time_msg(2), 0, 2, 1.5, (0, 0, 0, 1),
                                                  [-0.5], np.arange(6.0))))
    pad = 4 + 8 + 4 + 3                 # after the stamp, frame_id's length and 'ub\0'
    assert data[pad - 1] == 0 and data[pad - 3:pad - 1] == b'ub'      # then the padding
    data[pad] = 0xA5
    rec = decoder.decode(bytes(data))
    assert decoder.fast == 1 and (rec.step, rec.reward, rec.action.tolist()) == (2, 1.5, [-0.5])
    data[pad - 2] = ord('x')            # a character of frame_id is not fixed: read
    assert decoder.decode(bytes(data)).step == 2 and decoder.fast == 2
    assert decoder.frame_id == 'ux' and decoder.slow == 1
    assert data[pad + 9:pad + 16] == b'episode'
    data[pad + 9] ^= 0x01               # a character of the first name is compared
    with pytest.raises(ValueError, match='names must start with'):
        decoder.decode(bytes(data))
    assert decoder.slow == 2


@settings(max_examples=80, deadline=None)
@given(labels=st.lists(st.text(max_size=12).filter(lambda t: '\x00' not in t), max_size=3),
       values=st.lists(doubles, max_size=30), offset=st.integers(0, 2**32 - 1))
def test_arrays_from_bytes_equal_rclpys_reading(labels, values, offset):
    msg = Float64MultiArray(data=values)
    msg.layout.dim = [MultiArrayDimension(label=t, size=len(t), stride=3) for t in labels]
    msg.layout.data_offset = offset
    label, data = array_from_bytes(serialize_message(msg))
    assert label == (labels[0] if labels else '')
    assert data.tobytes() == np.array(values, dtype=float).tobytes()


def test_a_command_read_from_its_bytes_and_bad_bytes_refused():
    data = serialize_message(messages.array_message([0.25, -1.0], 'command episode=2 step=7'))
    label, values = array_from_bytes(data)
    assert messages.parse_label(label) == ('command', {'episode': 2, 'step': 7})
    assert values.tolist() == [0.25, -1.0]
    for bad in (data[:9], data[:-4], b'junk'):
        with pytest.raises(ValueError, match='not a std_msgs/Float64MultiArray'):
            array_from_bytes(bad)
