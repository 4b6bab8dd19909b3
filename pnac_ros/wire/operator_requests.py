"""
Operator actions as signed requests: /pnac/operator_request (std_msgs/Float64MultiArray).

std_srvs/Trigger carries no payload, so with authentication on the learner's services
refuse every call and operator actions come as messages on /pnac/operator_request: no
values, the tag ``operator action=K seq=S mac=HEX`` (K the index of the action in
``ACTIONS``, S wall-clock nanoseconds), signed with the run's bound key (`pnac operator ACTION
--run DIR` sends them). The learner takes a request only if its code verifies, its seq is
newer than the last request it took (no replay) and not more than ``MAX_AGE_NS`` away from
its own clock (a request captured earlier is stale, also for a learner respawned since);
its answer goes out on /pnac/operator, naming the request's seq.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from pnac_ros.wire.gains_auth import next_seq
from pnac_ros.wire.tags import parse_label

if TYPE_CHECKING:
    from pnac_ros.wire.gains_auth import GainsKey

__all__ = ['ACTIONS', 'MAX_AGE_NS', 'REQUEST_KIND', 'request_label', 'read_request']

ACTIONS = ('freeze', 'resume', 'rollback_initial', 'rollback_best')
REQUEST_KIND = 'operator'
MAX_AGE_NS = 30 * 10**9


def request_label(key: GainsKey, action: str, last: int = 0) -> tuple[str, int]:
    """Return (the signed tag of a request for `action`, its seq)."""
    seq = next_seq(last)
    head = f'{REQUEST_KIND} action={ACTIONS.index(action)} seq={seq}'
    return key.sign(head, []), seq


def read_request(key: GainsKey, label: str, values: Sequence[float], last: int,
                 now_ns: int) -> tuple[str, int, str]:
    """
    Return (the action, its seq, '') of a valid request, or ('', seq, why not).

    `last` is the seq of the last request taken, `now_ns` the reader's wall clock.
    """
    fields = parse_label(label)[1]
    seq = fields.get('seq', 0)
    if len(values) or not key.verify(label, [], REQUEST_KIND):
        return '', seq, 'not an authenticated operator request'
    index = fields.get('action', -1)
    if not 0 <= index < len(ACTIONS):
        return '', seq, f'no action {index}'
    if seq <= last:
        return '', seq, f'replayed (seq {seq} is not newer than {last})'
    if abs(now_ns - seq) > MAX_AGE_NS:
        return '', seq, (f'stale: sent {(now_ns - seq) / 1e9:.1f} s from now (at most '
                         f'{MAX_AGE_NS / 1e9:g} s)')
    return ACTIONS[index], seq, ''
