"""
Write ROS 2 MCAP bags that rosbag2's MCAP storage plugin and Foxglove open.

The file has the ``ros2`` profile, one ``ros2msg`` schema per message type (named
``pkg/msg/Type``, with the full dependency text), ``cdr`` message encoding, channel
metadata ``offered_qos_profiles`` (rosbag2's YAML, so that latched topics replay latched)
and, when known, ``topic_type_hash``; ``close()`` writes the summary with its Statistics
record. The file is created exclusively (an existing bag is never replaced). Chunks are
zstd-compressed; chunks, the data section and the summary carry CRCs. ``flush()`` ends
the chunk in progress and hands everything to the operating system, so a process killed
afterwards leaves every message written before it readable.
"""

from pathlib import Path

from mcap.writer import CompressionType, Writer
from pnac_ros import __version__
from pnac_ros.bags.schema import definition

__all__ = ['BagWriter', 'LIBRARY']

LIBRARY = f'pnac_ros {__version__}'


class BagWriter:
    """One MCAP file being written: schemas and channels are registered on first use."""

    def __init__(self, path, chunk_size=1 << 20):
        self.path = Path(path)
        try:
            self.stream = open(self.path, 'xb')
        except FileExistsError:
            raise FileExistsError(f'{self.path}: a bag already exists there; not '
                                  'overwritten') from None
        self.writer = Writer(self.stream, chunk_size=chunk_size,
                             compression=CompressionType.ZSTD, enable_data_crcs=True)
        self.writer.start(profile='ros2', library=LIBRARY)
        self.schemas, self.channels, self.counts = {}, {}, {}
        self.closed = False

    def add_metadata(self, name, data):
        """Write a metadata record (every value a string) and flush it to the file."""
        self.writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self.flush()

    def channel(self, topic, type_name, qos_yaml='', type_hash=''):
        """Return the channel id of `topic`, registering it (and its schema) the first time."""
        if topic in self.channels:
            return self.channels[topic]
        if type_name not in self.schemas:
            self.schemas[type_name] = self.writer.register_schema(
                name=type_name, encoding='ros2msg', data=definition(type_name).encode())
        metadata = {'offered_qos_profiles': qos_yaml}
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        self.channels[topic] = self.writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self.schemas[type_name],
            metadata=metadata)
        self.counts[topic] = 0
        return self.channels[topic]

    def write(self, topic, data, log_time, publish_time=None):
        """Append one serialized (CDR) message on a registered topic; times in ns."""
        self.counts[topic] += 1
        self.writer.add_message(self.channels[topic], log_time=int(log_time), data=bytes(data),
                                publish_time=int(log_time if publish_time is None
                                                 else publish_time),
                                sequence=self.counts[topic])

    def flush(self):
        """End the chunk in progress and flush the file to the operating system."""
        if not self.closed:
            self.writer.flush()

    def close(self):
        """Write the summary (schemas, channels, statistics, indexes) and close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            self.writer.finish()
        finally:
            self.stream.close()
