"""/pnac/step read from its serialized bytes equals rclpy's reading, bit for bit."""

from hypothesis import given, settings, strategies as st
import numpy as np
from pnac_ros.wire import messages
from pnac_ros.wire.serialized_steps import SerializedStepDecoder
import pytest
from rclpy.serialization import serialize_message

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
    # Only a change of the fixed bytes (another frame_id) deserializes again.
    assert fast.slow <= 8 if len(set(frames)) > 1 else fast.slow == 1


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
    # a record whose names have the same byte length but other text takes the slow path
    other = serialize_message(messages.StepEncoder(messages.step_names(1, 6), 'ubox').encode(
        messages.time_msg(4), 1, 0, 0.0, (0, 0, 0, 0), [0.0], np.ones(6)))
    slow = decoder.slow
    assert decoder.decode(other).episode == 1 and decoder.slow == slow + 1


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
    data[pad - 2] = ord('x')            # a character of frame_id is compared
    assert decoder.decode(bytes(data)).step == 2 and decoder.slow == 2
