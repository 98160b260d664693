"""Message definition text for MCAP schemas (``ros2msg``), as rosbag2 writes it.

The ``.msg`` files come from the ``share/<pkg>/msg`` directories of the ROS install (the
Jazzy wheels put them under the venv).  The schema text is the type's own definition,
then each type it depends on, once, each after a line of 80 ``=`` and ``MSG: pkg/msg/T``.
"""

import json
import os
import pathlib
import re
import sys

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
SEPARATOR = '=' * 80


class MessageDefinitionError(LookupError):
    """A message type's definition cannot be found."""


def share_dirs():
    """List the ``share`` directories to search: AMENT_PREFIX_PATH, then this Python's prefix."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [pathlib.Path(p) / 'share' for p in dict.fromkeys(prefixes)]


def _find(type_name, suffix):
    pkg, kind, name = _split(type_name)
    for share in share_dirs():
        path = share / pkg / kind / f'{name}{suffix}'
        if path.is_file():
            return path
    raise MessageDefinitionError(f'no {suffix} file for {type_name} under '
                                 f'{", ".join(str(s) for s in share_dirs())}')


def _split(type_name):
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3:
        return tuple(parts)
    raise MessageDefinitionError(f'not a ROS type name: {type_name!r}')


def _dependencies(text, pkg):
    deps = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        m = re.match(r'^(\S+)\s+\w+\s*(=)?', line)
        if m is None or m.group(2):                  # not a field, or a constant
            continue
        field_type = m.group(1)
        base = re.sub(r'\[.*\]$', '', field_type)
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES:
            continue
        if base == 'Header':
            base = 'std_msgs/Header'
        if '/' not in base:
            base = f'{pkg}/{base}'
        p, _, n = _split(base)
        deps.append(f'{p}/msg/{n}')
    return deps


def message_definition(type_name):
    """Return the full ``ros2msg`` schema text of ``type_name``, e.g. sensor_msgs/msg/Imu."""
    pkg, kind, name = _split(type_name)
    root = _find(type_name, '.msg').read_text()
    seen, order, stack = {f'{pkg}/{kind}/{name}'}, [], list(_dependencies(root, pkg))
    texts = {}
    while stack:
        dep = stack.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        texts[dep] = _find(dep, '.msg').read_text()
        order.append(dep)
        stack.extend(_dependencies(texts[dep], _split(dep)[0]))
    parts = [root.rstrip('\n')]
    for dep in order:
        parts.append(f'{SEPARATOR}\nMSG: {dep}\n{texts[dep].rstrip(chr(10))}')
    return '\n'.join(parts) + '\n'


def message_class(type_name):
    """Import the Python class of a ROS type ``pkg/msg/Type`` (needs the ROS install)."""
    import importlib
    pkg, kind, name = _split(type_name)
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def type_hash(type_name):
    """Return the RIHS01 type hash of ``type_name`` from its ``.json`` description, or ''."""
    try:
        data = json.loads(_find(type_name, '.json').read_text())
    except (MessageDefinitionError, ValueError):
        return ''
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == type_name:
            return entry.get('hash_string', '')
    return ''
