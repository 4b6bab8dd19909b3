"""Rewrite an MCAP bag for the tests: leave out or change metadata records and messages."""

from mcap.reader import make_reader
from mcap.writer import Writer


def copy_bag(src, dst, metadata=None, message=None):
    """
    Copy the bag `src` to `dst` and return `dst`.

    metadata(name, record) returns the record to write (a dict) or None to leave it out;
    message(topic, index on its topic, data) returns the bytes to write or None to leave
    the message out. Channels and schemas are copied as recorded.
    """
    with open(src, 'rb') as f, open(dst, 'wb') as out:
        reader = make_reader(f)
        info = reader.get_summary()
        writer = Writer(out)
        writer.start(profile='ros2', library='test')
        for m in reader.iter_metadata():
            record = dict(m.metadata) if metadata is None else metadata(m.name,
                                                                        dict(m.metadata))
            if record is not None:
                writer.add_metadata(m.name, record)
        ids = {s.id: writer.register_schema(s.name, s.encoding, s.data)
               for s in info.schemas.values()}
        chans = {c.id: writer.register_channel(c.topic, c.message_encoding, ids[c.schema_id],
                                               c.metadata) for c in info.channels.values()}
        counter = {}
        for _, channel, m in reader.iter_messages(log_time_order=False):
            i = counter.setdefault(channel.topic, 0)
            counter[channel.topic] += 1
            data = m.data if message is None else message(channel.topic, i, m.data)
            if data is not None:
                writer.add_message(chans[channel.id], m.log_time, data, m.publish_time)
        writer.finish()
    return dst
