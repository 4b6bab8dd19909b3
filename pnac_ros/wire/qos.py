"""The QoS profiles of the pnac_ros topics (one place, so every node agrees)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_parameter_events, QoSProfile,
                       ReliabilityPolicy)

if TYPE_CHECKING:       # for the checker only: the imports at run time stay rclpy.qos
    from rclpy.topic_endpoint_info import TopicEndpointInfo

__all__ = ['APPLIED', 'CLOCK', 'COMMAND', 'DIAGNOSTICS', 'EVENTS', 'GAINS_IN', 'LATCHED',
           'LATCHED_LOG', 'STATE', 'STEP', 'adapted']

# The per-step topics keep the last DEEP samples for every reliable reader: a reader that
# falls behind (the recorder, a monitor) may lag that far without losing a message. Not
# KEEP_ALL: a reader killed with SIGKILL stays matched until its lease expires, and a
# KEEP_ALL writer would block once its history filled up for that dead reader.
DEEP = 10000
# The transition record.
STEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# One command per state in lock-step.
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP,
                     reliability=ReliabilityPolicy.RELIABLE)
# Gains, applied gains and the safe region: the latest value, also for late joiners.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The controller's applied gains: latched, and the last 100 for a reader that matches late
# (a recorder or bringup meeting a respawned controller, whose startup answer is followed
# at once by its answer to the learner's latched gains, would otherwise lose the first).
APPLIED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Readers that record every latched message (monitor, tests): the writer's last sample on
# joining, then a deep queue, so that a busy reader loses none (compatible with LATCHED).
LATCHED_LOG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Operator actions (/pnac/operator): each one kept for a reader that joins later.
EVENTS = APPLIED
# Operator requests: reliable, not kept for a reader that joins later (a learner that
# respawns must not act on an old request).
REQUESTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)
# The recorder's acknowledgements of the gains it wrote (/pnac/recorded): reliable, not
# kept for a reader that joins later (only the learner's current gains matter).
RECORDED = REQUESTS
# The controller's gains reader: every message is handled (a burst of foreign ones cannot
# displace the learner's gains from a one-sample queue), the writer's latest on joining.
GAINS_IN = LATCHED_LOG
# /joint_states for viewers and loggers (the learner does not depend on it).
STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP,
                   reliability=ReliabilityPolicy.RELIABLE)
# /clock: reliable, so that both reliable and best-effort (rclpy's TimeSource) readers match.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP,
                   reliability=ReliabilityPolicy.RELIABLE)

# A user's reward topic (the param tuner): best effort, so that a best-effort (sensor data)
# writer matches as well as a reliable one.
REWARDS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP,
                     reliability=ReliabilityPolicy.BEST_EFFORT)

# rclpy's /parameter_events writer (reliable, volatile, depth 1000).
PARAMETER_EVENTS = qos_profile_parameter_events

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)


def adapted(infos: Sequence[TopicEndpointInfo], latched: bool = False,
            history: HistoryPolicy = HistoryPolicy.KEEP_ALL, depth: int = 1000) -> QoSProfile:
    """
    Return a subscription QoS that matches every publisher in `infos` (as rosbag2 does).

    Reliable if all publishers are reliable, else best effort; transient local if all are
    (latched messages are then received), else volatile. Without publishers: reliable,
    transient local when `latched`.
    """
    if infos:
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      for i in infos)
    else:
        reliable = True
    return QoSProfile(history=history, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)
