"""
ROS 2 message types by name, and their ``ros2msg`` definitions for MCAP schemas.

A type name is ``pkg/msg/Type`` (as rosbag2 and Foxglove write it). ``definition(name)``
returns the text rosbag2 stores as a schema: the type's own .msg file, then every type it
uses, depth first, each once, after a line of 80 ``=`` and ``MSG: pkg/Type``. The .msg
files are read from the ``share/<pkg>/msg`` folders of AMENT_PREFIX_PATH and of this
Python environment; a type whose file is absent is described from its generated Python
class instead (fields only, no comments or constants).
"""

import os
from pathlib import Path
import sys

from pnac_ros.wire.type_names import message_class, type_name

__all__ = ['definition', 'message_class', 'type_name']   # the last two from pnac_ros.wire

_SEPARATOR = '=' * 80
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
               'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _share_dirs():
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    return [Path(p) / 'share' for p in dict.fromkeys(prefixes)]


def _msg_file(package, msg):
    for share in _share_dirs():
        path = share / package / 'msg' / f'{msg}.msg'
        if path.is_file():
            return path
    return None


def _base_type(token, package):
    """Return ``pkg/Type`` of a field type token, or None for a primitive."""
    base = token.split('[')[0].split('<=')[0]
    if base in _PRIMITIVES:
        return None
    if base == 'Header':
        return 'std_msgs/Header'
    if '/' in base:
        parts = base.split('/')
        return f'{parts[0]}/{parts[-1]}'
    return f'{package}/{base}'


def _from_file(path, package):
    text = path.read_text()
    used = []
    for line in text.splitlines():
        code = line.split('#', 1)[0].strip()
        if not code:
            continue
        tokens = code.split()
        if len(tokens) >= 2 and '=' not in tokens[1]:
            dep = _base_type(tokens[0], package)
            if dep is not None:
                used.append(dep)
    return text, used


_IDL = {'boolean': 'bool', 'octet': 'byte', 'double': 'float64', 'float': 'float32',
        'int8': 'int8', 'uint8': 'uint8', 'int16': 'int16', 'uint16': 'uint16',
        'int32': 'int32', 'uint32': 'uint32', 'int64': 'int64', 'uint64': 'uint64',
        'string': 'string', 'wstring': 'wstring', 'char': 'char'}


def _from_class(package, msg):
    """Describe a type from its Python class: ``type name`` lines, for fields only."""
    cls = message_class(f'{package}/msg/{msg}')
    lines, used = [], []
    for field, kind in cls.get_fields_and_field_types().items():
        suffix = ''
        if kind.startswith('sequence<'):
            kind, suffix = kind[len('sequence<'):-1].split(',')[0], '[]'
        elif kind.endswith(']'):
            kind, size = kind[:-1].split('[')
            suffix = f'[{size}]'
        kind = _IDL.get(kind, kind)
        if '/' in kind:
            dep = _base_type(kind, package)
            used.append(dep)
            kind = dep
        lines.append(f'{kind}{suffix} {field}')
    return '\n'.join(lines) + '\n', used


def _text(package, msg):
    path = _msg_file(package, msg)
    return _from_file(path, package) if path is not None else _from_class(package, msg)


def definition(name):
    """Return the full ``ros2msg`` schema text of ``pkg/msg/Type`` (with its dependencies)."""
    message_class(name)                         # a clear error for an unknown type
    package, _, msg = name.split('/')
    text, used = _text(package, msg)
    parts, seen = [text.rstrip('\n')], {f'{package}/{msg}'}
    stack = list(reversed(used))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        dep_package, dep_msg = dep.split('/')
        dep_text, dep_used = _text(dep_package, dep_msg)
        parts.append(f'{_SEPARATOR}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}')
        stack.extend(reversed(dep_used))
    return '\n'.join(parts) + '\n'
