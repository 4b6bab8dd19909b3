"""
Learner checkpoints: the whole NACAgent state, saved atomically, checked on load.

A checkpoint is one ``.npz`` file: ``NACAgent.state_dict()`` (theta, critic weights
and trace, Fisher estimate, schedule positions, episode and step counts, history) plus
``meta.*`` entries naming the run it belongs to (task, algorithm, seed, trial, the safe
region's A and b, the agent configuration) and ``next_episode`` (the simulator's index of
the episode the saved gains are for), and with ``deployment`` the learner's deployed gains
(``deployment.deployed``, ``deployment.initial``, ``deployment.tests`` and
``deployment.certificates``, the JSON list of its certificates: pnac_ros.nodes.deployment),
read back by ``deployment_state``. ``save`` writes a temporary file in the same folder,
fsyncs it and renames it over the old one, so a process killed at any moment leaves
either the previous checkpoint or the new one, never a torn file. ``load`` refuses a
checkpoint of another run (ConfigError naming the file and the field) and gains outside the
region unless the algorithm is nac.
"""

from collections.abc import Mapping
import os
from pathlib import Path
from typing import Any

import numpy as np
from pnac_ros.config.atomic_file import write_atomic
from pnac_ros.config.regions import ConfigError
from pnac_ros.core import NACAgent, SafeRegion

__all__ = ['deployment_state', 'load', 'save']

_META = ('task', 'algorithm', 'seed', 'trial')
_DEPLOYMENT = 'deployment.'


def _meta(p: Mapping[str, Any], region: SafeRegion) -> dict[str, Any]:
    out: dict[str, Any] = {f'meta.{k}': str(p[k]) for k in _META}
    out['meta.A'] = np.asarray(region.A, dtype=float)
    out['meta.b'] = np.asarray(region.b, dtype=float)
    return out


def save(path: str | os.PathLike[str], agent: NACAgent, p: Mapping[str, Any],
         region: SafeRegion, next_episode: int,
         deployment: Mapping[str, Any] | None = None) -> None:
    """
    Write the agent's state (and the `deployment` entries) for run parameters `p` to `path`.

    Atomically (pnac_ros.config.atomic_file).
    """
    path = Path(path)
    state = dict(agent.state_dict(), **_meta(p, region))
    state['next_episode'] = int(next_episode)
    for key, value in (deployment or {}).items():
        state[_DEPLOYMENT + key] = np.asarray(value)
    write_atomic(path, lambda f: np.savez(f, **state))


def load(path: str | os.PathLike[str], agent: NACAgent, p: Mapping[str, Any],
         region: SafeRegion) -> int:
    """Restore `agent` from the checkpoint at `path`; return the next episode's index."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ConfigError(f'{path}: not a readable checkpoint: {exc}') from None
    expected = _meta(p, region)
    for key, value in expected.items():
        if key not in state:
            raise ConfigError(f'{path}: {key} missing: not a pnac_ros learner checkpoint')
        got = state[key]
        same = np.array_equal(got, value) if isinstance(value, np.ndarray) \
            else str(got) == value
        if not same:
            raise ConfigError(f'{path}: {key} is {got!r}, this run has {value!r}: a '
                              'checkpoint of another run (remove it or use another file)')
    agent_state = {k: _scalar(v) for k, v in state.items()
                   if not k.startswith(('meta.', _DEPLOYMENT))}
    try:
        agent.load_state_dict(agent_state)
    except (KeyError, ValueError) as exc:
        raise ConfigError(f'{path}: does not fit this learner: {exc}') from None
    if p['algorithm'] != 'nac' and not region.contains(agent.theta):
        raise ConfigError(f'{path}: its gains {agent.theta.tolist()} are outside the safe '
                          'region; not resumed')
    return int(state['next_episode'])


def _scalar(v: Any) -> Any:
    return v.item() if v.shape == () and v.dtype.kind in 'iufbU' else v


def deployment_state(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """
    Return the deployment entries of the checkpoint at `path` (without the prefix), or None.

    None when the checkpoint holds none (one written before deployment tests); ConfigError
    naming the file when it cannot be read.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k[len(_DEPLOYMENT):]: _scalar(data[k]) for k in data.files
                   if k.startswith(_DEPLOYMENT)}
    except (OSError, ValueError, EOFError) as exc:
        raise ConfigError(f'{path}: not a readable checkpoint: {exc}') from None
    return out or None
