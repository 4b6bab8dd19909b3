"""
Benchmark: the garbage collector's full-collection pause in a node process (not a test).

Builds a controller node (uBot, its defaults) in this process, as its own process
would, and times gc.collect() --repeat times (median and max, in ms) before and after
pnac_ros.nodes.runner.freeze_startup_objects(), which every node's main calls once its
entities exist. Python runs such a collection by itself whenever enough surviving objects
pile up; in real time it stalls the node's callbacks for as long as it takes.
Usage: python bench/gc_pause.py [--repeat 5] [--json]
"""

import argparse
import gc
import json
import os
from pathlib import Path
import statistics
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def pauses(repeat):
    """Return the full-collection times (ms) of `repeat` calls."""
    out = []
    for _ in range(repeat):
        start = time.perf_counter()
        gc.collect()
        out.append((time.perf_counter() - start) * 1e3)
    return out


def main(argv=None):
    """Measure; print a line per case (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '143')
    import rclpy
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.nodes.runner import freeze_startup_objects
    from rclpy.parameter import Parameter
    rclpy.init()
    node = ControllerNode(parameter_overrides=[Parameter('task', value='ubot')])
    try:
        tracked = len(gc.get_objects())
        before = pauses(args.repeat)
        frozen = freeze_startup_objects()
        after = pauses(args.repeat)
    finally:
        gc.unfreeze()
        node.destroy_node()
        rclpy.try_shutdown()
    result = {'tracked_objects': tracked, 'frozen_objects': frozen,
              'before_ms': {'median': statistics.median(before), 'max': max(before)},
              'after_ms': {'median': statistics.median(after), 'max': max(after)}}
    if args.json:
        print(json.dumps(result))
    else:
        print(f'controller process: {tracked} objects tracked by the collector')
        for case in ('before', 'after'):
            r = result[f'{case}_ms']
            print(f'  full collection {case:>6} freeze_startup_objects(): median '
                  f'{r["median"]:.2f} ms, max {r["max"]:.2f} ms ({args.repeat} calls)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
