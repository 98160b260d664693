"""The one registry of controllers: the built-ins and those other packages register.

A package of yours registers a controller class under the entry-point group
:data:`GROUP`, in its ``pyproject.toml``::

    [project.entry-points."hover_afsmc.controllers"]
    mine = "my_package.controller:MineController"

Every tool, node, launch argument, campaign and report finds controllers by name through
:func:`controller_class` and :func:`available_controllers` only.  A name that two
packages register, an entry point that does not load, or a class that breaks the
contract (docs/controllers.md) is refused in one line naming them.
"""

import dataclasses
import functools
from importlib import metadata
from typing import Any, Dict, Iterable, List, Sequence, Tuple, Type, Union

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.controllers.afsmc import AfsmcController
from hover_afsmc.core.controllers.base import Controller
from hover_afsmc.core.controllers.lqi import LqiController
from hover_afsmc.core.controllers.lqr import LqrController

#: The entry-point group other packages register their controller classes under.
GROUP = 'hover_afsmc.controllers'

#: The package's own controllers, by name.
BUILTIN: Dict[str, Type[Controller[Any]]] = {
    c.name: c for c in (AfsmcController, LqiController, LqrController)}

#: The paper's comparison: AFSMC against its LQR baseline, side by side ("both").
PAPER_PAIR: Tuple[str, str] = ('afsmc', 'lqr')

_BUILTIN_SOURCE = 'hover_afsmc (built in)'


class RegistryError(ConfigError):
    """A controller name is unknown, registered twice, or its class breaks the contract.

    A :class:`~hover_afsmc.core.config.ConfigError`, so that every tool refuses it as it
    refuses a bad configuration: in one line.
    """


def _source(ep: metadata.EntryPoint) -> str:
    """Return ``package (module:Class)`` of an entry point, for messages."""
    dist = getattr(ep, 'dist', None)
    return f'{dist.name if dist is not None else "?"} ({ep.value})'


def check_class(name: str, cls: Any, where: str) -> Type[Controller[Any]]:
    """Return ``cls`` if it is a controller class named ``name``; RegistryError otherwise."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise RegistryError(f'controller {name!r} of {where}: {cls!r} is not a subclass of '
                            'hover_afsmc.core.controllers.Controller')
    if cls.name != name:
        raise RegistryError(f'controller {name!r} of {where}: its class says name = '
                            f'{cls.name!r}; the two must agree')
    params = getattr(cls, 'params_class', None)
    if not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        raise RegistryError(f'controller {name!r} of {where}: params_class must be a '
                            f'dataclass of its parameters, got {params!r}')
    return cls


def collect(entry_points: Iterable[metadata.EntryPoint]) -> Dict[str, Type[Controller[Any]]]:
    """Merge the built-ins with the entry points of :data:`GROUP`.

    Raises
    ------
    RegistryError
        One line naming the name and every package that registers it, an entry point that
        does not load (and why), or a class that breaks the contract.

    """
    sources: Dict[str, List[str]] = {n: [_BUILTIN_SOURCE] for n in BUILTIN}
    eps = list(entry_points)
    for ep in eps:
        sources.setdefault(ep.name, []).append(_source(ep))
    for name, where in sorted(sources.items()):
        if len(where) > 1:
            raise RegistryError(f'controller {name!r} is registered more than once: '
                                f'{" and ".join(where)}; uninstall one of them')
    out: Dict[str, Type[Controller[Any]]] = dict(BUILTIN)
    for ep in eps:
        try:
            cls = ep.load()
        except Exception as exc:     # a user's module: whatever it raises, one line
            raise RegistryError(f'controller {ep.name!r} of {_source(ep)} does not load: '
                                f'{type(exc).__name__}: {exc}') from None
        out[ep.name] = check_class(ep.name, cls, _source(ep))
    return dict(sorted(out.items()))


@functools.lru_cache(maxsize=None)
def _registry() -> Dict[str, Type[Controller[Any]]]:
    """Return the registry, built once per process on first use."""
    return collect(metadata.entry_points(group=GROUP))


def available_controllers() -> Tuple[str, ...]:
    """Return the names of every controller, built in or registered, sorted.

    Raises
    ------
    RegistryError
        If the registry is inconsistent (:func:`collect`).

    """
    return tuple(_registry())


def controller_class(name: str) -> Type[Controller[Any]]:
    """Return the controller class called ``name``.

    Raises
    ------
    RegistryError
        One line: the name is unknown (naming the installed ones and the group), or the
        registry is inconsistent.

    """
    reg = _registry()
    try:
        return reg[name]
    except (KeyError, TypeError):
        raise RegistryError(f'unknown controller {name!r}; installed: {", ".join(reg)} '
                            f'(a package of yours adds one under the entry-point group '
                            f'{GROUP})') from None


def design_class(name: str) -> Type[Any]:
    """Return the dataclass of controller ``name``'s design values (its ``params_class``)."""
    return controller_class(name).params_class


def parse_controllers(text: Union[str, Sequence[str]]) -> Tuple[str, ...]:
    """Return the controllers of ``text``: one name, ``a,b,...``, or ``both`` (PAPER_PAIR).

    A sequence (a campaign file's list) is taken name by name, neither split nor expanded.

    Raises
    ------
    RegistryError
        One line naming an unknown name (and the installed ones) or a repeated one.

    """
    if isinstance(text, str):
        names = PAPER_PAIR if text.strip() == 'both' else tuple(
            n.strip() for n in text.split(',') if n.strip())
    else:
        names = tuple(text)
    if not names:
        raise RegistryError(f'no controller given; installed: '
                            f'{", ".join(available_controllers())}')
    for n in names:
        controller_class(n)
    if len(set(names)) != len(names):
        raise RegistryError(f'a controller is named twice in {text!r}')
    return names
