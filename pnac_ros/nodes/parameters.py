"""
Declare a node's parameters from the one table pnac_ros.config.params.PARAMETERS.

Every parameter gets a descriptor: its description, FloatingPointRange / IntegerRange for
scalars with limits, the allowed choices in ``additional_constraints`` and ``read_only``
unless it may change at runtime (``RUNTIME``). One on-set-parameters callback runs the
table's own check (type, finiteness, range, choices; string arrays element by element) for
the values given at startup and for every later set request, so a bad value is rejected
with a reason that names the parameter. A parameter file or ``-p`` naming a parameter that
is not in the table at all is an error (a typo must not fall back to a default).
"""

import math
import sys

from pnac_ros.config.params import PARAMETERS
from pnac_ros.config.regions import ConfigError
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter as RosParameter

__all__ = ['NODE_PARAMETERS', 'RUNTIME', 'check', 'declare_parameters', 'describe',
           'use_sim_time_by_default']

_COMMON = ('task', 'task_file', 'seed', 'trial', 'safe_region_file', 'diagnostics_period',
           'run_id')
_LEARNING = ('algorithm', 'critic', 'gamma', 'lambda', 'unbiased', 'critic_alpha',
             'critic_alpha_tau', 'actor_alpha', 'actor_alpha_tau', 'normalise', 'trust_region',
             'solver', 'update_every', 'update_episodes', 'warmup_episodes', 'window',
             'forgetting', 'ridge', 'settle_angle', 'w_after_update', 'w_decay', 'fisher_beta',
             'fisher_mu', 'fisher_mu_tau', 'fisher_closed_form', 'reward_bound', 'feature_bound',
             'bound_multiple', 'state_bound', 'numerics_error_after', 'kl_episode',
             'significance')
_SEARCH = ('search_fraction', 'search_kl', 'search_pairs', 'search_kappa',   # pnac-ps:
           'search_significance', 'search_face_shrink', 'search_sigma_floor')   # search_params
NODE_PARAMETERS = {
    'simulator': _COMMON + ('episodes', 'real_time', 'wait_for_nodes', 'clock_period',
                            'start_timeout', 'step_timeout', 'state_repeat',
                            'thread_priority', 'lock_memory', 'gains_key_file', 'fast_cdr'),
    'controller': _COMMON + ('sigma', 'gate', 'state_timeout', 'safe_command',
                             'learner_timeout', 'max_gains_rate', 'gains_key_file',
                             'state_file', 'thread_priority', 'lock_memory', 'fast_cdr'),
    'learner': _COMMON + _LEARNING + ('sigma', 'controller_node', 'gains_readers',
                                      'start_timeout',
                                      'checkpoint_file', 'gains_key_file', 'fast_cdr',
                                      'episodes',
                                      'certify_pairs', 'certify_every', 'certify_delta',
                                      'certify_margin', 'certify_noise', 'certify_shrink')
    + _SEARCH,
    'recorder': _COMMON + ('algorithm', 'gate', 'bag', 'record_topics', 'params_file',
                           'gains_key_file'),
    'plant': _COMMON + ('real_time_factor',),
    'param_tuner': _COMMON + _SEARCH + ('episodes', 'certify_pairs', 'certify_every',
                                        'certify_delta', 'certify_margin', 'certify_shrink',
                                        'summary_file', 'wait_for_recorder', 'tuner_search',
                                        'evaluate_episodes'),
}
# Parameters that may be set while a node runs; every other one is read-only.
RUNTIME = {
    'simulator': ('diagnostics_period', 'start_timeout', 'step_timeout'),
    'controller': ('diagnostics_period',),
    'learner': ('diagnostics_period', 'actor_alpha', 'actor_alpha_tau', 'critic_alpha',
                'critic_alpha_tau'),
    'recorder': ('diagnostics_period',),
    'plant': ('diagnostics_period', 'real_time_factor'),
    'param_tuner': ('diagnostics_period',),
}
# Step sizes changed while running stay within RUNTIME_FACTOR (up) and RUNTIME_FACTOR**2
# (down) of their start values: an operator's tweak, not a jump to the bounds of the table.
RUNTIME_SCALED, RUNTIME_FACTOR = ('actor_alpha', 'critic_alpha'), 10
_BUILTIN = ('use_sim_time', 'start_type_description_service')
_BIG = sys.float_info.max      # an open end: inf itself would pass rclpy's edge test


def describe(name, read_only=True):
    """Return the ParameterDescriptor of table entry `name`."""
    spec = PARAMETERS[name]
    d = ParameterDescriptor(description=spec.description, read_only=read_only)
    kind = type(spec.default)
    notes = []
    if kind is float:
        d.floating_point_range = [FloatingPointRange(
            from_value=-_BIG if spec.low is None else float(spec.low),
            to_value=_BIG if spec.high is None else float(spec.high), step=0.0)]
        notes.append('finite')
    elif kind is int and (spec.low is not None or spec.high is not None):
        d.integer_range = [IntegerRange(
            from_value=-2**63 if spec.low is None else int(spec.low),
            to_value=2**63 - 1 if spec.high is None else int(spec.high), step=1)]
    if spec.choices is not None:
        notes.append('one of: ' + ', '.join(spec.choices))
    if kind is list:
        notes.append('non-empty list of finite numbers' if all(
            isinstance(v, float) for v in spec.default) else 'non-empty names')
    d.additional_constraints = '; '.join(notes)
    return d


def _python(value):
    """Return a parameter value as plain Python (arrays as lists)."""
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return list(value)
    return value


def check(node_name, name, value):
    """Return the checked, converted value of table entry `name`, or raise ConfigError."""
    value = PARAMETERS[name].check(name, _python(value), node_name)
    if isinstance(value, list) and all(isinstance(v, float) for v in PARAMETERS[name].default):
        if not value or not all(isinstance(v, float) and math.isfinite(v) for v in value):
            raise ConfigError(f'{node_name}: {name}: expected a non-empty list of finite '
                              f'numbers, got {value!r}')
    elif isinstance(value, list):
        if not value or not all(isinstance(v, str) and v for v in value):
            raise ConfigError(f'{node_name}: {name}: expected a non-empty list of non-empty '
                              f'names, got {value!r}')
    return value


def _unknown(node, own=()):
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    return sorted(n for n in overrides if n not in PARAMETERS and n not in _BUILTIN
                  and not n.startswith(('qos_overrides.',) + tuple(own)))


def declare_parameters(node, role, on_change=None, own=()):
    """
    Declare the parameters of `role` on `node`; return their checked values as a dict.

    Names starting with a prefix of ``own`` are the node's own (it declares and checks
    them itself), not unknown.

    The dict is kept up to date when a runtime set succeeds; ``on_change(name, value)`` is
    called for each changed parameter after the change. Raises ConfigError naming the
    parameter for any bad or unknown value given at startup.
    """
    names, where = NODE_PARAMETERS[role], node.get_name()
    unknown = _unknown(node, own)
    if unknown:
        raise ConfigError(f'{where}: {unknown[0]}: unknown parameter (not in '
                          'pnac_ros.config.params.PARAMETERS; a typo?)')
    values = {}

    def validate(params):
        for p in params:
            if p.name in names:
                try:
                    check(where, p.name, p.value)
                    if p.name in values:            # a change while the node runs
                        _within_runtime_bounds(where, p.name, started[p.name], p.value)
                except ConfigError as exc:
                    node.get_logger().warning(f'parameter change refused: {exc}')
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def changed(params):
        for p in params:
            if p.name in names and p.name in values:
                before, values[p.name] = values[p.name], check(where, p.name, p.value)
                # logged, and recorded from /parameter_events (a recorded topic)
                node.get_logger().warning(f'parameter {p.name} changed while running: '
                                          f'{before!r} -> {values[p.name]!r}')
                if on_change is not None:
                    on_change(p.name, values[p.name])

    node.add_on_set_parameters_callback(validate)
    for name in names:
        spec = PARAMETERS[name]
        try:
            node.declare_parameter(name, spec.default,
                                   describe(name, read_only=name not in RUNTIME[role]))
        except InvalidParameterTypeException as exc:
            kind = {bool: 'bool', int: 'integer', float: 'double', str: 'string',
                    list: 'array'}[type(spec.default)]
            if kind == 'array':
                kind = f'{"double" if isinstance(spec.default[0], float) else "string"} array'
            raise ConfigError(f'{where}: {name}: expected a {kind} ({exc})') from None
        except InvalidParameterValueException as exc:
            reason = str(exc).split('Reason: ', 1)[-1]
            raise ConfigError(reason if name in reason else f'{where}: {name}: {reason}') \
                from None
        values[name] = check(where, name, node.get_parameter(name).value)
    started = dict(values)
    node.add_post_set_parameters_callback(changed)
    return values


def _within_runtime_bounds(where, name, start, value):
    """Raise ConfigError unless a runtime step size stays near its start (RUNTIME_FACTOR)."""
    if name in RUNTIME_SCALED and not start / RUNTIME_FACTOR**2 <= value \
            <= start * RUNTIME_FACTOR:
        raise ConfigError(f'{where}: {name}: {value!r} while running: at most '
                          f'{RUNTIME_FACTOR}x and at least 1/{RUNTIME_FACTOR**2} of the '
                          f'value it started with ({start!r}); restart to go further')


def use_sim_time_by_default(node):
    """Turn use_sim_time on unless it was given explicitly (parameter file or -p)."""
    if 'use_sim_time' not in (getattr(node, '_parameter_overrides', {}) or {}):
        node.set_parameters([RosParameter('use_sim_time', value=True)])
