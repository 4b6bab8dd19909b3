"""Checks of values read from YAML: each error names the file and the key (``where``)."""

from collections.abc import Iterable
import math
from typing import Any

from pnac_ros.config.regions import ConfigError

__all__ = ['mapping_keys', 'names', 'need', 'number', 'positive', 'text']


def need(mapping: dict[str, Any], key: str, where: str) -> Any:
    """Return mapping[key]; ConfigError 'where.key: missing' without it."""
    if key not in mapping:
        raise ConfigError(f'{where}.{key}: missing')
    return mapping[key]


def mapping_keys(mapping: object, allowed: Iterable[str], where: str,
                 why: str = 'unknown key') -> None:
    """Check that `mapping` is a mapping with no key outside `allowed`."""
    if not isinstance(mapping, dict):
        raise ConfigError(f'{where}: expected a mapping')
    extra = sorted(set(mapping) - set(allowed), key=str)
    if extra:
        raise ConfigError(f'{where}.{extra[0]}: {why}')


def text(value: object, where: str) -> str:
    """Return a non-empty string."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f'{where}: expected a non-empty string, got {value!r}')
    return value


def names(value: object, where: str) -> list[str]:
    """Return a non-empty list of distinct non-empty names."""
    if not isinstance(value, list) or not value or not all(
            isinstance(v, str) and v for v in value):
        raise ConfigError(f'{where}: expected a non-empty list of joint names')
    if len(set(value)) != len(value):
        raise ConfigError(f'{where}: a joint is listed twice')
    return list(value)


def number(value: object, where: str) -> float:
    """Return the value as a float; it must be a finite int or float, not a bool."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            float(value)):
        raise ConfigError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def positive(value: object, where: str) -> float:
    """Return a finite number > 0 as a float."""
    x = number(value, where)
    if x <= 0:
        raise ConfigError(f'{where}: must be > 0, got {value!r}')
    return x
