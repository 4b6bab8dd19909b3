"""
The audit of a tuned controller's gains from the /parameter_events of a bag.

A param_tuner run's bag holds the target's /parameter_events (rcl_interfaces/msg/
ParameterEvent: every parameter the node declared, changed or deleted), the tuner's
requests (/pnac/param_requests, tagged ``param_set seq=S episode=k purpose=P``, the vector
in the task's gain order) and its read-backs (/pnac/param_readback, JSON with the target
node, the tuned parameters in gain order and every value read). From them the audit
replays the target's parameters event by event, starting from its declarations or the
first read-back, and computes after each event the gain vector the controller *held*: a
``gains.<joint>`` group that control_toolbox would skip (pnac_ros.config.jtc_gains.
group_error) leaves that joint's gains as they were. Every held vector must be inside the
region (``outside`` lists those that are not, with the event's time). An event that
changed a tuned parameter to values no pending request of the tuner asked for is listed as
``unattributed`` (another node set them, or a set the tuner did not send).

A set of the tuner with no event of the target in the bag is not proven
(``events_missing``, the audit fails), except before the first event of the target the
bag holds (``before_first_event``): a recorder's reader can match the target's writer
seconds after its own side says so, and the events sent meanwhile are lost. Those sets
are confirmed only by the tuner's read-backs, which the audit checks against the region
too; the tuner sets the initial gains once more before the first vector of its own, so
that the race usually costs that set only.
"""

import json

import numpy as np
from pnac_ros.config.jtc_gains import DEFAULTS, group_error
from pnac_ros.wire.messages import parameter_value

__all__ = ['audit_parameter_events', 'PARAM_TOPICS']

PARAM_TOPICS = ('/parameter_events', '/pnac/param_requests', '/pnac/param_readback')


class _Replay:
    """The target's declared parameters and the groups in force, event by event."""

    def __init__(self, names):
        self.names = names
        self.declared, self.held = {}, {}

    def apply(self, values):
        """Take changed values; return the joints whose new group was skipped."""
        self.declared.update(values)
        skipped = []
        prefixes = {n.rsplit('.', 1)[0] for n in values if n.startswith('gains.')
                    and n.count('.') == 2}
        for prefix in sorted(prefixes):
            group = {f: self.declared[f'{prefix}.{f}'] for f in DEFAULTS
                     if f'{prefix}.{f}' in self.declared}
            if group_error(group):
                skipped.append(prefix)
            else:
                self.held[prefix] = group
        return skipped

    def vector(self):
        """Return the gains held now, or None while a tuned parameter is unknown."""
        out = []
        for name in self.names:
            prefix, _, field = name.rpartition('.')
            if prefix in self.held and field in self.held[prefix]:
                out.append(self.held[prefix][field])
            elif name in self.declared and not (name.startswith('gains.')
                                                and name.count('.') == 2):
                out.append(self.declared[name])
            else:
                return None
        return np.array(out, dtype=float)


def _decoded(contents):
    from pnac_ros.bags.reader import decode
    out = []
    for m in contents.messages:
        if m.topic in PARAM_TOPICS:
            out.append((m.log_time, m.topic, decode(m)))
    out.sort(key=lambda x: x[0])
    return out


def audit_parameter_events(contents, region):
    """Return the parameter section of the audit (JSON-ready; 'ok' is its verdict)."""
    messages = _decoded(contents)
    readbacks = [json.loads(msg.data) for _, topic, msg in messages
                 if topic == '/pnac/param_readback']
    if not readbacks:
        return None                                 # not a tuner's run
    node, names = readbacks[0]['node'], readbacks[0]['parameters']
    replay = _Replay(names)
    pending, checked, outside, unattributed, skipped, missing = [], 0, [], [], [], []
    started = heard = False
    early = []

    def check(when, why):
        nonlocal checked
        theta = replay.vector()
        if theta is None:
            return
        checked += 1
        if not (np.all(np.isfinite(theta)) and region.contains(theta)):
            outside.append({'log_time_ns': when, 'gains': theta.tolist(), 'why': why,
                            'violated_rows': [region.row_labels[i] for i in
                                              region.violated_rows(theta)]
                            if np.all(np.isfinite(theta)) else []})

    for when, topic, msg in messages:
        if topic == '/pnac/param_requests':
            label = msg.layout.dim[0].label if msg.layout.dim else ''
            pending.append((label, dict(zip(names, (float(v) for v in msg.data)))))
        elif topic == '/pnac/param_readback':
            values = json.loads(msg.data)['values']
            if not started:
                replay.apply({k: v for k, v in values.items() if k not in replay.declared})
                started = True
                check(when, 'the first read-back')
            elif not heard:     # no event to replay yet: what the tuner read back
                read = np.array([values[n] for n in names], dtype=float)
                if not (np.all(np.isfinite(read)) and region.contains(read)):
                    outside.append({'log_time_ns': when, 'gains': read.tolist(),
                                    'why': 'a read-back before the first event',
                                    'violated_rows': []})
        elif topic == '/parameter_events' and msg.node == node:
            values = {p.name: parameter_value(p.value) for p in
                      list(msg.new_parameters) + list(msg.changed_parameters)}
            for prefix in replay.apply(values):
                skipped.append({'log_time_ns': when, 'group': prefix,
                                'why': group_error({f: replay.declared.get(f'{prefix}.{f}',
                                                                           DEFAULTS[f])
                                                    for f in DEFAULTS})})
            tuned = {k: v for k, v in values.items() if k in names}
            if tuned and msg.changed_parameters:
                match = next((i for i, (_, r) in enumerate(pending)
                              if all(r.get(k) == v for k, v in tuned.items())), None)
                if match is None:
                    unattributed.append({'log_time_ns': when, 'values': tuned})
                else:
                    if heard:
                        missing += [label for label, _ in pending[:match] if _counts(label)]
                    else:       # before the recorder heard the target's first event
                        early += [label for label, _ in pending[:match]]
                    heard = True
                    del pending[:match + 1]
            check(when, f'parameter event of {node}')
    # a request the target never reported changing to: the set produced no event in the
    # bag (the initial gains set again, purpose 3, may change nothing)
    missing += [label for label, _ in pending if _counts(label)]
    ok = checked > 0 and not outside and not missing
    problem = '' if checked else 'no gain vector of the target could be reconstructed'
    if missing:
        problem = (f'{len(missing)} sets of the tuner have no parameter event of {node} in '
                   f'the bag (first: {missing[0]}): the gains held then are not proven')
    return {'target': node, 'parameters': names, 'held_vectors_checked': checked,
            'outside': outside, 'unattributed': unattributed, 'skipped_groups': skipped,
            'events_missing': missing, 'before_first_event': early, 'ok': ok,
            'problem': problem}


def _counts(label):
    """Return True unless a request's tag says it set the initial gains again."""
    return 'purpose=3' not in label.split()
