"""
A task file's URDF robot under a simulated joint_trajectory_controller on efforts.

The robot is pnac_ros.sims.urdf.URDFJointEnv's (pybullet, fixed base, the task's effort
limits and gravity compensation). Its controller runs inside the plant at the physics rate
(every pybullet step, ``physics_substeps`` per control period), as ros2_control's
controller manager runs a joint_trajectory_controller: it samples the trajectory it holds
(pnac_ros.config.trajectory.sample), and each joint's PID (pnac_ros.sims.jtc_pid) turns the
position and velocity errors into an effort, clipped to the joint's effort limit (the
hardware's), with the gravity torques added when the task says the robot's interface does.
Until the first trajectory it holds the positions it started at, as the controller does
when it is activated; after a trajectory's last point it holds that point. Gains changed
between updates apply at the next update, joint by joint, unless invalid (skipped).

Time is the plant's own: ``k`` physics steps of ``dt_physics`` since the start, reported in
nanoseconds, the clock the node publishes on /clock.
"""

import numpy as np
from pnac_ros.config.trajectory import sample
from pnac_ros.sims.jtc_pid import JointPids
from pnac_ros.sims.urdf import URDFJointEnv

__all__ = ['JTCPlant']


class JTCPlant:
    """The robot and its controller; ``control_period()`` advances one control period."""

    def __init__(self, task, seed=0):
        self.task = task
        self.env = URDFJointEnv(task)
        obs, _ = self.env.reset(seed=seed)          # at rest near the first set-point
        n = task.n
        self.substeps = self.env.substeps
        self.dt_ns = int(round(task.dt * 1e9 / self.substeps))
        self.k = 0
        self.pids = JointPids(n)
        self.q, self.qd = obs[:n].copy(), obs[n:2 * n].copy()
        self.effort = np.zeros(task.n)
        self._pending = None
        self._trajectory = None
        self.hold(self.q)

    @property
    def now_ns(self):
        """Return the plant's time in nanoseconds."""
        return self.k * self.dt_ns

    def hold(self, positions):
        """Hold positions from now on (a one-point trajectory starting now)."""
        zero = np.zeros(self.task.n)
        self._trajectory = (self.now_ns, [(0.0, np.asarray(positions, float), zero)],
                            (self.now_ns, self.q.copy(), self.qd.copy()))

    def follow(self, start_ns, points):
        """
        Take a trajectory: points (time_from_start s, positions, velocities or None).

        start_ns 0 starts it now (the controller's rule for a zero stamp); the state now is
        the start of its first segment.
        """
        now = self.now_ns
        start = now if start_ns == 0 else int(start_ns)
        self._trajectory = (start, points, (now, self.q.copy(), self.qd.copy()))

    def set_gains(self, groups):
        """Queue {joint index: group} to apply at the next update (module docstring)."""
        self._pending = {**(self._pending or {}), **groups}

    def reference(self, t_ns):
        """Return (positions, velocities) the controller tracks at plant time t_ns."""
        start, points, (r, q, qd) = self._trajectory
        return sample(start * 1e-9, points, t_ns * 1e-9, (r * 1e-9, q, qd))

    def control_period(self):
        """Advance one control period; return (time ns, q, qdot, last effort)."""
        limits = self.task.effort_limits
        for _ in range(self.substeps):
            if self._pending is not None:
                for j, group in sorted(self._pending.items()):
                    self.pids.set_gains(j, group)
                self._pending = None
            r, v = self.reference(self.now_ns)
            u = self.pids.effort(r - self.q, v - self.qd, v, self.dt_ns * 1e-9)
            # a NaN effort (a non-finite error) is no torque: pybullet takes no NaN
            self.effort = np.clip(np.nan_to_num(u, nan=0.0), -limits, limits)
            self.q, self.qd = self.env.substep(self.effort)
            self.k += 1
        return self.now_ns, self.q.copy(), self.qd.copy(), self.effort.copy()

    def close(self):
        """Disconnect the simulator."""
        self.env.close()
