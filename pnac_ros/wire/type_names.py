"""Message types of the graph by name: the topics' types, and name <-> class."""

import importlib

from pnac_ros.wire.topics import FLOAT64_MULTI_ARRAY, TOPICS

__all__ = ['TOPIC_TYPES', 'message_class', 'type_name']

# The type of every pnac_ros topic that is not a Float64MultiArray (from the topic table).
TOPIC_TYPES: dict[str, str] = {
    t.name: t.msg_type for t in TOPICS if t.msg_type != FLOAT64_MULTI_ARRAY}


def type_name(msg_class: type) -> str:
    """Return ``pkg/msg/Type`` of a generated message class."""
    module = msg_class.__module__.split('.')
    return f'{module[0]}/msg/{msg_class.__name__}'


def message_class(name: str) -> type:
    """Import and return the message class of ``pkg/msg/Type`` (ValueError if unknown)."""
    parts = name.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise ValueError(f'{name!r} is not a message type name (pkg/msg/Type)')
    try:
        cls: type = getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f'message type {name} is not installed') from None
    return cls
