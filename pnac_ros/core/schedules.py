"""
Step-size schedules for alpha (actor), the critic step size and mu_t (Fisher).

Paper section 3 writes x_{k+1} = x_k - alpha_k grad f(x_k) with a step-size schedule
{alpha_k}; section 9 uses a schedule {mu_t} for the Fisher estimate.  A schedule here is a
pure function of its position k (an int >= 0).  Schedules hold no position themselves: the
object that uses a schedule counts its own k and stores it in its ``state_dict``.
"""

import math
from typing import Any, TypeAlias

from pnac_ros.core.array_types import StateIn

__all__ = ['Schedule', 'ConstantSchedule', 'DecayingSchedule', 'ScheduleSpec', 'as_schedule']


def _positive_finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return value


def _position(k: int) -> int:
    if isinstance(k, bool) or int(k) != k or k < 0:
        raise ValueError(f'schedule position k must be an integer >= 0, got {k!r}')
    return int(k)


class Schedule:
    """Base class: ``schedule(k)`` returns the step size at position k (paper sec. 3)."""

    def __call__(self, k: int) -> float:
        """Return the step size at position ``k``."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Return the schedule's parameters as plain Python scalars (and its ``kind``)."""
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        """Return the parameters (a schedule has no position of its own; see module doc)."""
        return self.to_dict()

    def load_state_dict(self, state: StateIn) -> None:
        """Restore the parameters from ``state_dict`` output of the same kind of schedule."""
        params = dict(state)
        if params.pop('kind', None) != self.to_dict()['kind']:
            raise ValueError(f'state is not a {type(self).__name__} state: {state!r}')
        self.__init__(**params)     # type: ignore[misc]  # re-initialise in place, checked


class ConstantSchedule(Schedule):
    """alpha_k = value for every k."""

    def __init__(self, value: float) -> None:
        self.value = _positive_finite('value', value)

    def __call__(self, k: int) -> float:
        """Return ``value`` (k is validated but otherwise unused)."""
        _position(k)
        return self.value

    def to_dict(self) -> dict[str, Any]:
        """Return ``{'kind': 'constant', 'value': ...}``."""
        return {'kind': 'constant', 'value': self.value}

    def __repr__(self) -> str:
        return f'ConstantSchedule({self.value!r})'


class DecayingSchedule(Schedule):
    """
    alpha_k = alpha_0 / (1 + k / tau) ** power (power 1 by default), floored at ``floor``.

    With power in (0.5, 1] the schedule satisfies the Robbins-Monro conditions
    sum alpha_k = inf, sum alpha_k^2 < inf when floor = 0.
    """

    def __init__(self, alpha_0: float, tau: float, power: float = 1.0,
                 floor: float = 0.0) -> None:
        self.alpha_0 = _positive_finite('alpha_0', alpha_0)
        self.tau = _positive_finite('tau', tau)
        self.power = _positive_finite('power', power)
        floor = float(floor)
        if not math.isfinite(floor) or floor < 0.0 or floor > self.alpha_0:
            raise ValueError(f'floor must be finite and in [0, alpha_0], got {floor!r}')
        self.floor = floor

    def __call__(self, k: int) -> float:
        """Return alpha_0 / (1 + k / tau) ** power, at least ``floor``."""
        k = _position(k)
        alpha: float = self.alpha_0 / (1.0 + k / self.tau) ** self.power  # float ** float: Any
        return max(self.floor, alpha)

    def to_dict(self) -> dict[str, Any]:
        """Return the parameters as a dict with ``'kind': 'decaying'``."""
        return {'kind': 'decaying', 'alpha_0': self.alpha_0, 'tau': self.tau,
                'power': self.power, 'floor': self.floor}

    def __repr__(self) -> str:
        return (f'DecayingSchedule(alpha_0={self.alpha_0!r}, tau={self.tau!r}, '
                f'power={self.power!r}, floor={self.floor!r})')


# What a step size may be given as: a number (constant), a ``to_dict`` dict, or a Schedule.
ScheduleSpec: TypeAlias = float | dict[str, Any] | Schedule


def as_schedule(spec: ScheduleSpec, name: str = 'schedule') -> Schedule:
    """
    Turn a number, a dict from ``to_dict`` or a Schedule into a Schedule.

    ``name`` is used in error messages (e.g. ``'alpha'``, ``'mu'``).
    """
    if isinstance(spec, Schedule):
        return spec
    if isinstance(spec, dict):
        params = dict(spec)
        kind = params.pop('kind', None)
        if kind == 'constant':
            return ConstantSchedule(**params)
        if kind == 'decaying':
            return DecayingSchedule(**params)
        raise ValueError(f'{name}: unknown schedule kind {kind!r}')
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        try:
            return ConstantSchedule(spec)
        except ValueError as exc:
            raise ValueError(f'{name}: {exc}') from None
    raise ValueError(f'{name} must be a number, a dict or a Schedule, got {spec!r}')
