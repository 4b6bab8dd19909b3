"""The /diagnostics contract: status levels by name, and a status's values."""

from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus

__all__ = ['LEVELS', 'level_name', 'status_values']

LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}
_NAMES = {v: k for k, v in LEVELS.items()}


def level_name(level: bytes) -> str:
    """Return 'OK', 'WARN', 'ERROR' or 'STALE' for a DiagnosticStatus level (bytes)."""
    return _NAMES.get(level, repr(level))


def status_values(status: Any) -> dict[str, str]:
    """Return a DiagnosticStatus's values as a dict of strings."""
    return {kv.key: kv.value for kv in status.values}
