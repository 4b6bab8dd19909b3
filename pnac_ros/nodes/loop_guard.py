"""
What a node takes from the control loop when authentication is on: verified and in order.

One ``LoopGuard`` per node holds the run's key (None: authentication off, everything is
taken) and counts, per topic, the foreign messages it refused (pnac_ros.wire.loop_auth:
no or a wrong code, another kind, a state older than the newest taken); each refusal is
logged at ERROR, at most once a second per topic. The topics are the node's own
subscriptions, so the counts stay bounded whatever a stranger sends.
"""

from collections import Counter

from pnac_ros.wire.loop_auth import StateOrder, step_authentic
from pnac_ros.wire.messages import label_of
from pnac_ros.wire.tags import parse_label

__all__ = ['LoopGuard', 'MAX_VALUES']

MAX_VALUES = 4096       # more than any command or gains vector of a task


class LoopGuard:
    """Verify states and tagged messages of the loop for one node (module docstring)."""

    def __init__(self, node, key):
        self.node, self.key = node, key
        self.foreign = Counter()
        self.order = StateOrder()
        self.hold_seq = 0

    @property
    def total(self):
        """Return the number of foreign loop messages refused so far."""
        return sum(self.foreign.values())

    def values(self):
        """Return the diagnostics values: 'foreign on TOPIC' per topic with a refusal."""
        return {f'foreign on {topic}': n for topic, n in sorted(self.foreign.items())}

    def state(self, frame_id, values, episode, step):
        """Return True if a /pnac/step message (its frame_id and position) may be taken."""
        if self.key is None:
            return True
        if not step_authentic(self.key, frame_id, values):
            return self._refuse('/pnac/step', 'not authenticated')
        if not self.order.take(episode, step):
            return self._refuse('/pnac/step', f'episode {episode} step {step} is older than '
                                              f'episode {self.order.last[0]} step '
                                              f'{self.order.last[1]} (a replay)')
        return True

    def tagged(self, topic, label, values, kind):
        """Return True if a tagged array on `topic` is an authenticated `kind` message."""
        if self.key is None:
            return True
        if len(values) > MAX_VALUES:        # no code computed over a stranger's megabytes
            return self._refuse(topic, f'{len(values)} values')
        if self.key.verify(label, values, kind):
            return True
        return self._refuse(topic, f'not an authenticated {kind!r} message')

    def hold(self, msg):
        """
        Return True/False for a /pnac/hold message (held or released), None if refused.

        The tag is ``hold seq=S``; with a key its code must verify and S be newer than the
        last hold taken (a replayed hold cannot freeze the run).
        """
        label = label_of(msg)
        if len(msg.data) != 1:
            self._refuse('/pnac/hold', f'{len(msg.data)} values, not 1')
            return None
        if not self.tagged('/pnac/hold', label, msg.data, 'hold'):
            return None
        seq = parse_label(label)[1].get('seq', 0)
        if self.key is not None:
            if seq <= self.hold_seq:
                self._refuse('/pnac/hold', f'seq {seq} is not newer than {self.hold_seq}')
                return None
            self.hold_seq = seq
        return bool(msg.data[0])

    def _refuse(self, topic, why):
        self.foreign[topic] += 1
        self.node.log_throttled('error', f'foreign message on {topic} ignored: {why} '
                                         f'({self.foreign[topic]} so far)', 1.0,
                                key=f'foreign {topic}')
        return False
