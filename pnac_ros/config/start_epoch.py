"""
The learner's start count beside its checkpoint: the epoch of its gains' sequence numbers.

``PATH.epoch`` (JSON ``{"epoch": N}``) next to the checkpoint PATH counts the learner's
starts. ``next_epoch`` reads it, writes N + 1 atomically (fsynced: a crash right after
cannot hand the same epoch out twice) and returns N + 1, before the learner publishes
anything, so the sequence numbers of a resumed learner (gains_auth.epoch_seq) are newer
than any it sent before, whatever the wall clock says.
"""

import json
import os
from pathlib import Path

from pnac_ros.config.atomic_file import write_atomic
from pnac_ros.config.regions import ConfigError

__all__ = ['epoch_file', 'next_epoch']

_MAX_EPOCH = 2**31 - 1


def epoch_file(checkpoint: str | os.PathLike[str]) -> Path:
    """Return the epoch file of the checkpoint at `checkpoint` (PATH.epoch)."""
    return Path(f'{checkpoint}.epoch')


def next_epoch(checkpoint: str | os.PathLike[str]) -> int:
    """Count one more start of the learner with checkpoint `checkpoint`; return its epoch."""
    path = epoch_file(checkpoint)
    last: object = 0
    if path.exists():
        try:
            data = json.loads(path.read_text(encoding='utf-8'))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ConfigError(f'{path}: cannot read the start count: {exc}') from None
        last = data.get('epoch') if isinstance(data, dict) else None
    if not isinstance(last, int) or isinstance(last, bool) or not 0 <= last < _MAX_EPOCH:
        raise ConfigError(f'{path}: epoch: expected an integer 0..{_MAX_EPOCH - 1}, got '
                          f'{last!r}')
    epoch = last + 1
    try:
        write_atomic(path, lambda f: f.write(json.dumps({'epoch': epoch}).encode()))
    except OSError as exc:
        raise ConfigError(f'{path}: cannot write the start count: {exc}') from None
    return epoch
