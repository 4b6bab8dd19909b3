"""
trajectory_msgs/JointTrajectory to and from the points of pnac_ros.config.trajectory.

Points are (time_from_start s, positions (n,), velocities (n,) or None) in a controller's
joint order; the message's header.stamp is the start time (0: start on receipt), its
joint_names any order of the controller's joints. ``read_trajectory`` checks what a
joint_trajectory_controller checks before it takes a trajectory (all joints, one position
per joint, velocities none or one per joint, finite values, strictly increasing times) and
returns the reason it would reject one instead of points.
"""

from collections.abc import Sequence
import math

from builtin_interfaces.msg import Duration
import numpy as np
from numpy.typing import ArrayLike
from pnac_ros.wire.messages import stamp_ns, time_msg
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

__all__ = ['read_trajectory', 'trajectory_message']

# pnac_ros.config.trajectory.Point (the wire does not import the configuration layer)
Point = tuple[float, ArrayLike, ArrayLike | None]


def trajectory_message(joints: Sequence[str], start_ns: int,
                       points: Sequence[Point]) -> JointTrajectory:
    """Return the JointTrajectory of points for joints, starting at start_ns (0: now)."""
    msg = JointTrajectory(joint_names=list(joints))
    msg.header.stamp = time_msg(int(start_ns))
    for t, positions, velocities in points:
        ns = int(round(t * 1e9))
        point = JointTrajectoryPoint(
            positions=np.asarray(positions, dtype=float).tolist())
        if velocities is not None:
            point.velocities = np.asarray(velocities, dtype=float).tolist()
        point.time_from_start = Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg.points.append(point)
    return msg


def read_trajectory(msg: JointTrajectory, joints: Sequence[str]
                    ) -> tuple[int | None, list[Point] | None, str]:
    """Return (start ns, points, '') in the order of joints, or (None, None, the reason)."""
    if sorted(msg.joint_names) != sorted(joints) or len(set(msg.joint_names)) != len(joints):
        return None, None, (f"joint_names {list(msg.joint_names)} are not the controller's "
                            f'joints {list(joints)}')
    if not msg.points:
        return None, None, 'no points'
    order = [list(msg.joint_names).index(j) for j in joints]
    points: list[Point] = []
    last = -math.inf
    for k, point in enumerate(msg.points):
        t = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
        if not t > last:
            return None, None, f'point {k}: time_from_start {t} s does not increase'
        last = t
        positions = np.asarray(point.positions, dtype=float)
        if positions.shape != (len(joints),):
            return None, None, f'point {k}: {positions.size} positions for {len(joints)} joints'
        velocities = np.asarray(point.velocities, dtype=float)
        if velocities.size not in (0, len(joints)):
            return None, None, f'point {k}: {velocities.size} velocities for {len(joints)} joints'
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(velocities))):
            return None, None, f'point {k}: a value is not finite'
        points.append((t, positions[order], velocities[order] if velocities.size else None))
    if len({p[2] is None for p in points}) > 1:
        return None, None, 'some points have velocities and some do not'
    start = stamp_ns(msg.header.stamp)
    return start, points, ''
