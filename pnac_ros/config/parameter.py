"""One run parameter: its default (and so its type), meaning, and allowed range or choices."""

from dataclasses import dataclass
import math
from typing import Any

from pnac_ros.config.regions import ConfigError

__all__ = ['Parameter']


@dataclass(frozen=True)
class Parameter:
    """One parameter: default, type, allowed range or choices, and what it means."""

    default: Any                    # its type is the parameter's: bool, int, float, str, list
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[object, ...] | None = None

    def check(self, name: str, value: Any, where: str) -> Any:
        """Return value converted to the parameter's type, or raise ConfigError."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            raise ConfigError(f'{where}: {name}: expected {kind.__name__}, got {value!r}')
        if kind is float and not math.isfinite(value):
            raise ConfigError(f'{where}: {name}: must be finite, got {value!r}')
        if self.low is not None and not value >= self.low:
            raise ConfigError(f'{where}: {name}: must be >= {self.low}, got {value!r}')
        if self.high is not None and not value <= self.high:
            raise ConfigError(f'{where}: {name}: must be <= {self.high}, got {value!r}')
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f'{where}: {name}: must be one of {list(self.choices)}, '
                              f'got {value!r}')
        return value
