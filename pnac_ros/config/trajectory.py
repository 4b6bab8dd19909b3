"""
Joint trajectories as joint_trajectory_controller samples them, and a tuning episode's one.

A trajectory is a start time S and points (time_from_start t_k, positions p_k, velocities
v_k or None), t_k strictly increasing. ``sample`` follows ros2_controllers'
``Trajectory::sample``: before the first point it interpolates from the state held when the
trajectory arrived (time R, positions and velocities) to the first point at S + t_0;
between points it interpolates each segment, linearly when the points carry positions only
and as a cubic Hermite segment when they carry velocities too; after the last point it
holds the last positions at zero velocity.

``episode_points`` is the trajectory of one tuning episode of a task: ``approach`` seconds
to the task's first set-point, ``settle`` seconds held there, then the task's set-points,
each change a cubic ramp of ``ramp`` seconds starting at its switch time, held to the end
of the episode. The tracking window, where the cost is summed, is [S + approach + settle,
that + duration); inside it the reference is the trajectory's sample, so that the cost
compares the robot to what the controller was asked to track.
"""

from collections.abc import Sequence

import numpy as np
from pnac_ros.core.array_types import ArrayLike, FloatArray

__all__ = ['episode_points', 'Point', 'sample']

# (time_from_start s, positions (n,), velocities (n,) or None)
Point = tuple[float, ArrayLike, ArrayLike | None]


def _segment(t0: float, p0: FloatArray, v0: FloatArray | None, t1: float, p1: FloatArray,
             v1: FloatArray | None, t: float) -> tuple[FloatArray, FloatArray]:
    """Return (positions, velocities) at t in [t0, t1] of one segment."""
    T = t1 - t0
    if T <= 0.0:
        return np.array(p1, dtype=float), np.zeros(len(p1))
    if v0 is None or v1 is None:
        s = (t - t0) / T
        return p0 + s * (p1 - p0), (p1 - p0) / T
    s = (t - t0) / T
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, \
        s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, \
        3 * s**2 - 2 * s
    pos = h00 * p0 + h10 * T * v0 + h01 * p1 + h11 * T * v1
    vel = (d00 * p0 + d10 * T * v0 + d01 * p1 + d11 * T * v1) / T
    return pos, vel


def sample(start: float, points: Sequence[Point], t: float,
           before: tuple[float, ArrayLike, ArrayLike] | None = None
           ) -> tuple[FloatArray, FloatArray]:
    """
    Return (positions, velocities) of a trajectory at time t (module docstring).

    ``points`` is a list of (time_from_start, positions, velocities or None); ``before``
    is (R, positions, velocities), the state held when the trajectory arrived, needed only
    for t before the first point.
    """
    t0, p0, v0 = points[0]
    p0 = np.asarray(p0, dtype=float)
    if t < start + t0:
        if before is None:
            raise ValueError('sampling before the first point needs the state before it')
        r, q, qd = before
        return _segment(r, np.asarray(q, float), None if v0 is None else np.asarray(qd, float),
                        start + t0, p0, None if v0 is None else np.asarray(v0, float), t)
    for (ta, pa, va), (tb, pb, vb) in zip(points, points[1:]):
        if start + ta <= t < start + tb:
            return _segment(start + ta, np.asarray(pa, float),
                            None if va is None else np.asarray(va, float), start + tb,
                            np.asarray(pb, float), None if vb is None else np.asarray(vb, float),
                            t)
    return np.asarray(points[-1][1], dtype=float), np.zeros(len(p0))


def episode_points(setpoints: ArrayLike, switch_times: ArrayLike, duration: float,
                   approach: float, settle: float, ramp: float) -> tuple[list[Point], float]:
    """
    Return (points, window start) of a tuning episode (module docstring).

    ``setpoints`` (k, n), ``switch_times`` (k,) from 0 (pnac_ros.config.task_file); every
    point carries zero velocities. ramp must be shorter than each hold.
    """
    setpoints = np.asarray(setpoints, dtype=float)
    switches = np.asarray(switch_times, dtype=float)
    zero = np.zeros(setpoints.shape[1])
    w = approach + settle
    points: list[Point] = [(approach, setpoints[0], zero), (w, setpoints[0], zero)]
    for k in range(1, len(setpoints)):
        s = float(switches[k])
        if s >= duration:
            break
        points += [(w + s, setpoints[k - 1], zero), (w + s + ramp, setpoints[k], zero)]
    if w + duration > points[-1][0]:
        points.append((w + duration, points[-1][1], zero))
    # two points at one time (a switch at 0, or at the window's start) make no segment
    kept: list[Point] = [points[0]]
    for point in points[1:]:
        if point[0] > kept[-1][0]:
            kept.append(point)
        else:
            kept[-1] = point
    return kept, w
