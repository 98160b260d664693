"""Load the project's YAML: the ROS parameter file and the scenario files.

The same file ``config/hover.yaml`` is what the nodes load as ROS parameters (one
``/**/NODE: ros__parameters:`` section per node) and what the offline simulator reads, so
the two can never disagree on a default.
"""

import os
import pathlib

import yaml

from hover_afsmc.core.params import ParameterError


class ConfigError(ValueError):
    """A configuration file is missing or wrong; the message names the file and the key."""


def config_dir():
    """Find the directory holding ``hover.yaml`` and ``scenarios/``.

    Order: ``$HOVER_AFSMC_CONFIG``; the installed share directory (ament index, as on a
    Jazzy install or a colcon workspace); the source tree next to this package.
    """
    env = os.environ.get('HOVER_AFSMC_CONFIG')
    if env:
        return pathlib.Path(env)
    src = pathlib.Path(__file__).resolve().parents[2] / 'config'
    if (src / 'hover.yaml').is_file():
        return src
    try:
        from ament_index_python.packages import get_package_share_directory
        share = pathlib.Path(get_package_share_directory('hover_afsmc')) / 'config'
        if (share / 'hover.yaml').is_file():
            return share
    except Exception:  # noqa: B902 - the index is optional; fall through to the error
        pass
    raise ConfigError('cannot find the config directory (hover.yaml); set HOVER_AFSMC_CONFIG')


def read_yaml(path):
    """Parse a YAML mapping from ``path``; raise :class:`ConfigError` naming the file."""
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such file') from None
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read: {exc.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ConfigError(f'{path}: invalid YAML{where}: {problem}') from None
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level, got '
                          f'{type(data).__name__}')
    return data


def node_parameters(node, path=None):
    """Return the ``ros__parameters`` mapping of ``node`` in the ROS parameter file.

    Parameters
    ----------
    node : str
        Node name, e.g. ``'plant_sim'``; matched against keys ``/**/NODE``, ``NODE`` or
        ``/NODE``.
    path : path-like, optional
        Defaults to ``config_dir() / 'hover.yaml'``.

    """
    path = pathlib.Path(path) if path else config_dir() / 'hover.yaml'
    data = read_yaml(path)
    for key in (f'/**/{node}', node, f'/{node}'):
        if key in data:
            section = data[key]
            if not isinstance(section, dict) or 'ros__parameters' not in section:
                raise ConfigError(f'{path}: {key} has no ros__parameters mapping')
            params = section['ros__parameters'] or {}
            if not isinstance(params, dict):
                raise ConfigError(f'{path}: {key}.ros__parameters must be a mapping')
            return dict(params)
    raise ConfigError(f'{path}: no section for node {node!r}')


def split_known(mapping, cls):
    """Split ``mapping`` into (fields of dataclass ``cls``, the rest)."""
    names = set(getattr(cls, '__dataclass_fields__'))
    inside = {k: v for k, v in mapping.items() if k in names}
    rest = {k: v for k, v in mapping.items() if k not in names}
    return inside, rest


__all__ = ['ConfigError', 'ParameterError', 'config_dir', 'node_parameters', 'read_yaml',
           'split_known']
