"""
Records and commands from serialized messages, without a message object per message.

A raw subscription hands over the CDR bytes of each sensor_msgs/JointState. The bytes of
one writer's records differ only in the stamp, the values and the characters of frame_id
(an authenticated state's code, pnac_ros.wire.loop_auth): frame_id's length and the
``name`` list, which fix the layout, are the same bytes every time (the alignment padding
between them aside: the serializer leaves it uninitialised, so it is masked out, as are
frame_id's characters, read from the bytes). ``SerializedStepDecoder`` deserializes a
message the usual way (rclpy) and checks it as ``StepDecoder`` does the first time, and
whenever those fixed bytes differ from the last ones seen; otherwise it reads the values
straight from the bytes with numpy. The fast path is taken only for little-endian plain
CDR whose values it has checked against rclpy's own reading of the same message, so both
paths give the same record, bit for bit. (The fast path does not look at the empty
velocity and effort sequences after the values.) It saves about a quarter of a lock-step
control step (``bench/profile_lockstep.py --compare-cdr``); the parameter ``fast_cdr:
false`` turns it off (every message through rclpy).

``array_from_bytes`` reads a std_msgs/Float64MultiArray (a /pnac/command) the same way: its
tag changes with every message, so its few fields are walked each time (plain
little-endian CDR; any other encapsulation goes through rclpy).
"""

from __future__ import annotations

from typing import NamedTuple, TYPE_CHECKING

import numpy as np
from pnac_ros.wire.messages import label_of, StepDecoder, StepRecord
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

if TYPE_CHECKING:
    from pnac_ros.core.array_types import FloatArray

__all__ = ['SerializedStepDecoder', 'array_from_bytes']

_CDR_LE = b'\x00\x01\x00\x00'      # encapsulation: plain CDR, little endian, no options
_BODY = 4                          # CDR alignment counts from the end of the encapsulation
_STAMP_END = _BODY + 8             # builtin_interfaces/Time: int32 sec, uint32 nanosec


class _Layout(NamedTuple):
    mask: int           # the bytes from the end of the stamp to the position count, as an
    fixed: int          # integer: 0xff over lengths and names, 0 over padding and frame_id
    frame_at: int       # offset of frame_id's characters
    frame_len: int      # their number (without the NUL)
    count_at: int       # offset of the position count
    count_bytes: bytes  # its four bytes
    n: int              # number of values
    values_at: int      # offset of the first value (8-aligned)


def _aligned(offset: int, size: int) -> int:
    return _BODY + (offset - _BODY + size - 1) // size * size


def _u32(data: bytes, offset: int) -> tuple[int, int]:
    """Return (the uint32 at `offset` aligned to 4, the offset after it)."""
    at = _aligned(offset, 4)
    if at + 4 > len(data):
        raise ValueError('truncated')
    return int.from_bytes(data[at:at + 4], 'little'), at + 4


def _layout(data: bytes, n: int) -> _Layout | None:
    """Return where the `n` values of a plain little-endian JointState lie; None if not."""
    if not data.startswith(_CDR_LE):
        return None
    meant = bytearray()             # 0xff for each byte that means something, 0 for padding

    def cover(start: int, end: int) -> None:
        meant.extend(b'\x00' * (start - _STAMP_END - len(meant)))
        meant.extend(b'\xff' * (end - start))
    try:
        length, at = _u32(data, _STAMP_END)          # frame_id (with its NUL): its length
        cover(at - 4, at)                            # is fixed, its characters are not
        frame_at, frame_len = at, length - 1
        at += length
        names, at = _u32(data, at)
        cover(at - 4, at)
        for _ in range(names):
            length, at = _u32(data, at)
            cover(at - 4, at + length)
            at += length
        count_at = _aligned(at, 4)
        count, at = _u32(data, count_at)
    except ValueError:
        return None
    values_at = _aligned(at, 8)
    if count != n or values_at + 8 * n > len(data):
        return None
    meant.extend(b'\x00' * (count_at - _STAMP_END - len(meant)))
    mask = int.from_bytes(meant, 'little')
    return _Layout(mask, int.from_bytes(data[_STAMP_END:count_at], 'little') & mask,
                   frame_at, frame_len, count_at, data[count_at:count_at + 4], n, values_at)


class SerializedStepDecoder:
    """
    Decode serialized /pnac/step messages (a raw subscription's bytes); see the module.

    After each decode, ``frame_id`` and ``values`` (the whole position array) are those of
    the message, for its authentication code (pnac_ros.wire.loop_auth). ``fast=False``
    deserializes every message with rclpy (the off switch of the reader from bytes).
    """

    def __init__(self, n_actions: int | None = None, fast: bool = True) -> None:
        self.decoder = StepDecoder(n_actions)
        self._layout: _Layout | None = None
        self.use_fast = fast
        self.fast = self.slow = 0       # records read from the bytes / deserialized
        self.frame_id, self.values = '', np.zeros(0)

    def decode(self, data: bytes) -> StepRecord:
        """Return the StepRecord of `data` (ValueError if it is not a step record)."""
        lay = self._layout
        if (lay is not None and data.startswith(_CDR_LE)
                and data.startswith(lay.count_bytes, lay.count_at)
                and int.from_bytes(data[_STAMP_END:lay.count_at], 'little') & lay.mask
                == lay.fixed
                and len(data) >= lay.values_at + 8 * lay.n):
            self.fast += 1
            frame = data[lay.frame_at:lay.frame_at + lay.frame_len]
            self.frame_id = frame.decode() if frame.isascii() else ''
            self.values = np.frombuffer(data, '<f8', lay.n, lay.values_at)
            return self.decoder.record(self.values)
        self.slow += 1
        try:
            msg = deserialize_message(data, JointState)
        except RuntimeError as exc:         # rclpy's RMWError: not a JointState's bytes
            raise ValueError(f'/pnac/step: not a sensor_msgs/JointState: {exc}') from None
        rec = self.decoder.decode(msg)                  # checks names and length
        self.frame_id = msg.header.frame_id
        self.values = np.asarray(msg.position, dtype=float)
        lay = _layout(data, len(msg.position)) if self.use_fast else None
        if lay is not None and np.frombuffer(data, '<f8', lay.n, lay.values_at).tobytes() \
                != np.asarray(msg.position, dtype=float).tobytes():
            lay = None                                  # not where it was expected
        self._layout = lay
        return rec


def _deserialized_array(data: bytes) -> tuple[str, FloatArray]:
    try:
        msg = deserialize_message(data, Float64MultiArray)
    except RuntimeError as exc:         # rclpy's RMWError: not a Float64MultiArray's bytes
        raise ValueError(f'not a std_msgs/Float64MultiArray: {exc}') from None
    label = label_of(msg)
    return label, np.array(msg.data, dtype=float)


def array_from_bytes(data: bytes, fast: bool = True) -> tuple[str, FloatArray]:
    """
    Return (the first dimension's label, data (n,)) of a serialized Float64MultiArray.

    ValueError if `data` is not one. The label is '' without a dimension, as parse_tag
    reads it; the values are a read-only view of `data`. ``fast=False`` deserializes with
    rclpy (the off switch).
    """
    if not fast or not data.startswith(_CDR_LE):
        return _deserialized_array(data)
    try:
        dims, at = _u32(data, _BODY)
        label = ''
        for k in range(dims):               # MultiArrayDimension: label, size, stride
            length, at = _u32(data, at)
            if k == 0:
                if length < 1 or at + length > len(data) or data[at + length - 1] != 0:
                    raise ValueError('bad string')
                label = data[at:at + length - 1].decode()
            _, at = _u32(data, at + length)
            _, at = _u32(data, at)
        _, at = _u32(data, at)              # data_offset
        n, at = _u32(data, at)
    except (ValueError, UnicodeDecodeError):
        return _deserialized_array(data)    # rclpy says what is wrong with it
    values_at = _aligned(at, 8)
    if values_at + 8 * n > len(data):
        return _deserialized_array(data)
    return label, np.frombuffer(data, '<f8', n, values_at)
