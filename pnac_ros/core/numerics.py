"""
A learner that survives its numerics: the door for transitions and the rejection counters.

Door (``Door``). A transition is admitted only if r_t and every entry of its arrays (phi_t,
e_t, a_t and, for Sarsa, the next step's) are finite and within bounds:

    |r_t| <= reward_bound,   |x_i| <= feature_bound          (bound > 0: fixed, inf: none)
    bound = 0 (auto): multiple * max(1, largest magnitude of that kind admitted so far)

Learner state (``exceeds``, used by the critics and the agent): after every update each
array must be finite with |x_i| <= state_bound * scale, scale 1 for weights and averages
(Sarsa c, its trace, the Fisher G, w, theta) and max(1, N) for the least-squares critics'
sums over N weighted steps; otherwise the update is undone (``NumericsError``).

``Numerics`` counts what was rejected; ``level`` is 'OK' with no run of rejections under
way, 'WARN' during one, 'ERROR' once ``consecutive`` >= ``error_after`` (WARN, then ERROR
after N in a row).
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
from pnac_ros.core.array_types import FloatArray, StateIn

__all__ = ['Door', 'exceeds', 'LEVELS', 'magnitude', 'Numerics', 'NumericsError']

LEVELS = ('OK', 'WARN', 'ERROR')


class NumericsError(FloatingPointError):
    """An update was refused: it would make the state non-finite or too large; kept as before."""


def _why(name: str, m: float, limit: float) -> str | None:
    """Return why magnitude ``m`` of ``name`` is not acceptable under ``limit``, else None."""
    if m <= limit:
        return None
    return f'{name} is not finite' if not math.isfinite(m) else \
        f'|{name}| = {m:.3g} > {limit:.3g}'


def magnitude(x: FloatArray | float) -> float:
    """Return max |x_i| (NaN if any entry is NaN, 0 for an empty array); x any shape."""
    if isinstance(x, np.ndarray):
        return float(abs(x).max()) if x.size else 0.0
    return abs(float(x))


def _largest(arrays: Sequence[FloatArray]) -> float:
    """
    Return magnitude() of the 1-d arrays laid end to end, as one numpy pass would.

    A transition's few dozen entries cost less as Python floats than as numpy reductions
    (a numpy reduction costs ~2 us whatever the size here); their sum is finite only if
    every entry is (or it overflows), and then max(max, -min) is max |x_i| exactly.
    Otherwise numpy decides (NaN propagates there).
    """
    vals: list[float] = []
    for x in arrays:
        vals += x.tolist()
    if not vals:
        return 0.0
    if math.isfinite(sum(vals)):
        return abs(max(max(vals), -min(vals)))       # abs: -0.0 as numpy's 0.0
    return magnitude(np.concatenate(arrays))


def exceeds(name: str, x: FloatArray | float, limit: float) -> str | None:
    """Return why array ``x`` is non-finite or above ``limit`` in magnitude, else None."""
    return _why(name, magnitude(x), limit)


@dataclass
class Numerics:
    """
    Rejected transitions and updates, the current runs of rejections, the last reason.

    A run counts rejections of one kind in a row: an admitted transition ends the run of
    rejected transitions, an accepted update (a Sarsa step, an episode's critic update,
    an actor step) the run of rejected updates. ``consecutive`` is the longer run.
    """

    error_after: int = 5
    rejected_transitions: int = 0
    rejected_updates: int = 0
    transitions_in_a_row: int = 0
    updates_in_a_row: int = 0
    last_reason: str = ''

    @property
    def consecutive(self) -> int:
        """Return the longer of the two current runs of rejections."""
        return max(self.transitions_in_a_row, self.updates_in_a_row)

    @property
    def level(self) -> str:
        """Return 'OK', 'WARN' (a run of rejections under way) or 'ERROR' (error_after)."""
        if self.consecutive >= self.error_after:
            return 'ERROR'
        return 'WARN' if self.consecutive else 'OK'

    def reject(self, kind: str, reason: str) -> None:
        """Count one rejected 'transition' or 'update' and say why."""
        if kind == 'transition':
            self.rejected_transitions += 1
            self.transitions_in_a_row += 1
        else:
            self.rejected_updates += 1
            self.updates_in_a_row += 1
        self.last_reason = f'{kind} rejected: {reason}'

    def accept(self, kind: str) -> None:
        """End the run of rejections of ``kind``: a transition admitted, an update made."""
        if kind == 'transition':
            self.transitions_in_a_row = 0
        else:
            self.updates_in_a_row = 0

    def summary(self) -> dict[str, str | int]:
        """Return the counters and the level as a dict (for /diagnostics)."""
        return {'numerics': self.level, 'rejected transitions': self.rejected_transitions,
                'rejected updates': self.rejected_updates,
                'consecutive rejections': self.consecutive,
                'last rejection': self.last_reason or '-'}

    _KEYS = ('rejected_transitions', 'rejected_updates', 'transitions_in_a_row',
             'updates_in_a_row')

    def state_dict(self) -> dict[str, str | int]:
        """Return the counters."""
        out = {k: getattr(self, k) for k in self._KEYS}
        out['last_reason'] = self.last_reason
        return out

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the counters (absent keys, from older checkpoints: zero)."""
        for k in self._KEYS:
            setattr(self, k, int(state.get(k, 0)))
        self.last_reason = str(state.get('last_reason', ''))


class Door:
    """The transition check at the learner's door (module docstring for the bounds)."""

    def __init__(self, reward_bound: float = 0.0, feature_bound: float = 0.0,
                 multiple: float = 1e6) -> None:
        self.reward_bound, self.feature_bound = float(reward_bound), float(feature_bound)
        self.multiple = float(multiple)
        self.reward_scale = self.feature_scale = 0.0
        self._refresh()

    def _refresh(self) -> None:
        """Recompute the bounds in force (after a scale changed): check() reads them."""
        rb, fb = self.reward_bound, self.feature_bound
        self._limits = (rb if rb > 0.0 else self.multiple * max(1.0, self.reward_scale),
                        fb if fb > 0.0 else self.multiple * max(1.0, self.feature_scale))

    def limits(self) -> tuple[float, float]:
        """Return the (reward, feature) bounds in force now."""
        return self._limits

    def check(self, r: float,
              arrays: Sequence[tuple[str, FloatArray]]) -> tuple[str | None, float]:
        """Return (reason or None, largest |entry|) for reward r and (name, 1-d array)s."""
        rb, fb = self._limits
        if not abs(r) <= rb:
            return _why('reward', abs(r), rb), 0.0
        m = _largest([x for _, x in arrays])
        if not m <= fb:                     # which one (rare: only for a rejection)
            return next(_why(k, magnitude(x), fb) for k, x in arrays
                        if not magnitude(x) <= fb), 0.0
        return None, m

    def admit(self, r: float, m: float) -> None:
        """Record an admitted transition's magnitudes (they scale the auto bounds)."""
        r = abs(r)
        if r > self.reward_scale or m > self.feature_scale:
            self.reward_scale = max(self.reward_scale, r)
            self.feature_scale = max(self.feature_scale, m)
            self._refresh()

    def state_dict(self) -> dict[str, float]:
        """Return the data scales of the auto bounds."""
        return {'reward_scale': self.reward_scale, 'feature_scale': self.feature_scale}

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the data scales (absent keys, from older checkpoints: zero)."""
        self.reward_scale = float(state.get('reward_scale', 0.0))
        self.feature_scale = float(state.get('feature_scale', 0.0))
        self._refresh()
