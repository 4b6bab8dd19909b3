"""
control_toolbox's PID, one per joint, as joint_trajectory_controller runs it on efforts.

Per joint and update (``Pid::compute_command(error, error_dot, dt)``): the unsaturated
command p e + i_term + d edot is clamped to [u_clamp_min, u_clamp_max]; outside the error
deadband the integral grows by the strategy's rule (none: dt i e; conditional_integration:
not while saturated and pushing further; back_calculation: dt (i e + (u - u_unsat) / T_t)),
then is clamped to [i_clamp_min, i_clamp_max]. The controller's effort is ff_velocity_scale
v_ref + that command (joint_trajectory_controller's closed-loop adapter). ``set_gains``
applies a joint's group only when pnac_ros.config.jtc_gains.group_error finds nothing
(else the old group stays, "Skipping new gains"), and sets back_calculation's default
tracking time constant as ``Pid::set_gains`` does.
"""

import math

import numpy as np
from pnac_ros.config.jtc_gains import DEFAULTS, FIELDS, group_error

__all__ = ['JointPids']


class JointPids:
    """The PIDs of n joints; ``groups[j]`` is the group in force for joint j."""

    def __init__(self, n):
        self.groups = [dict(DEFAULTS) for _ in range(n)]
        self.i_term = np.zeros(n)
        self.skipped = []               # (joint index, reason) of every skipped group

    def set_gains(self, j, group):
        """Apply joint j's group unless control_toolbox would skip it; return the reason."""
        g = dict(DEFAULTS, **{k: group[k] for k in FIELDS if k in group})
        reason = group_error(g)
        if reason:
            self.skipped.append((j, reason))
            return reason
        if g['antiwindup_strategy'] == 'back_calculation' and g['tracking_time_constant'] == 0:
            if g['d'] != 0 and g['i'] != 0:
                g['tracking_time_constant'] = math.sqrt(g['d'] / g['i'])
            elif g['i'] != 0:
                g['tracking_time_constant'] = g['p'] / g['i']
        self.groups[j] = g
        return ''

    def reset(self):
        """Clear the integrals (a controller restart)."""
        self.i_term[:] = 0.0

    def effort(self, error, error_dot, v_ref, dt):
        """Return the efforts of one update of period dt (module docstring)."""
        out = np.empty(len(self.groups))
        for j, g in enumerate(self.groups):
            e, ed = float(error[j]), float(error_dot[j])
            if not (math.isfinite(e) and math.isfinite(ed)):
                out[j] = math.nan
                continue
            unsat = g['p'] * e + self.i_term[j] + g['d'] * ed
            u = unsat
            if math.isfinite(g['u_clamp_min']) or math.isfinite(g['u_clamp_max']):
                u = min(max(unsat, g['u_clamp_min']), g['u_clamp_max'])
            if abs(e) > g['error_deadband']:
                strategy = g['antiwindup_strategy']
                if strategy == 'back_calculation' and g['i'] != 0:
                    self.i_term[j] += dt * (g['i'] * e
                                            + (u - unsat) / g['tracking_time_constant'])
                elif strategy == 'conditional_integration':
                    if not (u != unsat and e * unsat > 0):
                        self.i_term[j] += dt * g['i'] * e
                elif strategy == 'none':
                    self.i_term[j] += dt * g['i'] * e
            self.i_term[j] = min(max(self.i_term[j], g['i_clamp_min']), g['i_clamp_max'])
            out[j] = g['ff_velocity_scale'] * float(v_ref[j]) + u
        return out
