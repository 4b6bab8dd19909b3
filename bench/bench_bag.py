"""
Benchmark: what a bag costs per message, side by side with the raw mcap writer (not a test).

Messages are what a uBot run records per control step: a /pnac/step JointState, a
/joint_states JointState, a /pnac/command Float64MultiArray and a /clock, serialized once
by rclpy (the recorder never re-serializes). Measured in this run:
  writer      pnac_ros.bags.writer.BagWriter.write (channel lookup, counts, zstd chunks)
  raw mcap    mcap.writer.Writer.add_message with the same chunking and compression
  read        pnac_ros.bags.reader.read_bag of the file (CRC-checked linear scan)
  audit       pnac audit's check of the same file (its gain messages only)
Method: one warm-up pass, then --repeat passes of --steps control steps (4 messages each)
into a fresh file in a temporary folder; the median microseconds per message is reported.
Usage: python bench/bench_bag.py [--steps N] [--repeat R] [--json]
"""

import argparse
import json
from pathlib import Path
import statistics
import sys
import tempfile
import time

try:
    from pnac_ros.bags.writer import BagWriter
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pnac_ros.bags.writer import BagWriter
from builtin_interfaces.msg import Time
from mcap.writer import CompressionType, Writer
from pnac_ros.bags.audit import audit_bag
from pnac_ros.bags.metadata import SAFE_REGION, safe_region_record
from pnac_ros.bags.reader import read_bag
from pnac_ros.bags.schema import definition
from pnac_ros.config.regions import load_safe_region
from pnac_ros.wire import messages
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

TYPES = {'/pnac/step': 'sensor_msgs/msg/JointState',
         '/joint_states': 'sensor_msgs/msg/JointState',
         '/pnac/command': 'std_msgs/msg/Float64MultiArray', '/clock': 'rosgraph_msgs/msg/Clock',
         '/pnac/gains': 'std_msgs/msg/Float64MultiArray'}


def _messages(steps):
    """Return [(topic, bytes)] for `steps` control steps (and a gains message per 2000)."""
    enc = messages.StepEncoder(messages.step_names(1, 5))
    joints = messages.JointStateEncoder('ubot')
    out = []
    for t in range(steps):
        stamp = messages.time_msg(t * 10_000_000)
        obs = [0.01 * t, 0.1, 0.0, 0.2, 0.3]
        out.append(('/clock', serialize_message(Clock(clock=Time(sec=t // 100)))))
        out.append(('/joint_states', serialize_message(joints.encode(stamp, obs))))
        out.append(('/pnac/step', serialize_message(enc.encode(
            stamp, t // 2000, t % 2000, -0.01, (0, 0, 0, 1), [0.5], obs))))
        out.append(('/pnac/command', serialize_message(messages.array_message(
            [0.5], messages.tag('command', episode=t // 2000, step=t % 2000)))))
        if t % 2000 == 0:
            out.append(('/pnac/gains', serialize_message(messages.array_message(
                [35.0, 6.0], messages.tag('gains', episode=t // 2000)))))
    return out


def _ours(path, msgs):
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    bag = BagWriter(path)
    bag.add_metadata(SAFE_REGION, safe_region_record(region, theta0))
    for topic, kind in TYPES.items():
        bag.channel(topic, kind)
    start = time.perf_counter()
    for i, (topic, data) in enumerate(msgs):
        bag.write(topic, data, 1_000_000 * i)
    bag.close()
    return time.perf_counter() - start


def _raw(path, msgs):
    with open(path, 'wb') as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile='ros2')
        ids = {}
        for topic, kind in TYPES.items():
            schema = w.register_schema(kind, 'ros2msg', definition(kind).encode())
            ids[topic] = w.register_channel(topic, 'cdr', schema)
        start = time.perf_counter()
        for i, (topic, data) in enumerate(msgs):
            w.add_message(ids[topic], 1_000_000 * i, data, 1_000_000 * i)
        w.finish()
        return time.perf_counter() - start


def _timed(fn):
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None):
    """Run the benchmark and print a table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    msgs = _messages(args.steps)
    n = len(msgs)
    times = {'writer': [], 'raw mcap': [], 'read': [], 'audit': []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat + 1):
            ours, raw = Path(tmp) / f'ours{r}.mcap', Path(tmp) / f'raw{r}.mcap'
            sample = {'writer': _ours(ours, msgs), 'raw mcap': _raw(raw, msgs),
                      'read': _timed(lambda: read_bag(ours)),
                      'audit': _timed(lambda: audit_bag(ours))}
            if r:                   # pass 0 is the warm-up
                for k, v in sample.items():
                    times[k].append(v)
        size = ours.stat().st_size
    us = {k: statistics.median(v) / n * 1e6 for k, v in times.items()}
    result = {'messages': n, 'bytes': size, 'us_per_message': us,
              'writer_vs_raw': us['writer'] / us['raw mcap']}
    if args.json:
        print(json.dumps(result))
        return 0
    print(f'bag of {n} messages ({args.steps} uBot steps), {size / 1e6:.2f} MB, median of '
          f'{args.repeat} passes')
    for k, v in us.items():
        print(f'  {k:<9} {v:7.2f} us/message  ({1e6 / v:,.0f} messages/s)')
    print(f'  writer / raw mcap writer: {result["writer_vs_raw"]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
