"""
The tuner's hold on the target controller's gains: one atomic set, confirmed by reading back.

``apply(theta)`` sends the whole gain vector in one SetParametersAtomically call (a list of
set_parameters would pass through intermediate vectors, one parameter at a time), then
reads back with GetParameters every tuned parameter and every field of each tuned joint's
``gains.<joint>`` group, and confirms the setting only if the values read back equal those
sent exactly (doubles) and each group is one control_toolbox applies
(pnac_ros.config.jtc_gains.group_error: a joint_trajectory_controller that skips a group
still reports success, and its parameters show the new values). The service's reply is
never the confirmation. Anything else raises TargetError naming the parameter: refused,
not answered within the timeout, a value other than the one sent, or a skipped group.
Every request and every read-back is published (/pnac/param_requests, /pnac/param_readback)
so that the bag can attribute the target's /parameter_events.
"""

import json
import math
import time

from pnac_ros.config.jtc_gains import DEFAULTS, group_error
from pnac_ros.nodes.matches import unmatched
from pnac_ros.nodes.runner import STOP_REQUESTED
from pnac_ros.wire import messages, qos
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64MultiArray, String

__all__ = ['KINDS', 'ParamTarget', 'TargetError']

KINDS = {'train': 0, 'test': 1, 'restore': 2, 'initial': 3, 'evaluate': 4}
RECORDED = ('/parameter_events', '/pnac/param_requests', '/pnac/param_readback')


class TargetError(RuntimeError):
    """A setting the target did not confirm (module docstring)."""


class ParamTarget:
    """The target node's gain parameters, set and read back through its services."""

    def __init__(self, node, tune, executor):
        self.node, self.tune, self.executor = node, tune, executor
        self.client = AsyncParameterClient(node, tune.node)
        self.names = list(tune.parameters)
        self.read_names = list(self.names)     # and the groups' fields the target has
        self.requests = node.create_publisher(Float64MultiArray, '/pnac/param_requests',
                                              qos.EVENTS)
        self.readbacks = node.create_publisher(String, '/pnac/param_readback', qos.EVENTS)
        self.seq = 0
        self.last = None            # the values last read back and confirmed

    def _wait(self, future, what):
        """Spin until future is done, within the target's timeout; its result."""
        self.executor.spin_until_future_complete(future, timeout_sec=self.tune.timeout)
        if not future.done():
            raise TargetError(f'{self.tune.node}: no answer to {what} within '
                              f'{self.tune.timeout} s (is the controller running?)')
        return future.result()

    def wait_for_services(self):
        """Wait (bounded) for the target's parameter services."""
        if not self.client.wait_for_services(timeout_sec=self.tune.timeout):
            raise TargetError(f'{self.tune.node}: its parameter services did not appear within '
                              f'{self.tune.timeout} s (tune.node in the task file)')
        prefixes = sorted(self.tune.groups().values())
        if prefixes:        # which fields of the tuned gains groups the target declares
            listed = self._wait(self.client.list_parameters(prefixes), 'list_parameters')
            have = set(listed.result.names)
            self.read_names += [f'{p}.{f}' for p in prefixes for f in DEFAULTS
                                if f'{p}.{f}' in have and f'{p}.{f}' not in self.names]

    def wait_for_readers(self, names, publishers=()):
        """
        Wait (bounded) until the named nodes read the requests, read-backs and events.

        Also each of ``publishers`` (the episodes' trajectories): the named nodes read it
        and every reader the graph shows has matched it (the controller reads it too).
        """
        end = time.monotonic() + self.tune.timeout
        while True:
            # the recorder's readers must also have matched every writer of the target's
            # /parameter_events (its first events are lost otherwise: pnac_ros.nodes.matches)
            missing = [m for pub in (self.requests, self.readbacks, *publishers)
                       for m in self.node.missing_readers(pub, names)] + \
                unmatched(self.node, self.node.matches.reports, names, RECORDED) + [
                    f'match with every reader of {pub.topic_name}' for pub in publishers
                    if pub.get_subscription_count()
                    < len(self.node.get_subscriptions_info_by_topic(pub.topic_name))]
            if not missing:
                return
            if time.monotonic() >= end:
                raise TargetError(f'no {missing[0]} within {self.tune.timeout} s')
            self.executor.spin_once(timeout_sec=0.05)

    def read(self):
        """Return {parameter: value} read back now (TargetError when one is not set)."""
        response = self._wait(self.client.get_parameters(self.read_names), 'get_parameters')
        if len(response.values) != len(self.read_names):    # a name it does not declare
            raise TargetError(f'{self.tune.node}: get_parameters answered '
                              f'{len(response.values)} of {len(self.read_names)} values: does '
                              f'it declare {", ".join(self.names)}?')
        values = dict(zip(self.read_names, map(messages.parameter_value, response.values)))
        unset = [n for n in self.names if not isinstance(values.get(n), float)]
        if unset:
            raise TargetError(f'{self.tune.node}: parameter {unset[0]} is not a double '
                              f'parameter of the node (read {values.get(unset[0])!r})')
        self.readbacks.publish(String(data=json.dumps(
            {'seq': self.seq, 'node': self.tune.node, 'parameters': self.names,
             'values': values},
            default=str)))
        return values

    def vector(self, values):
        """Return the tuned gains of read-back values, in the task's order."""
        return [values[n] for n in self.names]

    def check_groups(self, values):
        """Raise TargetError when the target skips (or would skip) a tuned group."""
        for prefix in self.tune.groups().values():
            group = {f: values[f'{prefix}.{f}'] for f in DEFAULTS
                     if values.get(f'{prefix}.{f}') is not None}
            reason = group_error(group)
            if reason:
                raise TargetError(f'{self.tune.node}: {prefix}: {reason}: control_toolbox '
                                  'skips every change of this group ("Skipping new gains") '
                                  'although the set reports success; fix the group first')

    def apply(self, theta, kind, episode):
        """Set theta atomically and confirm it by reading back; return the values read."""
        if STOP_REQUESTED.is_set() and kind != 'restore':
            raise TargetError('stop requested')
        self.seq += 1
        values = [float(x) for x in theta]
        if not all(math.isfinite(v) for v in values):
            raise TargetError(f'not finite: {values}')
        self.requests.publish(messages.array_message(values, messages.tag(
            'param_set', seq=self.seq, episode=episode, purpose=KINDS[kind])))
        params = [Parameter(n, Parameter.Type.DOUBLE, v) for n, v in zip(self.names, values)]
        response = self._wait(self.client.set_parameters_atomically(params),
                              'set_parameters_atomically')
        if not response.result.successful:
            raise TargetError(f'{self.tune.node}: the set was refused: '
                              f'{response.result.reason or "(no reason given)"}')
        read = self.read()
        for name, sent in zip(self.names, values):
            if read[name] != sent:
                raise TargetError(f'{self.tune.node}: {name} reads back {read[name]!r}, '
                                  f'not the {sent!r} sent')
        self.check_groups(read)
        self.last = read
        return read
