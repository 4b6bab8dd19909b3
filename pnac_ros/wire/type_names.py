"""Message types of the graph by name: the topics' types, and name <-> class."""

import importlib

__all__ = ['TOPIC_TYPES', 'message_class', 'type_name']

# The type of every pnac_ros topic that is not a Float64MultiArray.
TOPIC_TYPES = {'/clock': 'rosgraph_msgs/msg/Clock', '/joint_states': 'sensor_msgs/msg/JointState',
               '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
               '/pnac/step': 'sensor_msgs/msg/JointState',
               '/pnac/operator': 'std_msgs/msg/String', '/pnac/hold': 'std_msgs/msg/Bool',
               '/pnac/matched': 'diagnostic_msgs/msg/DiagnosticStatus'}


def type_name(msg_class):
    """Return ``pkg/msg/Type`` of a generated message class."""
    module = msg_class.__module__.split('.')
    return f'{module[0]}/msg/{msg_class.__name__}'


def message_class(name):
    """Import and return the message class of ``pkg/msg/Type`` (ValueError if unknown)."""
    parts = name.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise ValueError(f'{name!r} is not a message type name (pkg/msg/Type)')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f'message type {name} is not installed') from None
