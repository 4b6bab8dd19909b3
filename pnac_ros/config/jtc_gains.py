"""
The gains of one joint of ros2_control's joint_trajectory_controller, and when they apply.

A ``joint_trajectory_controller`` on an effort interface declares, per joint, the ROS
parameters ``gains.<joint>.<field>`` for the fields of ``FIELDS`` (its generated parameter
library; defaults in ``DEFAULTS``). Whenever they change, the controller hands each joint's
group to control_toolbox's ``Pid::set_gains``, which validates the group
(``Gains::validate`` and ``AntiWindupStrategy::validate``) and, when it is invalid, prints
"Skipping new gains" and keeps the gains it had, while the parameter set already reported
success and the parameters hold the new values. ``group_error`` is that validation, rule for
rule, so that both the simulated controller (pnac_ros.sims.jtc_plant) and whoever reads the
parameters back (the tuner, the audit) know whether a group is in force. Neither p, i nor d
is checked by the controller (sign, finiteness): the region is the only check on them.
"""

from collections.abc import Mapping
import math
from typing import Any

__all__ = ['DEFAULTS', 'FIELDS', 'group_error', 'parameter_name', 'STRATEGIES']

STRATEGIES = ('back_calculation', 'conditional_integration', 'none')
DEFAULTS = {'p': 0.0, 'i': 0.0, 'd': 0.0, 'ff_velocity_scale': 0.0,
            'u_clamp_max': math.inf, 'u_clamp_min': -math.inf,
            'i_clamp_max': math.inf, 'i_clamp_min': -math.inf,
            'antiwindup_strategy': 'none', 'tracking_time_constant': 0.0,
            'error_deadband': 0.0}
FIELDS = tuple(DEFAULTS)


def parameter_name(joint: str, field: str) -> str:
    """Return the ROS parameter of a joint's gains field: ``gains.<joint>.<field>``."""
    return f'gains.{joint}.{field}'


def group_error(group: Mapping[str, object]) -> str:
    """
    Return why control_toolbox skips a joint's gains group, or '' when it applies them.

    ``group`` maps the fields of FIELDS to values (a missing field has its default). The
    rules of ``Gains::validate`` and ``AntiWindupStrategy::validate``: u_clamp_min <
    u_clamp_max (false for NaN), i_clamp_min <= 0 <= i_clamp_max, a known strategy, and a
    finite tracking_time_constant >= 0 for back_calculation.
    """
    g: dict[str, Any] = dict(DEFAULTS, **group)
    u_min, u_max = float(g['u_clamp_min']), float(g['u_clamp_max'])
    if not u_min < u_max:
        return f'u_clamp_min ({u_min}) must be less than u_clamp_max ({u_max})'
    if g['antiwindup_strategy'] not in STRATEGIES:
        return f'antiwindup_strategy {g["antiwindup_strategy"]!r} is not one of {STRATEGIES}'
    ttc = float(g['tracking_time_constant'])
    if g['antiwindup_strategy'] == 'back_calculation' and not (ttc >= 0 and math.isfinite(ttc)):
        return f'back_calculation needs a finite tracking_time_constant >= 0, got {ttc}'
    if float(g['i_clamp_min']) > 0:
        return f'i_clamp_min ({g["i_clamp_min"]}) must be <= 0'
    if float(g['i_clamp_max']) < 0:
        return f'i_clamp_max ({g["i_clamp_max"]}) must be >= 0'
    return ''
