"""
A joint task's rewards from a topic (``task.reward.topic`` of its task file).

The user's node publishes one std_msgs/Float64 for every /joint_states message of the
simulator, in order: the reward of the control step that led to that state (for the first
state of an episode, any value: it is discarded). The simulator numbers its /joint_states
messages and pairs the k-th reward with the k-th state, so the pairing needs no stamp and
holds however late a reward comes. In lock-step a state's /pnac/step goes out once its
reward is in (within step_timeout); in real time each tick takes the latest reward in (it
lags the state by the reward node's latency). The task's declared termination penalty is
added by the simulator as for a declared cost.
"""

import math

from pnac_ros.wire import qos
from std_msgs.msg import Float64

__all__ = ['RewardInput']


class RewardInput:
    """Pair the rewards on `topic` with the /joint_states messages the simulator sent."""

    def __init__(self, node, topic):
        self.topic, self.sent, self.received, self.latest = topic, 0, 0, 0.0
        self.values, self.discard, self.waiting, self.non_finite = {}, set(), None, 0
        self.sub = node.create_subscription(Float64, topic, self._on_reward, qos.COMMAND)

    def state_sent(self, first):
        """Count one /joint_states message (`first`: an episode's first state); its index."""
        index, self.sent = self.sent, self.sent + 1
        if first:
            self.discard.add(index)
        return index

    def when_in(self, index, callback):
        """Call callback(reward) for state `index` now if its reward is in, else on arrival."""
        if index in self.values:
            callback(self.values.pop(index))
        else:
            self.waiting = (index, callback)

    def _on_reward(self, msg):
        index, self.received = self.received, self.received + 1
        if index in self.discard:
            self.discard.discard(index)
            return
        value = float(msg.data)
        self.non_finite += not math.isfinite(value)     # the learner's door rejects these
        self.latest = value
        if self.waiting is not None and self.waiting[0] == index:
            callback, self.waiting = self.waiting[1], None
            callback(value)
        else:
            self.values[index] = value
