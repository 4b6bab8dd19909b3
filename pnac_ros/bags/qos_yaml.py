"""
QoS profiles as rosbag2 stores them: the ``offered_qos_profiles`` channel metadata.

rosbag2 (Jazzy, format version 9) writes a YAML list with one mapping per publisher:
history, depth, reliability, durability, deadline, lifespan, liveliness,
liveliness_lease_duration ({sec, nsec}) and avoid_ros_namespace_conventions; the policies
are strings such as ``keep_last`` and ``transient_local``. Older bags used the integer
values; ``decode`` reads both. ``replay_profile`` chooses the profile a player offers: like
rosbag2, the recorded one when every publisher offered the same.
"""

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
import yaml

__all__ = ['decode', 'encode', 'replay_profile']

_POLICIES = {'history': HistoryPolicy, 'reliability': ReliabilityPolicy,
             'durability': DurabilityPolicy, 'liveliness': LivelinessPolicy}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def _policy_name(value):
    return value.name.lower()


def _duration(d):
    ns = d.nanoseconds
    return {'sec': int(ns // 1_000_000_000), 'nsec': int(ns % 1_000_000_000)}


def encode(profiles):
    """Return the YAML text of a list of rclpy QoSProfiles."""
    items = []
    for p in profiles:
        item = {'history': _policy_name(p.history), 'depth': int(p.depth),
                'reliability': _policy_name(p.reliability),
                'durability': _policy_name(p.durability)}
        item.update({k: _duration(getattr(p, k)) for k in _DURATIONS})
        item['liveliness'] = _policy_name(p.liveliness)
        item['avoid_ros_namespace_conventions'] = bool(p.avoid_ros_namespace_conventions)
        items.append(item)
    return yaml.safe_dump(items, sort_keys=False)


def _policy(kind, value, where):
    enum = _POLICIES[kind]
    try:
        if isinstance(value, int) and not isinstance(value, bool):
            return enum(value)
        return enum[str(value).upper()]
    except (KeyError, ValueError):
        raise ValueError(f'{where}: {kind}: unknown value {value!r}') from None


def decode(text, where='offered_qos_profiles'):
    """Return the list of QoSProfiles in rosbag2's YAML text (ValueError if malformed)."""
    try:
        items = yaml.safe_load(text) if text else []
    except yaml.YAMLError as exc:
        raise ValueError(f'{where}: not valid YAML: {exc}') from None
    if not isinstance(items, list):
        raise ValueError(f'{where}: expected a list of QoS profiles')
    out = []
    for i, item in enumerate(items):
        at = f'{where}[{i}]'
        if not isinstance(item, dict):
            raise ValueError(f'{at}: expected a mapping')
        try:
            kwargs = {k: _policy(k, item[k], at) for k in _POLICIES}
            for k in _DURATIONS:
                d = item.get(k, {'sec': 0, 'nsec': 0})
                kwargs[k] = Duration(nanoseconds=int(d['sec']) * 1_000_000_000
                                     + int(d['nsec']))
            depth = int(item.get('depth', 0))
        except (KeyError, TypeError) as exc:
            raise ValueError(f'{at}: missing or malformed {exc}') from None
        history = kwargs.pop('history')
        out.append(QoSProfile(history=history, depth=max(depth, 1), **kwargs,
                              avoid_ros_namespace_conventions=bool(
                                  item.get('avoid_ros_namespace_conventions', False))))
    return out


def _compatible_part(p):
    return (p.reliability, p.durability, p.deadline.nanoseconds, p.liveliness,
            p.liveliness_lease_duration.nanoseconds)


def replay_profile(profiles, depth=10000):
    """
    Return the QoSProfile to publish recorded messages with.

    The recorded offer when every recorded publisher offered the same compatibility-relevant
    policies (a latched topic replays latched, keeping its latest message); other topics keep
    the last `depth` (deep: a reader may lag that far without a loss; DDS discovery does
    not carry the original history). Publishers that differed: reliable and volatile.
    """
    if not profiles or len({_compatible_part(p) for p in profiles}) != 1:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth)
    p = profiles[0]
    if p.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        history = {'history': HistoryPolicy.KEEP_LAST, 'depth': max(p.depth, 1)}
    else:
        history = {'history': HistoryPolicy.KEEP_LAST, 'depth': depth}
    return QoSProfile(**history, reliability=p.reliability, durability=p.durability,
                      liveliness=p.liveliness)
