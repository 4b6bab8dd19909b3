"""
The controller's record of the gains it applies (``state_file``), kept across restarts.

The record is one JSON file, ``{"binding", "label", "gains"}``: the run's binding
(pnac_ros.config.run_binding), the signed tag of the last gains message applied and its
gains. A background thread writes the latest one atomically (config.atomic_file), so the
control path never waits for a disk. At start a record of this run is restored: its gains
are applied again and the gate's last sequence number and code are set from its tag, so a
restarted controller refuses every gains message older than the last it applied (a replay
captured before the restart) and takes the same message again (the learner's latched
gains) without counting it foreign. A record of another binding (another run, task or
region) is left alone and not used; a record that cannot be read, whose code does not
verify under the run's key or whose gains the gate would refuse is a ConfigError naming
the file: it is never silently replaced.
"""

import json
import os
import threading

import numpy as np
from pnac_ros.config.atomic_file import write_atomic
from pnac_ros.config.regions import ConfigError
from pnac_ros.nodes.gate import Verdict
from pnac_ros.wire import messages
from pnac_ros.wire.gains_auth import split_mac

__all__ = ['AppliedRecord', 'open_record']


class AppliedRecord:
    """The last gains applied, restored at start and written off the control path."""

    def __init__(self, path, key, region, gate, log):
        self.path, self.log = os.fspath(path), log
        self.binding = key.binding if key is not None else ''
        self.restored = self._load(key, region, gate)     # (label, gains) or None
        self.writes = self.failures = 0
        self._latest, self._stop = None, False
        self._cv = threading.Condition()
        self._thread = threading.Thread(target=self._run, name='state_file', daemon=True)
        self._thread.start()

    def _bad(self, why):
        return ConfigError(f'controller: state_file {self.path}: {why} (move it away to start '
                           'without it)')

    def _load(self, key, region, gate):
        if not os.path.exists(self.path):
            return None
        try:
            with open(self.path, encoding='utf-8') as f:
                data = json.load(f)
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise self._bad(f'cannot be read: {exc}') from None
        if not (isinstance(data, dict) and isinstance(data.get('binding'), str)
                and isinstance(data.get('label'), str) and isinstance(data.get('gains'), list)):
            raise self._bad('expected {"binding": str, "label": str, "gains": [numbers]}')
        if data['binding'] != self.binding:
            self.log.info(f'state_file {self.path} is of binding {data["binding"]!r}, not '
                          f"this run's {self.binding!r}: not used (replaced once gains apply)")
            return None
        try:
            gains = np.array(data['gains'], dtype=float)
        except (TypeError, ValueError):
            raise self._bad('gains: not numbers') from None
        if key is not None and not key.verify(data['label'], gains, 'gains'):
            raise self._bad("its gains' code does not verify under the run's key")
        if gains.shape != (region.n,) or not np.all(np.isfinite(gains)) \
                or (gate and not region.contains(gains)):
            raise self._bad(f'gains {gains.tolist()} are not {region.n} finite gains inside '
                            'the safe region')
        return data['label'], gains

    def update(self, label, gains):
        """Record gains `gains` applied from the message tagged `label` (returns at once)."""
        with self._cv:
            self._latest = {'binding': self.binding, 'label': label,
                            'gains': [float(g) for g in gains]}
            self._cv.notify()

    def _run(self):
        while True:
            with self._cv:
                while self._latest is None and not self._stop:
                    self._cv.wait()
                latest, self._latest = self._latest, None
                if latest is None:
                    return
            text = json.dumps(latest).encode()
            try:
                write_atomic(self.path, lambda f, text=text: f.write(text))
                self.writes += 1
            except OSError as exc:
                self.failures += 1
                self.log.error(f'state_file {self.path}: cannot write the applied gains: '
                               f'{exc} (a restart would not know them)')

    def close(self, seconds=5.0):
        """Write the pending record (bounded by `seconds`); return whether it is written."""
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(seconds)
        return not self._thread.is_alive()


def open_record(controller, key):
    """
    Return the AppliedRecord of a controller's ``state_file`` (None when it is empty).

    A record of this run is restored into the controller: its gains, their noise flag and
    the gate's last sequence number and code.
    """
    path = controller.p['state_file']
    if not path:
        return None
    record = AppliedRecord(path, key, controller.region, controller.p['gate'],
                           controller.get_logger())
    if record.restored is not None:
        label, theta = record.restored
        fields = messages.parse_label(label)[1]
        controller.theta, controller.mean_action = theta, fields.get('noise', 1) == 0
        controller.gate.applied(Verdict('', False, fields.get('seq', 0)), label)
        controller.get_logger().info(f'state_file {path}: restored the gains applied before '
                                     f'the restart, {theta.tolist()} '
                                     f'({split_mac(label)[0]!r})')
    return record
