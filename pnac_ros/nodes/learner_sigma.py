"""
Where the learner's exploration sigma comes from: the run's configuration, else the controller.

The ``sigma`` parameter, when given (the /** section of a parameter file, read by the
controller too, or ``-p sigma:=S``; bringup always gives it), is the run's. Only when it is
not given, and authentication is off, is it read from the controller's parameter service
(``controller_node``): unauthenticated, any node can answer, and a warning says so. With
authentication on and no sigma the learner refuses to start (a ConfigError naming it).
"""

import time

from pnac_ros.config.regions import ConfigError
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType

__all__ = ['SigmaSource']


class SigmaSource:
    """Call ``on_sigma(sigma, source)`` once the sigma is known (``on_fail(message)`` else)."""

    def __init__(self, node, on_sigma, on_fail):
        self.node, self.on_sigma, self.on_fail, self.future = node, on_sigma, on_fail, None
        p = node.p
        self.given = 'sigma' in (getattr(node, '_parameter_overrides', {}) or {})
        if node.key is not None and not self.given:
            raise ConfigError('learner: sigma: not given; with authentication on it is not '
                              "taken from another node's answer: set it under /** in the "
                              'parameter file (controller and learner read it) or -p sigma:=S')
        self.client = None
        if not self.given:
            node.get_logger().warning(f'sigma not given: read from the parameter service of '
                                      f'{p["controller_node"]!r} (unauthenticated: any node '
                                      'can answer; set it under /** in the parameter file)')
            self.client = node.create_client(GetParameters,
                                             f'{p["controller_node"]}/get_parameters')
        self.timer = node.create_timer(0.05, self._tick,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _tick(self):
        if self.future is not None:
            return
        name = self.node.p['controller_node']
        if self.given:
            self.timer.cancel()
            self.on_sigma(self.node.p['sigma'], 'the run configuration')
        elif time.monotonic() > self.node.deadline:     # the learner's start budget
            self.timer.cancel()
            self.on_fail(f'timed out after {self.node.p["start_timeout"]:g} s waiting for the '
                         f'parameter service of {name!r} (for sigma)')
        elif self.client.service_is_ready():
            self.future = self.client.call_async(GetParameters.Request(names=['sigma']))
            self.future.add_done_callback(self._on_answer)

    def _on_answer(self, future):
        self.timer.cancel()
        name = self.node.p['controller_node']
        try:
            values = future.result().values
        except Exception as exc:        # noqa: B902 - the service call itself failed
            return self.on_fail(f'cannot read sigma from {name}: {exc}')
        if len(values) != 1 or values[0].type != ParameterType.PARAMETER_DOUBLE:
            return self.on_fail(f'{name} has no double parameter sigma')
        return self.on_sigma(values[0].double_value, f'{name}, unauthenticated')
