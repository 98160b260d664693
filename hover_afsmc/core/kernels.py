"""Compiled kernels of the hot loops, with the pure-NumPy path beside them.

Where numba is installed, :func:`compiled` turns a function written on floats and arrays
into machine code (cached on disk, so the compile is paid once per machine); elsewhere,
or with ``HOVER_AFSMC_KERNELS=numpy`` in the environment, the same function runs as
Python.  The offline engine and the nodes call the same functions, so whichever path a
machine takes, the lockstep graph and the offline simulator compute the same bits.
:func:`compile_seconds` reports what compiling (or loading the cache) cost this process.
"""

import os
import time
from typing import Any, Callable, Dict, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

#: The environment variable that selects the path: ``numba`` (default where installed)
#: or ``numpy``.
ENV = 'HOVER_AFSMC_KERNELS'

try:    # numba is optional: the package runs, slower, without it
    import numba
except ImportError:     # pragma: no cover - depends on the install
    numba = None    # type: ignore[assignment]

#: Whether the compiled path is in use in this process.
ENABLED: bool = numba is not None and os.environ.get(ENV, 'numba').lower() != 'numpy'

_COMPILE: Dict[str, float] = {}


def compiled(fn: F) -> F:
    """Return ``fn`` compiled in nopython mode (cached), or ``fn`` itself on the NumPy path.

    The first call of each signature compiles (or loads the cache); its time is kept for
    :func:`compile_seconds`.
    """
    if not ENABLED:
        return fn
    jitted = numba.njit(cache=True, nogil=True)(fn)
    name = f'{fn.__module__}.{fn.__qualname__}'

    def first_call(*args: Any) -> Any:
        start = time.perf_counter()
        out = jitted(*args)
        _COMPILE[name] = _COMPILE.get(name, 0.0) + time.perf_counter() - start
        wrapper.fn = jitted      # type: ignore[attr-defined]
        return out

    def wrapper(*args: Any) -> Any:
        return wrapper.fn(*args)     # type: ignore[attr-defined]

    wrapper.fn = first_call      # type: ignore[attr-defined]
    wrapper.jitted = jitted      # type: ignore[attr-defined]
    wrapper.__doc__ = fn.__doc__
    wrapper.__name__ = fn.__name__
    return wrapper      # type: ignore[return-value]


def compile_seconds() -> Dict[str, float]:
    """Return the seconds each kernel's first call took in this process (compile or load)."""
    return dict(_COMPILE)


def path() -> str:
    """Return ``'numba <version>'`` or ``'numpy'``: the path in use."""
    return f'numba {numba.__version__}' if ENABLED else 'numpy'


def inline(fn: F) -> F:
    """Mark ``fn`` callable from compiled kernels too; from Python it stays ``fn`` itself.

    The arithmetic written once on floats and arrays (the plant's RK4) serves the Python
    paths unchanged and is compiled inline into the kernels that call it.
    """
    if not ENABLED:
        return fn
    from numba.extending import register_jitable  # optional: numba's part, here only
    return register_jitable(fn)
