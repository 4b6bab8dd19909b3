"""
Read an MCAP bag record by record, also when the recording was cut short.

``read_bag(path, topics)`` scans the file from the start with CRC checks and returns its
metadata records, channels, schemas, per-topic message counts and the messages of
`topics` (all topics when None) in file order. A file that ends before its footer (a
recorder killed without the chance to close it) or holds a damaged record raises
BagError, naming the file, the byte offset and what was read before it, unless
``partial=True``: then the readable part is returned and ``problem`` says where and why
reading stopped. Messages stay serialized (``data``); ``decode`` turns them into ROS
messages of the installed types.
"""

from dataclasses import dataclass, field
import os
from pathlib import Path
import zlib

from mcap import records
from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader

__all__ = ['BagError', 'BagContents', 'BagMessage', 'decode', 'read_bag']


class BagError(ValueError):
    """A bag that cannot be used; the message names the file and what is wrong."""


@dataclass(frozen=True)
class BagMessage:
    """One recorded message, still serialized."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class BagContents:
    """What a scan of a bag found."""

    path: Path
    header: object = None
    metadata: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)      # topic -> mcap Channel
    schemas: dict = field(default_factory=dict)       # schema id -> mcap Schema
    counts: dict = field(default_factory=dict)        # topic -> messages in the file
    messages: list = field(default_factory=list)
    statistics: object = None
    footer: object = None
    complete: bool = False
    problem: str = None

    def type_name(self, topic):
        """Return the ``pkg/msg/Type`` of a recorded topic."""
        return self.schemas[self.channels[topic].schema_id].name


def _scan(stream, out, topics, by_id):
    for record in StreamReader(stream, validate_crcs=True).records:
        if isinstance(record, records.Header):
            out.header = record
        elif isinstance(record, records.Schema):
            out.schemas[record.id] = record
        elif isinstance(record, records.Channel):
            by_id[record.id] = record
            out.channels[record.topic] = record
            out.counts.setdefault(record.topic, 0)
        elif isinstance(record, records.Metadata):
            out.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, records.Statistics):
            out.statistics = record
        elif isinstance(record, records.Footer):
            out.footer = record
        elif isinstance(record, records.Message):
            channel = by_id.get(record.channel_id)
            if channel is None:
                raise McapError(f'message on unknown channel {record.channel_id}')
            out.counts[channel.topic] += 1
            if topics is None or channel.topic in topics:
                schema = out.schemas.get(channel.schema_id)
                out.messages.append(BagMessage(channel.topic, schema.name if schema else '',
                                               record.log_time, record.publish_time,
                                               bytes(record.data)))


def _check_summary(stream, footer, size):
    """Check the footer's summary CRC (the reader checks chunks and the data section)."""
    if not footer.summary_crc or not footer.summary_start:
        return
    stream.seek(footer.summary_start)
    crc = zlib.crc32(stream.read(size - 8 - 4 - footer.summary_start))
    if crc != footer.summary_crc:
        raise McapError(f'summary CRC mismatch: {crc:#x}, footer says {footer.summary_crc:#x}')


def read_bag(path, topics=None, partial=False):
    """Scan the bag at `path`; see the module docstring."""
    path = Path(path)
    if not path.is_file():
        raise BagError(f'{path}: no such bag file')
    out = BagContents(path)
    size = os.path.getsize(path)
    with open(path, 'rb') as stream:
        try:
            _scan(stream, out, None if topics is None else set(topics), {})
            if out.footer is None:
                raise McapError('the file ends before its footer')
            _check_summary(stream, out.footer, size)
            out.complete = True
        except Exception as exc:    # any failure to parse the bytes: a damaged file
            at = stream.tell()
            kind = 'truncated' if at >= size or 'EndOfFile' in type(exc).__name__ or \
                'footer' in str(exc) else 'corrupt'
            reason = str(exc) or type(exc).__name__
            out.problem = (f'{path}: {kind} at byte {at} of {size} ({reason}); '
                           f'{sum(out.counts.values())} messages were readable before it')
            if out.header is None:
                raise BagError(f'{path}: not an MCAP file ({reason})') from None
    if out.problem and not partial:
        raise BagError(out.problem + ' (--partial uses the readable part)')
    return out


def decode(message):
    """Return the ROS message of a BagMessage (installed type, rclpy's deserializer)."""
    from pnac_ros.bags.schema import message_class
    from rclpy.serialization import deserialize_message
    return deserialize_message(message.data, message_class(message.type_name))
