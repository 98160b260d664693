"""Compiled kernels of the hot loops, with the pure-NumPy path beside them.

Where numba is installed, :func:`compiled` turns a function written on floats and arrays
into machine code (cached on disk, so the compile is paid once per machine); elsewhere,
or with ``HOVER_AFSMC_KERNELS=numpy`` in the environment, the same function runs as
Python.  The offline engine and the nodes call the same functions, so whichever path a
machine takes, the lockstep graph and the offline simulator compute the same bits.
:func:`compile_seconds` reports what compiling (or loading the cache) cost this process.
"""

import importlib
import importlib.metadata
import importlib.util
import os
import time
from typing import Any, Callable, Dict, List, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

#: The environment variable that selects the path: ``numba`` (default where installed)
#: or ``numpy``.
ENV = 'HOVER_AFSMC_KERNELS'

#: Whether the compiled path is in use in this process.  numba is optional (the package
#: runs, slower, without it) and imported at the first kernel call: a process that never
#: steps a plant or a controller (a recorder, a reference generator) does not pay for it.
ENABLED: bool = (importlib.util.find_spec('numba') is not None
                 and os.environ.get(ENV, 'numba').lower() != 'numpy')

_COMPILE: Dict[str, float] = {}
_INLINE: List[Callable[..., Any]] = []      # inline functions not yet registered with numba


def _numba() -> Any:
    """Import numba and register the inline functions made so far; return the module."""
    numba = importlib.import_module('numba')
    extending = importlib.import_module('numba.extending')
    while _INLINE:
        extending.register_jitable(_INLINE.pop())
    return numba


def compiled(fn: F) -> F:
    """Return ``fn`` compiled in nopython mode (cached), or ``fn`` itself on the NumPy path.

    The first call of each signature compiles (or loads the cache); its time is kept for
    :func:`compile_seconds`.
    """
    if not ENABLED:
        return fn
    name = f'{fn.__module__}.{fn.__qualname__}'

    def first_call(*args: Any) -> Any:
        start = time.perf_counter()
        jitted = _numba().njit(cache=True, nogil=True)(fn)
        out = jitted(*args)
        _COMPILE[name] = _COMPILE.get(name, 0.0) + time.perf_counter() - start
        wrapper.fn = jitted      # type: ignore[attr-defined]
        # The module's own calls go to the compiled function from now on, without this
        # wrapper's frame (a microsecond of a one-run step).
        if fn.__globals__.get(fn.__name__) is wrapper:
            fn.__globals__[fn.__name__] = jitted
        return out

    def wrapper(*args: Any) -> Any:
        return wrapper.fn(*args)     # type: ignore[attr-defined]

    wrapper.fn = first_call      # type: ignore[attr-defined]
    wrapper.__doc__ = fn.__doc__
    wrapper.__name__ = fn.__name__
    return wrapper      # type: ignore[return-value]


def compile_seconds() -> Dict[str, float]:
    """Return the seconds each kernel's first call took in this process (compile or load)."""
    return dict(_COMPILE)


def path() -> str:
    """Return ``'numba <version>'`` or ``'numpy'``: the path in use."""
    return f"numba {importlib.metadata.version('numba')}" if ENABLED else 'numpy'


def inline(fn: F) -> F:
    """Mark ``fn`` callable from compiled kernels too; from Python it stays ``fn`` itself.

    The arithmetic written once on floats and arrays (the plant's RK4) serves the Python
    paths unchanged and is compiled inline into the kernels that call it.
    """
    if ENABLED:
        _INLINE.append(fn)     # registered with numba before the first kernel compiles
    return fn
