"""
A run's binding: the text every authentication code of the run holds (gains_auth.GainsKey).

``run=ID task=T region=R``: the run id (the ``run_id`` parameter; bringup draws a fresh
one per run), a digest of the task (its name and, for a task file, the file's text) and a
digest of the safe region (the gains' names, A and b). With a key reused across runs, a
message captured in one run does not verify in another, nor under another task or region.
No ROS, no simulator: the nodes, bringup and the bag tools compute it alike.
"""

from collections.abc import Mapping
import hashlib
import json
from pathlib import Path
import re
from typing import Any

import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.task_spec import TaskSpec
from pnac_ros.core import SafeRegion

__all__ = ['binding_from_metadata', 'binding_of', 'check_run_id', 'region_digest',
           'run_binding', 'task_digest']

_RUN_ID = re.compile(r'[A-Za-z0-9._-]{1,64}')
_DIGEST_CHARS = 16


def check_run_id(run_id: str, where: str = 'run_id') -> str:
    """Return `run_id` if it is '' or 1-64 of [A-Za-z0-9._-], else a ConfigError naming `where`."""
    if run_id and not _RUN_ID.fullmatch(run_id):
        raise ConfigError(f'{where}: {run_id!r}: expected 1-64 characters of A-Z a-z 0-9 . _ -')
    return run_id


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:_DIGEST_CHARS]


def region_digest(region: SafeRegion) -> str:
    """Return the digest of a region: its gains' names, A and b (float64, row-major)."""
    names = '\n'.join(region.gain_names).encode()
    A = np.ascontiguousarray(region.A, dtype='<f8').tobytes()
    b = np.ascontiguousarray(region.b, dtype='<f8').tobytes()
    return _digest(names + b'\0' + A + b'\0' + b)


def task_digest(task: str, task_text: str = '') -> str:
    """Return the digest of a task: its name and the text of its task file ('' if built in)."""
    return _digest(task.encode() + b'\n' + task_text.encode())


def run_binding(run_id: str, task: str, region: str) -> str:
    """Return the binding text of a run id and the task's and region's digests."""
    return f'run={check_run_id(run_id)} task={task} region={region}'


def binding_of(p: Mapping[str, Any], spec: TaskSpec, region: SafeRegion) -> str:
    """Return the binding of a run's parameters `p`, its task spec and its safe region."""
    text = ''
    if spec.source:
        try:
            text = Path(spec.source).read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f'{spec.source}: cannot read the task file: {exc}') from None
    return run_binding(check_run_id(p.get('run_id', ''), 'run_id'),
                       task_digest(p['task'], text), region_digest(region))


def binding_from_metadata(metadata: Mapping[str, Mapping[str, str]],
                          region: SafeRegion) -> str | None:
    """
    Return the binding of a bag's run from its metadata, or None for a bag without run ids.

    `metadata`: the bag's metadata records by name; ``pnac_run`` holds the run's parameters
    (JSON, with ``run_id`` and ``task``) and the task file's text (``task_file_yaml``).
    `region`: the bag's safe region.
    """
    run = metadata.get('pnac_run') or {}
    try:
        params = json.loads(run.get('parameters', '{}'))
    except ValueError:
        return None
    if not isinstance(params, dict) or 'run_id' not in params:
        return None             # recorded before run ids: its codes are unbound
    return run_binding(str(params['run_id']),
                       task_digest(str(params.get('task', '')), run.get('task_file_yaml', '')),
                       region_digest(region))
