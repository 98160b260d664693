"""Message definition text for MCAP schemas (``ros2msg``), as rosbag2 writes it.

The ``.msg`` files come from the ``share/<pkg>/msg`` directories of the ROS install (the
Jazzy wheels put them under the venv).  The text is what rosbag2's message definition
source writes: Foxglove and PlotJuggler parse it to decode the messages.
"""

import importlib
import json
import os
import pathlib
import re
import sys
from typing import Any, List, Set, Tuple

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'}
SEPARATOR = '=' * 80


class MessageDefinitionError(LookupError):
    """A message type's definition cannot be found."""


def share_dirs() -> List[pathlib.Path]:
    """List the ``share`` directories to search: AMENT_PREFIX_PATH, then this Python's prefix."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [pathlib.Path(p) / 'share' for p in dict.fromkeys(prefixes)]


def _find(type_name: str, suffix: str) -> pathlib.Path:
    pkg, kind, name = _split(type_name)
    for share in share_dirs():
        path = share / pkg / kind / f'{name}{suffix}'
        if path.is_file():
            return path
    raise MessageDefinitionError(f'no {suffix} file for {type_name} under '
                                 f'{", ".join(str(s) for s in share_dirs())}')


def _split(type_name: str) -> Tuple[str, ...]:
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3:
        return tuple(parts)
    raise MessageDefinitionError(f'not a ROS type name: {type_name!r}')


#: A field's type at the start of a line of a .msg file (rosbag2's pattern).
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
#: pkg/Type or pkg/msg/Type.
_TYPE_NAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')


def _dependencies(text: str, pkg: str) -> List[str]:
    """Return the non-primitive field types of a .msg text, as the fields spell them."""
    deps: Set[str] = set()
    for m in _FIELD_TYPE.finditer(text):
        name = m.group(1)
        if name in PRIMITIVES:
            continue
        deps.add(name if '/' in name else f'{pkg}/{name}')
    return sorted(deps)


def _msg_text(type_name: str) -> Tuple[str, str]:
    m = _TYPE_NAME.match(type_name)
    if m is None:
        raise MessageDefinitionError(f'not a ROS message type name: {type_name!r}')
    return m.group(1), _find(f'{m.group(1)}/msg/{m.group(2)}', '.msg').read_text()


def message_definition(type_name: str) -> str:
    """Return the ``ros2msg`` schema text of ``type_name`` exactly as rosbag2 writes it.

    The type's own .msg text, then each type it depends on, depth first in sorted order,
    once each: a newline, 80 ``=``, ``MSG: `` and the dependency's name as its field spells
    it (``std_msgs/Header``), then that type's text.
    """
    seen: Set[str] = set()

    def text_of(name: str) -> str:
        pkg, text = _msg_text(name)
        out = text
        for dep in _dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{SEPARATOR}\nMSG: {dep}\n' + text_of(dep)
        return out

    return text_of(type_name)


def message_class(type_name: str) -> Any:
    """Import the Python class of a ROS type ``pkg/msg/Type`` (needs the ROS install)."""
    pkg, kind, name = _split(type_name)
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of ``type_name`` from its ``.json`` description, or ''."""
    try:
        data = json.loads(_find(type_name, '.json').read_text())
    except (MessageDefinitionError, ValueError):
        return ''
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == type_name:
            return entry.get('hash_string', '')
    return ''
