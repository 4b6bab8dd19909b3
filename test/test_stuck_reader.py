"""A reader of /pnac/gains that never acknowledges delays none of the learner's gains."""

import json
import os
import signal
import sys

from pnac_ros.bags.reader import read_bag
from processes import Bringup
import pytest

# A stranger on the domain: a reliable, transient-local reader of /pnac/gains that says
# when it has matched the learner's writer, to be stopped (SIGSTOP) from then on.
STRANGER = """
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from pnac_ros.wire import qos
rclpy.init()
node = Node('stranger')
sub = node.create_subscription(Float64MultiArray, '/pnac/gains', lambda m: None, qos.GAINS_IN)
said = False
while rclpy.ok():
    rclpy.spin_once(node, timeout_sec=0.05)
    if not said and sub.get_publisher_count() > 0:
        print('matched', flush=True)
        said = True
"""
EPISODES = 6
DEADLINE = 100


@pytest.mark.timeout(240)
def test_a_stopped_reader_of_the_gains_delays_nothing(ros_env, tmp_path):
    out = tmp_path / 'run'
    with Bringup([], ros_env, command=[sys.executable, '-c', STRANGER]) as stranger:
        with Bringup(['--episodes', str(EPISODES), '--out', str(out)], ros_env) as run:
            stranger.wait_for('^matched$', 60)
            os.kill(stranger.process.pid, signal.SIGSTOP)   # matched, never acknowledges
            try:
                code = run.wait(DEADLINE)
            finally:
                os.kill(stranger.process.pid, signal.SIGKILL)
    text = '\n'.join(run.lines)
    assert code == 0, text
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['episodes'] == EPISODES, text
    # No gains message waited for the stopped reader: a wait is reported after 2 s. (When
    # the learner waited for every DDS reader, this run reported waits of 2 to 16 s for
    # the second gains, until Fast DDS dropped the stopped participant at its lease.) The
    # bag (the recorder, still waited for) holds each one and its acknowledgement.
    assert 'not acknowledged' not in text and 'gave up waiting' not in text, text
    contents = read_bag(out / 'run.mcap')
    assert contents.complete
    assert contents.counts['/pnac/gains'] == len(summary['published_gains']) >= EPISODES
    assert contents.counts['/pnac/recorded'] == contents.counts['/pnac/gains']
