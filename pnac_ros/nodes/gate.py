"""
The controller's gate for /pnac/gains: who sent the gains, whether they are new, whether safe.

Checks, in order: the tag's size and grammar and the gains' length (cheap, before any copy
or code; with a key a malformed message is foreign), then with a key the authentication code, the
kind and the sequence number (a message without a valid code, or signed with a tag of
another kind than ``gains``, is foreign, one whose ``seq`` is not newer than the last
applied is a replay, except the very message applied now, which is ``again``: a restarted
controller hears the learner's latched gains once more, pnac_ros.nodes.applied_record;
none of these counts towards the rate limit, so a flood of them cannot displace the
learner's gains), the rate (``max_gains_rate`` per second),
finiteness and (gate on) A theta <= b. Only gains that pass every check may be applied.
"""

from collections import deque
import time
from typing import NamedTuple

import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.run_binding import binding_of
from pnac_ros.config.run_config import load_region
from pnac_ros.wire.gains_auth import GainsKey, split_mac
from pnac_ros.wire.tags import parse_label, usable, well_formed

__all__ = ['GainsGate', 'Verdict', 'node_key']


def node_key(node, off_consequence, spec=None, region=None):
    """
    Return the GainsKey of a node's ``gains_key_file`` parameter, or None when it is empty.

    The key is bound to the run (pnac_ros.config.run_binding: ``run_id``, the task's and
    the region's digests; `spec` and `region` the node's, loaded here if not given), and
    the node logs the binding. Without a key the node logs
    that authentication is off and `off_consequence`; a file that cannot be used is a
    ConfigError naming the node and the parameter.
    """
    p = node.p
    path = p['gains_key_file']
    if not path:
        node.get_logger().warning(f'gains authentication OFF (gains_key_file empty): '
                                  f'{off_consequence}')
        return None
    try:
        key = GainsKey.from_file(path)
    except ValueError as exc:
        raise ConfigError(f'{node.ROLE}: gains_key_file: {exc}') from None
    if spec is None or region is None:
        spec, region, _ = load_region(p)
    binding = binding_of(p, spec, region)
    if not p['run_id']:
        node.get_logger().warning('run_id empty: the codes bind the task and the region but '
                                  'no run, so a message of an earlier run of them verifies '
                                  'under this key (bringup draws a run id per run)')
    node.get_logger().info(f'authentication on: {path}, binding {binding!r}')
    return key.bound(binding)


class Verdict(NamedTuple):
    """The gate's answer for one gains message."""

    reason: str         # '' when the gains may be applied
    foreign: bool       # not from the key holder (no or wrong code, or replayed)
    seq: int            # the message's sequence number (0 without one)
    flood: bool = False     # rejected for coming too fast (its log line may be held back)
    again: bool = False     # the very message applied now, once more (nothing to do)


class GainsGate:
    """Decide for each /pnac/gains message whether its gains may be applied."""

    def __init__(self, region, n, gate=True, key=None, max_rate=20.0):
        self.region, self.n, self.gate, self.key = region, n, gate, key
        self.max_rate, self.times = max_rate, deque()
        self.last_seq = 0           # of the gains applied now (0: the initial gains)
        self.last_code = ''         # their message's code ('' without a key)
        self.rate_checked_at = None     # the time of the last rate check

    def _rate_exceeded(self):
        self.rate_checked_at = now = time.monotonic()     # (read by the tests' model)
        self.times.append(now)
        while self.times and self.times[0] < now - 1.0:
            self.times.popleft()
        return len(self.times) > self.max_rate

    def check(self, values, label):
        """
        Return (the Verdict, the gains as a float array or None) for one message.

        `values` is the message's data as received (any sequence) and `label` its tag. The
        cheap checks come first and touch no value: the tag's grammar and size
        (pnac_ros.wire.tags), then the length; only a message that passes them is copied
        and, with a key, costs an HMAC. With a key a malformed message is foreign (it
        cannot be the learner's); without one it is a rejected message like any other.
        """
        keyed = self.key is not None
        if not well_formed(label) and (keyed or not usable(label)):
            return Verdict('malformed tag (pnac_ros.wire.tags grammar)', keyed, 0), None
        seq = parse_label(label)[1].get('seq', 0)
        if len(values) != self.n:
            return Verdict(f'wrong length {len(values)}, expected {self.n}', keyed, seq), None
        theta = np.array(values, dtype=float)
        if self.key is not None:
            if not split_mac(label)[1]:
                return Verdict('not authenticated (no code)', True, seq), theta
            if not self.key.verify(label, theta):
                return Verdict('not authenticated (wrong code)', True, seq), theta
            kind = label.split()[0]
            if kind != 'gains':     # e.g. a /pnac/deployment message replayed
                return Verdict(f'a signed {kind!r} message, not gains', True, seq), theta
            if seq == self.last_seq and split_mac(label)[1] == self.last_code:
                return Verdict('the gains applied now, again', False, seq, again=True), theta
            if seq <= self.last_seq:
                return Verdict(f'replayed or out of order (seq {seq} is not newer than '
                               f'{self.last_seq})', True, seq), theta
        if self._rate_exceeded():
            return Verdict(f'more than {self.max_rate:g} gains messages per second', False,
                           seq, flood=True), theta
        if not np.all(np.isfinite(theta)):
            return Verdict('non-finite values', False, seq), theta
        if self.gate and not self.region.contains(theta):
            rows = [self.region.row_labels[i] for i in self.region.violated_rows(theta)]
            return Verdict(f'outside the safe region (violates {", ".join(rows)})', False,
                           seq), theta
        return Verdict('', False, seq), theta

    def applied(self, verdict, label=''):
        """Record that the gains of an accepted `verdict` (tag `label`) are applied now."""
        if verdict.seq >= self.last_seq:
            self.last_seq, self.last_code = verdict.seq, split_mac(label)[1]
