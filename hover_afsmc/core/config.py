"""Where the configuration lives, and the one strict YAML reader of every file in it.

What the files mean is read elsewhere, once each: a ROS parameter file's sections and the
resolution of a run by :mod:`hover_afsmc.core.runconfig`, a scenario file by
:mod:`hover_afsmc.core.scenario`.  The same ``config/hover.yaml`` is what the nodes load
as ROS parameters and what the offline simulator reads, so the two never disagree.
"""

import copy
import functools
import os
import pathlib
import re
from typing import Any, Dict, Tuple

import yaml

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.params import ParameterError


class ConfigError(ValueError):
    """A configuration file is missing or wrong; the message names the file and the key."""


def config_dir() -> pathlib.Path:
    """Find the directory holding ``hover.yaml`` and ``scenarios/``.

    Order: ``$HOVER_AFSMC_CONFIG``; the source tree next to this package (a checkout or
    an editable install, whose files win over an older install the shell has sourced);
    the installed share directory (ament index, as on a Jazzy install or a colcon
    workspace).
    """
    env = os.environ.get('HOVER_AFSMC_CONFIG')
    if env:
        return pathlib.Path(env)
    src = pathlib.Path(__file__).resolve().parents[2] / 'config'
    if (src / 'hover.yaml').is_file():
        return src
    try:
        from ament_index_python.packages import get_package_share_directory  # optional: ROS
        share = pathlib.Path(get_package_share_directory('hover_afsmc')) / 'config'
        if (share / 'hover.yaml').is_file():
            return share
    except Exception:  # noqa: B902 - the index is optional; fall through to the error
        pass
    raise ConfigError('cannot find the config directory (hover.yaml); set HOVER_AFSMC_CONFIG')


class _Loader(yaml.SafeLoader):
    """safe_load, strict: a key given twice is refused, and numbers read as YAML 1.2 does.

    YAML 1.1 (PyYAML's default) reads ``1e-9`` (no dot) as a string; every user who
    writes it means a number.
    """

    def construct_mapping(self, node: Any, deep: bool = False) -> Dict[Any, Any]:
        """Build a mapping, refusing a duplicated key (YAML 1.2 forbids them)."""
        seen: Dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, f'a key must be a scalar, got {type(key).__name__}',
                    key_node.start_mark) from None
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r} (first at line {seen[key] + 1})',
                    key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


@functools.lru_cache(maxsize=64)
def _parse(text: str) -> Any:
    """Parse YAML text, once per distinct text: a run reads the package's files many times.

    Keyed by the text itself, so a file rewritten is parsed again; the caller gets a copy.
    """
    return yaml.load(text, Loader=_Loader)   # noqa: S506 - a safe loader


def read_yaml(path: StrPath) -> Dict[Any, Any]:
    """Parse a YAML mapping from ``path``; raise :class:`ConfigError` naming the file."""
    return read_yaml_text(path)[0]


def read_yaml_text(path: StrPath) -> Tuple[Dict[Any, Any], str]:
    """Return the YAML mapping of ``path`` and the text it was parsed from, read once.

    Raises
    ------
    ConfigError
        Naming the file, as :func:`read_yaml`.

    """
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such file') from None
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read: {exc.strerror}') from None
    try:
        data = copy.deepcopy(_parse(text))
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = (getattr(exc, 'problem', None) or str(exc)).splitlines()[0]
        raise ConfigError(f'{path}: invalid YAML{where}: {problem}') from None
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level, got '
                          f'{type(data).__name__}')
    return data, text


def parse_yaml_value(text: str) -> Any:
    """Parse one YAML value (a ``-p name:=value`` or an entry of a list parameter) strictly.

    Raises
    ------
    yaml.YAMLError
        If the text is not YAML.

    """
    return yaml.load(text, Loader=_Loader)   # noqa: S506 - a safe loader


__all__ = ['ConfigError', 'ParameterError', 'config_dir', 'parse_yaml_value', 'read_yaml',
           'read_yaml_text']
