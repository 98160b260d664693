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

from concurrent.futures import as_completed, ProcessPoolExecutor
import contextlib
import functools
import hashlib
import importlib.metadata
import multiprocessing
import os
import pathlib
import pickle
import tempfile
from typing import Any, Callable, Iterator, List, Optional, Sequence, Tuple, TypeVar

import hover_afsmc
from hover_afsmc.core.config import config_dir

#: Bumped when the layout of what is cached changes.
CACHE_FORMAT = 1
#: The package's files (globs under hover_afsmc/) whose code computes what is cached.
COMPUTING = ('core/**/*.py', 'analysis/matrix.py', 'analysis/rigs.py', 'analysis/cache.py',
             'analysis/linear_table.py', 'analysis/any_controller.py')

_T = TypeVar('_T')
#: A job of :meth:`Cache.get_all`: name, description, a module-level function, its arguments
#: and what to say when it is computed.
Job = Tuple[str, Any, Callable[..., Any], Tuple[Any, ...], str]


def available_cpus() -> int:
    """Return the number of CPUs this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:      # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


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


#: The BLAS of each worker process on one thread, unless the environment says otherwise:
#: the processes are the parallelism, and BLAS threads in each only contend for the cores.
WORKER_THREADS = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """Set :data:`WORKER_THREADS` to 1 where unset, while the workers start (they inherit it)."""
    unset = [k for k in WORKER_THREADS if k not in os.environ]
    os.environ.update({k: '1' for k in unset})
    try:
        yield
    finally:
        for k in unset:
            os.environ.pop(k, None)


def kill_workers() -> None:
    """Kill this process's worker processes: a pool stopped without waiting for its queue."""
    for child in multiprocessing.active_children():
        child.kill()


class Cache:
    """Results of offline jobs on disk, one pickle per job and key.

    Parameters
    ----------
    directory : path or None
        Where the results go; None disables the cache (every job is computed).
    workers : int
        Processes on which :meth:`get_all` computes the jobs it has not cached (1: this
        process, the default).

    """

    def __init__(self, directory: Optional[pathlib.Path] = None, workers: int = 1) -> None:
        self.directory = pathlib.Path(directory) if directory is not None else None
        #: Processes :meth:`get_all` computes the missing jobs on (1: this process).
        self.workers = max(1, int(workers))
        self.hits = 0
        self.misses = 0

    def key(self, name: str, spec: Any) -> str:
        """Return the key of job ``name`` with description ``spec`` (its ``repr``)."""
        return hashlib.sha256(f'{code_key()}\n{name}\n{spec!r}'.encode()).hexdigest()

    def get(self, name: str, spec: Any, compute: Callable[[], _T]) -> _T:
        """Return the cached result of job ``name``, or compute it (and store it)."""
        path = self._path(name, spec)
        found, value = self._load(path)
        if found:
            return value
        self.misses += 1
        value = compute()
        self._store(path, value)
        return value

    def get_all(self, jobs: Sequence[Job],
                progress: Optional[Callable[[str], None]] = None) -> List[Any]:
        """Return each job's result, computing the ones not cached on :attr:`workers` processes.

        A job is (name, description, function, arguments, label): its result is
        ``function(*arguments)``, cached as :meth:`get` caches ``name`` and the description;
        ``progress`` is told the label of each job computed: as it starts on one process,
        as it ends (with the count done) on several.  The results are those of the
        jobs run one after another, in the order given.
        """
        out: List[Any] = [None] * len(jobs)
        todo: List[int] = []
        paths = [self._path(job[0], job[1]) for job in jobs]
        for i, path in enumerate(paths):
            found, out[i] = self._load(path)
            if not found:
                todo.append(i)
        self.misses += len(todo)
        workers = min(self.workers, len(todo))
        say = progress or (lambda m: None)
        if workers <= 1:
            for i in todo:
                say(jobs[i][4])
                out[i] = jobs[i][2](*jobs[i][3])
                self._store(paths[i], out[i])
            return out
        # spawn: a fresh interpreter per worker, safe beside the threads of a ROS context.
        ctx = multiprocessing.get_context('spawn')
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            with _worker_environment():      # a submit starts a worker while one is due
                futures = {pool.submit(jobs[i][2], *jobs[i][3]): i for i in todo}
            # Said as each one ends (not as it is queued), and kept at once.
            for done, future in enumerate(as_completed(futures), 1):
                i = futures[future]
                out[i] = future.result()
                self._store(paths[i], out[i])
                say(f'{jobs[i][4]}: done, {done} of {len(todo)} (on {workers} processes)')
        return out

    def _path(self, name: str, spec: Any) -> Optional[pathlib.Path]:
        """Return the file of job ``name`` with description ``spec``; None without a cache."""
        if self.directory is None:
            return None
        return self.directory / f'{name}-{self.key(name, spec)[:20]}.pkl'

    def _load(self, path: Optional[pathlib.Path]) -> Tuple[bool, Any]:
        """Return (True, the stored result) or (False, None)."""
        if path is None or not path.is_file():
            return False, None
        try:
            with open(path, 'rb') as fh:
                value = pickle.load(fh)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError):
            return False, None           # a damaged or stale file: compute it again
        self.hits += 1
        return True, value

    def _store(self, path: Optional[pathlib.Path], value: Any) -> None:
        """Store a result (nothing without a cache; a read-only cache is left alone)."""
        if path is None or self.directory is None:
            return
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.directory, suffix='.tmp')
        except OSError:
            return                   # a read-only cache: the result is still returned
        try:
            with os.fdopen(fd, 'wb') as fh:
                pickle.dump(value, fh, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except OSError:
            pass                     # a full disk: the result is still returned
        finally:                     # written and renamed, or failed or stopped halfway
            with contextlib.suppress(OSError):
                os.unlink(tmp)
