"""
The monitor node of `pnac bringup`: watches the graph and builds the run's record.

It subscribes to /pnac/step (returns, falls, steps), /pnac/gains and /pnac/applied_gains
(every message, in arrival order, and by episode tag), /pnac/safe_region and /diagnostics
(the controller's gate and rejection count; any ERROR status is passed to ``on_error``).
``record()`` returns a trial record shaped like pnac_ros.experiment.trial.run_trial's.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from pnac_ros.nodes.diagnostics import level_name, status_values
from pnac_ros.nodes.loop_guard import LoopGuard
from pnac_ros.nodes.runner import GraphNode
from pnac_ros.wire import messages, qos
from pnac_ros.wire.episodes import EpisodeReturn
from pnac_ros.wire.gains_auth import next_seq, split_mac
from pnac_ros.wire.loop_auth import sign_array
from pnac_ros.wire.tags import MAX_LABEL
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['FOREIGN_KEPT', 'MonitorNode']

FOREIGN_KEPT, MAX_VALUES_KEPT = 100, 64
MAX_STATUSES, MAX_ERRORS = 64, 100     # /diagnostics names kept, new ERRORs reported


class MonitorNode(GraphNode):
    """Record returns, falls, published and applied gains; report progress."""

    def __init__(self, region, episodes, on_episode=None, on_error=None, name='bringup',
                 key=None, **kwargs):
        super().__init__(name, **kwargs)
        self.region, self.episodes, self.key = region, episodes, key
        self.guard = LoopGuard(self, key)       # states and applied gains: the loop's own
        self.on_episode, self.on_error = on_episode, on_error
        self.decoder = messages.StepDecoder()
        self.returns, self.fell, self.lengths, self.steps = [], [], [], 0
        self.ep_return, self.start, self.end = EpisodeReturn(), None, None
        self.last_key, self.other_messages = None, 0
        self.gains, self.applied = [], []   # (tag fields, values, tag) in arrival order
        # Gains messages without a valid code (with a key): counted, the first FOREIGN_KEPT
        # kept for summary.json (a stranger's flood must not grow this process).
        self.foreign, self.foreign_count = [], 0
        self.last_seq = 0                   # of the learner's latest gains
        self.gains_by_episode, self.applied_by_episode = {}, {}
        self.published_region, self._errors, self.bad_regions = None, set(), 0
        # the latest values of every /diagnostics status, by name (the first MAX_STATUSES)
        self.statuses, self.statuses_ignored = {}, 0
        self.step_sub = None        # created once the initial gains are in (see _ready)
        self.create_subscription(Float64MultiArray, 'pnac/gains', self._on_gains,
                                 qos.LATCHED_LOG)
        self.create_subscription(Float64MultiArray, 'pnac/applied_gains', self._on_applied,
                                 qos.LATCHED_LOG)
        self.create_subscription(Float64MultiArray, 'pnac/safe_region', self._on_region,
                                 qos.LATCHED)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 qos.DIAGNOSTICS)
        self.hold_pub = self.create_publisher(Float64MultiArray, 'pnac/hold', qos.LATCHED)
        self.hold_seq = 0

    def _ready(self):
        """
        Subscribe to /pnac/step once the initial gains and applied gains are in.

        The simulator starts only when this node (listed in its wait_for_nodes) subscribes
        to /pnac/step, so the monitor is matched with the learner and the controller before
        the first episode and misses none of their latched messages.
        """
        if self.step_sub is None and self.complete(0):
            self.step_sub = self.create_subscription(JointState, 'pnac/step', self._on_step,
                                                     qos.STEP)

    def _on_step(self, msg):
        self.other_messages += 1
        rec = self.decoder.decode(msg)
        if not self.guard.state(msg.header.frame_id, msg.position, rec.episode, rec.step):
            return                      # foreign (counted by the guard)
        if (rec.episode, rec.step) == self.last_key:
            return                      # a state published again for a new controller
        self.last_key = (rec.episode, rec.step)
        if self.start is None:
            self.start = time.monotonic()
        self.steps += bool(rec.has_action)
        ret = self.ep_return.add(rec)
        if ret is not None:
            self.end = time.monotonic()
            self.returns.append(ret)
            self.fell.append(bool(rec.fell))
            self.lengths.append(rec.step)
            if self.on_episode is not None:
                self.on_episode(rec.episode, ret, rec.fell, rec.step)

    def _on_gains(self, msg):
        if self.key is not None:
            fields = messages.parse_tag(msg)[1]
            authentic = self.key.verify(messages.label_of(msg),
                                        list(msg.data))
            if not authentic or fields.get('seq', 0) <= self.last_seq:
                # Not the learner's (no or a wrong code, or a replay): counted apart.
                self.foreign_count += 1
                if len(self.foreign) < FOREIGN_KEPT:
                    self.foreign.append((fields, list(msg.data[:MAX_VALUES_KEPT]),
                                         _label(msg)[:MAX_LABEL]))
                return
            self.last_seq = fields['seq']
        self._record(msg, self.gains, self.gains_by_episode)

    def _on_applied(self, msg):
        if self.guard.tagged('/pnac/applied_gains', messages.label_of(msg), msg.data,
                             'applied'):
            self._record(msg, self.applied, self.applied_by_episode)

    def _record(self, msg, log, by_episode):
        """Keep a tagged gains message in `log` and, by its episode, in `by_episode`."""
        fields, values = messages.parse_tag(msg)[1], list(msg.data)
        log.append((fields, values, _label(msg)))
        if 'episode' in fields:
            by_episode[fields['episode']] = values
            self._ready()

    def _on_region(self, msg):
        self.other_messages += 1
        try:
            self.published_region = messages.region_from_message(msg)
        except ValueError:
            self.bad_regions += 1       # not the controller's (an unsigned topic)

    def _on_diagnostics(self, msg):
        """Keep the latest values per status name and report new ERRORs, both bounded."""
        self.other_messages += 1
        for status in msg.status:
            if status.name in self.statuses or len(self.statuses) < MAX_STATUSES:
                self.statuses[status.name] = status_values(status)
            else:
                self.statuses_ignored += 1      # a stranger's names must not grow this
            if level_name(status.level) == 'ERROR' and self.on_error is not None:
                key = (status.name, status.message)
                if key not in self._errors and len(self._errors) < MAX_ERRORS:
                    self._errors.add(key)
                    self.on_error(status.name, status.message if len(self._errors) <
                                  MAX_ERRORS else f'{status.message} (and no further new '
                                  f'ERROR shown: {MAX_ERRORS} distinct so far)')

    def hold(self, on):
        """Hold the run at the next episode boundary (True) or release it (False)."""
        self.hold_seq = next_seq(self.hold_seq)
        self.hold_pub.publish(sign_array(self.key, messages.array_message(
            [1.0 if on else 0.0], messages.tag('hold', seq=self.hold_seq))))

    @property
    def handled(self):
        """Return the number of messages this node has taken in, on every topic."""
        return (len(self.gains) + len(self.applied) + self.foreign_count + self.guard.total
                + self.other_messages)

    @property
    def controller_status(self):
        """Return the controller's latest /diagnostics values ({} before the first)."""
        return self.statuses.get('pnac_ros/controller', {})

    def complete(self, episodes=None):
        """Return True once the gains after `episodes` episodes were published and applied."""
        k = self.episodes if episodes is None else episodes
        return k in self.gains_by_episode and k in self.applied_by_episode

    def _inside(self, values):
        theta = np.array(values, dtype=float)
        return bool(theta.shape == (self.region.n,) and self.region.contains(theta))

    def record(self, algorithm, trial, seed):
        """Return the run as a run_trial-shaped record plus the graph's own fields."""
        n = len(self.returns)
        gains = [self.gains_by_episode.get(k) for k in range(n)]
        applied = [self.applied_by_episode.get(k) for k in range(n)]
        final = self.gains_by_episode.get(n)
        seconds = (self.end - self.start) if self.start and self.end else float('nan')
        rec = {'algorithm': algorithm, 'trial': trial, 'seed': seed,
               'returns': [float(r) for r in self.returns], 'fell': list(self.fell),
               'outside': [not self._inside(a if a is not None else g)
                           if (a, g) != (None, None) else True     # unknown counts as unsafe
                           for a, g in zip(applied, gains)],
               'gains': gains, 'final_gains': final,
               'final_gains_safe': final is not None and self._inside(final),
               'steps': self.steps, 'seconds': seconds,
               'steps_per_second': self.steps / seconds if seconds > 0 else float('nan'),
               'gain_names': list(self.region.gain_names), 'episode_steps': self.lengths,
               'applied_gains': applied,
               'final_applied_gains': self.applied_by_episode.get(n)}
        rec['final_margin'] = (float(np.min(self.region.margins(np.array(final))))
                               if final is not None else float('nan'))
        return rec

    def all_messages(self):
        """Return every gains and applied-gains message, with its tag and region check."""
        def rows(items):
            return [{'tag': f, 'label': label, 'values': v, 'inside': self._inside(v)}
                    for f, v, label in items]
        return {'published_gains': rows(self.gains), 'applied_gains': rows(self.applied),
                'foreign_gains': rows(self.foreign)}


def _label(msg):
    """Return a gains message's tag without its authentication code."""
    return split_mac(messages.label_of(msg))[0]
