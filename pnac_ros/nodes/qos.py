"""The QoS profiles of the pnac_ros topics (one place, so every node agrees)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['CLOCK', 'COMMAND', 'DIAGNOSTICS', 'LATCHED', 'LATCHED_LOG', 'STATE', 'STEP',
           'adapted']

# The transition record: nothing may be lost or dropped, whatever the learner's backlog.
STEP = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE)
# One command per state in lock-step; keep all, so that no reliable reader (a recorder that
# falls behind) ever misses one: a slow reader slows the graph instead.
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
# Gains, applied gains and the safe region: the latest value, also for late joiners.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Readers that record every latched message (monitor, tests): the writer's last sample on
# joining, then a deep queue, so that a busy reader loses none (compatible with LATCHED).
LATCHED_LOG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /joint_states for viewers and loggers (the learner does not depend on it); keep all, like
# COMMAND, so that a recorder misses none.
STATE = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
# /clock: reliable, so that both reliable and best-effort (rclpy's TimeSource) readers match;
# keep all, like COMMAND.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)


def adapted(infos, latched=False, history=HistoryPolicy.KEEP_ALL, depth=1000):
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
