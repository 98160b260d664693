"""A cache of the report's offline parts, keyed by everything they are computed from.

The offline parts of the report (the interpretation matrix, the runs on the hardware rig,
the sensitivity sweeps, the perturbation checks, the loop margins) depend only on the code
that computes them (:data:`COMPUTING`: the core, the matrix, the rig cases and the linear
tables), the configuration files, NumPy and SciPy, and the job's own description.
:class:`Cache` stores each job's result under a key made of all of them, so a report made
again with nothing changed reuses what was computed, and any change of that code or
configuration computes it anew.  The key hashes the files' contents, not a git revision:
an uncommitted change counts too.  The verdicts and tables are made from the cached rows
each time.
"""

import functools
import hashlib
import importlib.metadata
import os
import pathlib
import pickle
import tempfile
from typing import Any, Callable, Optional, TypeVar

import hover_afsmc
from hover_afsmc.core.config import config_dir

#: Bumped when the layout of what is cached changes.
CACHE_FORMAT = 1
#: The package's files (globs under hover_afsmc/) whose code computes what is cached.
COMPUTING = ('core/**/*.py', 'analysis/matrix.py', 'analysis/rigs.py', 'analysis/cache.py',
             'analysis/linear_table.py', 'analysis/any_controller.py')

_T = TypeVar('_T')


def default_dir() -> pathlib.Path:
    """Return ``$XDG_CACHE_HOME/hover_afsmc/offline`` (``~/.cache/hover_afsmc/offline``)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return pathlib.Path(base) / 'hover_afsmc' / 'offline'


@functools.lru_cache(maxsize=1)
def code_key() -> str:
    """Return a hash of the computing code (:data:`COMPUTING`), the configuration, NumPy, SciPy."""
    h = hashlib.sha256(f'format {CACHE_FORMAT}\n'.encode())
    pkg = pathlib.Path(hover_afsmc.__file__).resolve().parent
    cfg = config_dir()
    files = sorted({f for g in COMPUTING for f in pkg.glob(g)})
    for f in files:
        h.update(f'{f.relative_to(pkg)}\n'.encode())
        h.update(f.read_bytes())
    for f in sorted(cfg.rglob('*.yaml')):
        h.update(f'config/{f.relative_to(cfg)}\n'.encode())
        h.update(f.read_bytes())
    for dist in ('numpy', 'scipy'):
        try:
            h.update(f'{dist} {importlib.metadata.version(dist)}\n'.encode())
        except importlib.metadata.PackageNotFoundError:
            pass
    return h.hexdigest()


class Cache:
    """Results of offline jobs on disk, one pickle per job and key.

    Parameters
    ----------
    directory : path or None
        Where the results go; None disables the cache (every job is computed).

    """

    def __init__(self, directory: Optional[pathlib.Path] = None) -> None:
        self.directory = pathlib.Path(directory) if directory is not None else None
        self.hits = 0
        self.misses = 0

    def key(self, name: str, spec: Any) -> str:
        """Return the key of job ``name`` with description ``spec`` (its ``repr``)."""
        return hashlib.sha256(f'{code_key()}\n{name}\n{spec!r}'.encode()).hexdigest()

    def get(self, name: str, spec: Any, compute: Callable[[], _T]) -> _T:
        """Return the cached result of job ``name``, or compute it (and store it)."""
        if self.directory is None:
            self.misses += 1
            return compute()
        path = self.directory / f'{name}-{self.key(name, spec)[:20]}.pkl'
        if path.is_file():
            try:
                with open(path, 'rb') as fh:
                    value: _T = pickle.load(fh)
                self.hits += 1
                return value
            except (OSError, pickle.UnpicklingError, EOFError, AttributeError):
                pass                 # a damaged or stale file: compute it again
        self.misses += 1
        value = compute()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.directory, suffix='.tmp')
            with os.fdopen(fd, 'wb') as fh:
                pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except OSError:
            pass                     # a read-only cache: the result is still returned
        return value
