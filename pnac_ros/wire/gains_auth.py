"""
Authenticated messages: an HMAC-SHA256 code over a tag and its values, under the run's key.

A /pnac/gains message from the learner carries the tag ``gains episode=k seq=S mac=HEX``.
The code covers the tag before `` mac=`` (so the kind, the episode and the sequence number)
and the gains as little-endian float64 bytes, keyed with the run's shared key (a key file
read by the learner, the controller, bringup's monitor and `pnac audit --key`). The
controller applies only gains whose code verifies and whose ``seq`` is newer than the last
applied (no replay). The same key signs the rest of the loop when authentication is on
(pnac_ros.wire.loop_auth): the simulator's states, the controller's commands and applied
gains; every reader checks the kind of what it verifies. The key is never logged,
published or written to a bag.

A key ``bound`` to a run (``GainsKey.bound(binding)``, the binding text of
pnac_ros.config.run_binding: the run id and the task's and region's digests) puts that
text in every code, so a message of another run, task or region does not verify under
the same key file. An unbound key signs as version 1 did (older bags verify).

ROS-free: used by the nodes, by bringup and by the bag audit.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Sequence
import hashlib
import hmac
import os
from pathlib import Path
import secrets
import stat
import sys
import time
from typing import Any, TYPE_CHECKING, TypeVar

import numpy as np
from pnac_ros.wire.tags import code_well_formed, seq_of, usable

if TYPE_CHECKING:       # for the checker only: this module imports no core module
    from pnac_ros.core.array_types import ArrayLike

__all__ = ['GainsKey', 'GainsKeyError', 'KEY_BYTES', 'MAC_FIELD', 'create_key_file',
           'EPOCH_BITS', 'epoch_seq', 'learners_messages', 'load_key', 'next_seq', 'split_mac',
           'unsigned']

KEY_BYTES = 32
_LITTLE, _F8 = sys.byteorder == 'little', np.dtype('<f8')
MIN_KEY_BYTES = 16
MAC_FIELD = ' mac='
_DOMAIN = b'pnac_ros gains v1\n'
_BOUND_DOMAIN = b'pnac_ros gains v2\n'     # then the binding text and a newline
# An item of learners_messages: (label, values, ...), e.g. (tag, gains, the message).
_Item = TypeVar('_Item', bound=Sequence[Any])


class GainsKeyError(ValueError):
    """A key file that cannot be used (the message names the file)."""


def create_key_file(path: str | os.PathLike[str]) -> Path:
    """Write a new random key to `path` (mode 0600, never overwriting); return the path."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w') as f:
        f.write(secrets.token_hex(KEY_BYTES) + '\n')
    return path


def load_key(path: str | os.PathLike[str]) -> bytes:
    """
    Return the key bytes of the hex key file `path` (ValueError naming the file).

    A key file that group or others may read is refused: the key is the run's only proof
    of who sent the gains (the error says the ``chmod`` to run).
    """
    path = Path(path)
    try:
        if readable_by_others(path):
            mode = stat.S_IMODE(path.stat().st_mode)
            raise GainsKeyError(f'{path}: the gains key file is readable by group or others '
                                f'(mode {mode:04o}); make it private: chmod 600 {path}')
        text = path.read_text().strip()
    except OSError as exc:
        raise GainsKeyError(f'{path}: cannot read the gains key: {exc.strerror}') from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise GainsKeyError(f'{path}: the gains key must be hexadecimal text') from None
    if len(key) < MIN_KEY_BYTES:
        raise GainsKeyError(f'{path}: the gains key has {len(key)} bytes, at least '
                            f'{MIN_KEY_BYTES} are required')
    return key


def readable_by_others(path: str | os.PathLike[str]) -> bool:
    """Return True if the key file at `path` can be read by group or others."""
    return bool(Path(path).stat().st_mode & (stat.S_IRGRP | stat.S_IROTH))


def split_mac(label: str) -> tuple[str, str]:
    """Return (the signed part of a tag, the hex code or '')."""
    head, sep, code = label.partition(MAC_FIELD)
    return (head, code.strip()) if sep else (label, '')


def unsigned(label: str) -> str:
    """Return a tag without its sequence number and code ('gains episode=3 seq=9 mac=..')."""
    head = split_mac(label)[0]
    return ' '.join(w for w in head.split() if not w.startswith('seq='))


def learners_messages(labelled: Iterable[_Item], key: GainsKey | None = None) -> list[_Item]:
    """
    Return the items of `labelled` ((label, values, ...) in arrival order) the learner sent.

    With `key` those whose code verifies, and of those only the first of each sequence
    number, in rising order (a replay is not the learner's). Items without a sequence
    number (older bags) are all kept.
    """
    out: list[_Item] = []
    last = 0
    for item in labelled:
        label = item[0]
        if key is not None and not key.verify(label, item[1]):
            continue
        seq = seq_of(label)
        if seq:
            if seq <= last:
                continue
            last = seq
        out.append(item)
    return out


def _float64_bytes(values: ArrayLike) -> bytes | memoryview:
    """Return `values` as little-endian float64 bytes (no copy for array('d') or float64)."""
    if isinstance(values, array) and values.typecode == 'd' and _LITTLE:
        return memoryview(values).cast('B')
    if isinstance(values, np.ndarray) and values.dtype == _F8 and values.flags.c_contiguous:
        return values.data.cast('B')
    return np.ascontiguousarray(values, dtype='<f8').tobytes()


def next_seq(last: int) -> int:
    """Return a sequence number newer than `last`: wall-clock nanoseconds, strictly rising."""
    return max(time.time_ns(), int(last) + 1)


EPOCH_BITS = 32


def epoch_seq(epoch: int, counter: int) -> int:
    """
    Return the sequence number of message `counter` of start `epoch`: epoch * 2**32 + counter.

    A learner with a checkpoint counts its starts (the epoch, persisted before its first
    message): every message of a later start is newer than any of an earlier one, whatever
    the wall clock does (stepped back, or another host's).
    """
    if not 0 <= counter < 1 << EPOCH_BITS:
        raise ValueError(f'message counter {counter} outside 0..2**{EPOCH_BITS} - 1')
    return (int(epoch) << EPOCH_BITS) + int(counter)


class GainsKey:
    """Sign and verify gains messages with one shared key."""

    def __init__(self, key: bytes, source: object = '', binding: str = '') -> None:
        self._key, self.source, self.binding = bytes(key), str(source), str(binding)
        domain = (_BOUND_DOMAIN + self.binding.encode() + b'\n') if self.binding else _DOMAIN
        self._base = hmac.new(self._key, domain, hashlib.sha256)   # copied per message

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> GainsKey:
        """Return the GainsKey of the key file at `path`."""
        return cls(load_key(path), path)

    def bound(self, binding: str) -> GainsKey:
        """Return this key bound to `binding` (its codes hold it; '' for unbound)."""
        return GainsKey(self._key, self.source, binding)

    def __repr__(self) -> str:              # never shows the key
        return f'GainsKey({self.source!r}, binding={self.binding!r})'

    def code(self, head: str, values: ArrayLike) -> str:
        """Return the hex HMAC-SHA256 of the signed tag `head` and the gains `values`."""
        h = self._base.copy()
        h.update(head.encode() + b'\n')
        h.update(_float64_bytes(values))
        return h.hexdigest()

    def sign(self, head: str, values: ArrayLike) -> str:
        """Return the full tag: `head` (which holds ``seq=``) and its code."""
        return f'{head}{MAC_FIELD}{self.code(head, values)}'

    def verify(self, label: str, values: ArrayLike, kind: str | None = None) -> bool:
        """
        Return True if the tag `label` carries a valid code for `values`; never raises.

        The tag's size and characters and the code's form (pnac_ros.wire.tags) are checked
        first, so a malformed or oversized tag costs no HMAC (a head that verifies was
        written by the key holder, in the grammar), and gains that are not numbers verify
        as False. With
        `kind`, the tag must also be of that kind (one key signs every message of a run:
        a signed ``gains`` message replayed on /pnac/command is not a command).
        """
        if not usable(label):
            return False
        head, code = split_mac(label)
        if not code_well_formed(code) or (kind is not None and head.split(' ', 1)[0] != kind):
            return False
        try:
            expected = self.code(head, values)
        except (TypeError, ValueError):
            return False
        return hmac.compare_digest(code, expected)
