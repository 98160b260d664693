"""A campaign's results on disk: one Parquet file per batch, written atomically.

An output directory holds::

    campaign.yaml        the campaign file as it was run (its text)
    manifest.json        what the directory holds: the campaign's sha256, seed, samples,
                         batch size and number of batches (a resume must agree)
    provenance.json      commit, package versions, numpy's BLAS, platform, campaign, seed
    batches/batch-000000.parquet ...   one per batch: a row per (sample, controller)

A batch file is written to a temporary name and renamed, so a file under its final name
is complete: a campaign that is stopped or killed resumes by skipping every batch whose
file exists (and reads), recomputing nothing that is done.
"""

from dataclasses import dataclass
import datetime
import functools
from importlib.metadata import PackageNotFoundError, version
import json
import os
import pathlib
import platform
import sys
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Set

from hover_afsmc.analysis.provenance import blas_build
from hover_afsmc.campaign.runner import METRICS
from hover_afsmc.campaign.spec import Campaign, RIG_NUMERIC
from hover_afsmc.core._types import StrPath
from hover_afsmc.revision import source_revision, uncommitted_changes

BATCH_DIR = 'batches'
MANIFEST = 'manifest.json'
PROVENANCE = 'provenance.json'
CAMPAIGN_COPY = 'campaign.yaml'
#: The key of a batch file's schema metadata (JSON: campaign sha256, seed, batch).
META_KEY = b'hover_afsmc.campaign'
TRACES = ('trace_phi', 'trace_theta', 'trace_psi', 'trace_dev')
#: Packages whose versions the provenance records.
PACKAGES = ('hover_afsmc', 'numpy', 'scipy', 'dask', 'distributed', 'pyarrow', 'matplotlib',
            'PyYAML')


class StoreError(ValueError):
    """An output directory cannot take this campaign; the message is one line."""


def batch_path(out: StrPath, batch: int) -> pathlib.Path:
    """Return the file of batch ``batch`` in the output directory ``out``."""
    return pathlib.Path(out) / BATCH_DIR / f'batch-{batch:06d}.parquet'


def _schema(camp: Campaign) -> Any:
    import pyarrow as pa  # heavy: the campaign store only
    cols: List[Any] = [('index', pa.int64()), ('cell', pa.int64()), ('batch', pa.int64()),
                       ('controller', pa.string())]
    for q in camp.quantities:
        if q.field == 'mode':
            t = pa.string()
        elif (q.field == 'actuator' and q.space == 'fault') or (
                q.space in ('plant', 'rig') and RIG_NUMERIC.get(q.field) is int):
            t = pa.int64()
        else:
            t = pa.float64()
        cols.append((q.name, t))
    cols += [('fault_mode', pa.string()), ('fault_actuator', pa.int64()),
             ('fault_size', pa.float64()), ('fault_at', pa.float64()),
             ('onset_in_transient', pa.bool_()), ('mismatch', pa.float64())]
    for m in METRICS:
        cols.append((m, pa.bool_() if m in ('diverged', 'healthy_diverged', 'tracks',
                                            'healthy_tracks', 'recovered') else pa.float64()))
    cols += [(t, pa.list_(pa.float32())) for t in TRACES]
    return pa.schema(cols)


@functools.lru_cache(maxsize=1)
def worker_provenance() -> Dict[str, Any]:
    """Return what computed a batch: host, platform, Python, numpy's BLAS, the versions.

    Computed once per process (a worker's), and stored in each batch file it computed.
    """
    return {'host': platform.node(), 'platform': platform.platform(),
            'python': platform.python_version(), 'blas': blas_build(),
            'packages': versions(('hover_afsmc', 'numpy', 'scipy', 'dask', 'distributed'))}


def write_batch(out: StrPath, camp: Campaign, batch: int, rows: Sequence[Mapping[str, Any]],
                computed_by: Optional[Mapping[str, Any]] = None) -> pathlib.Path:
    """Write one batch's rows to its Parquet file, atomically; return the file.

    The file's schema metadata holds the campaign's sha256, its seed, the batch id, the
    commit, and what computed it (``computed_by``: :func:`worker_provenance` of the worker;
    default this process's).
    """
    import pyarrow as pa  # heavy: the campaign store only
    import pyarrow.parquet as pq  # heavy: the campaign store only
    schema = _schema(camp)
    meta = {'sha256': camp.sha256, 'seed': camp.seed, 'batch': batch, 'commit': commit(),
            'indices': [int(rows[0]['index']), int(rows[-1]['index'])] if rows else [],
            'computed_by': dict(computed_by or worker_provenance())}
    schema = schema.with_metadata({META_KEY: json.dumps(meta).encode()})
    data = [{**r, 'batch': batch} for r in rows]
    table = pa.Table.from_pylist(data, schema=schema)
    final = batch_path(out, batch)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f'.{final.name}.{os.getpid()}.tmp')
    pq.write_table(table, tmp)
    with open(tmp, 'rb') as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    return final


def remove_stale(out: StrPath) -> int:
    """Remove the temporary batch files of writers that are gone; return how many.

    A run killed while it wrote a batch leaves ``.batch-NNNNNN.parquet.<pid>.tmp``; the
    batch is computed again on resume, and its leftover would stay beside it.  A file
    whose writer still runs (another run on the same folder) is left alone.
    """
    folder = pathlib.Path(out) / BATCH_DIR
    removed = 0
    for p in folder.glob('.batch-*.parquet.*.tmp') if folder.is_dir() else ():
        try:
            os.kill(int(p.name.rsplit('.', 2)[-2]), 0)
            continue                       # its writer runs
        except ProcessLookupError:
            pass
        except (ValueError, PermissionError, OverflowError):
            continue                       # not ours to judge
        p.unlink(missing_ok=True)
        removed += 1
    return removed


def batch_complete(path: pathlib.Path, sha256: str) -> bool:
    """Tell whether a batch file is complete and belongs to the campaign ``sha256``."""
    import pyarrow.parquet as pq  # heavy: the campaign store only
    try:
        md = pq.read_schema(path).metadata or {}
        return bool(json.loads(md[META_KEY]).get('sha256') == sha256)
    except (OSError, KeyError, ValueError, TypeError):    # unreadable, or not ours
        return False


def done_batches(out: StrPath, camp: Campaign) -> Set[int]:
    """Return the ids of the batches whose files are complete (a resume skips them)."""
    folder = pathlib.Path(out) / BATCH_DIR
    done: Set[int] = set()
    if not folder.is_dir():
        return done
    for p in folder.glob('batch-*.parquet'):
        try:
            bid = int(p.stem.split('-')[1])
        except (IndexError, ValueError):
            continue
        if batch_complete(p, camp.sha256):
            done.add(bid)
    return done


@dataclass(frozen=True)
class Manifest:
    """What an output directory holds (``manifest.json``)."""

    name: str
    sha256: str
    seed: int
    samples: int
    controllers: List[str]
    batch_size: int
    batches: int
    campaign_file: str
    created: str

    def as_dict(self) -> Dict[str, Any]:
        """Return the manifest as plain data."""
        return dict(self.__dict__)


def read_manifest(out: StrPath) -> Optional[Manifest]:
    """Return the directory's manifest, or None if it has none."""
    p = pathlib.Path(out) / MANIFEST
    if not p.is_file():
        return None
    try:
        return Manifest(**json.loads(p.read_text()))
    except (ValueError, TypeError) as exc:
        raise StoreError(f'{p}: not a campaign manifest ({exc})') from None


def check(out: StrPath, camp: Campaign, batch_size: Optional[int]) -> Optional[Manifest]:
    """Check that ``out`` can take ``camp`` (new, or its own results); write nothing.

    Raises
    ------
    StoreError
        The directory holds another campaign, or another batch size.

    """
    out = pathlib.Path(out)
    old = read_manifest(out)
    if old is not None:
        if old.sha256 != camp.sha256:
            raise StoreError(f'{out} holds the results of another campaign ({old.name}, '
                             f'{old.campaign_file}); give another --out to start anew')
        if batch_size is not None and batch_size != old.batch_size:
            raise StoreError(f'{out} was run with --batch-size {old.batch_size}; a resume '
                             f'keeps it (got {batch_size})')
    elif batch_size is not None and batch_size < 1:
        raise StoreError(f'--batch-size must be >= 1, got {batch_size}')
    return old


def prepare(out: StrPath, camp: Campaign, batch_size: Optional[int]) -> Manifest:
    """Make (or check, to resume) the output directory for ``camp``; return its manifest.

    A new directory gets the campaign's text, its manifest and its provenance.  A
    directory that already holds results must hold this campaign (the same text and
    seed) at the same batch size (None takes the recorded one).

    Raises
    ------
    StoreError
        The directory holds another campaign, or another batch size.

    """
    out = pathlib.Path(out)
    old = check(out, camp, batch_size)
    if old is not None:
        return old
    size = batch_size if batch_size is not None else 100
    out.mkdir(parents=True, exist_ok=True)
    m = Manifest(name=camp.name, sha256=camp.sha256, seed=camp.seed, samples=camp.size,
                 controllers=list(camp.controllers), batch_size=size,
                 batches=-(-camp.size // size), campaign_file=camp.path,
                 created=datetime.datetime.now().astimezone().isoformat(timespec='seconds'))
    (out / CAMPAIGN_COPY).write_text(camp.text)
    (out / PROVENANCE).write_text(json.dumps(provenance(camp), indent=1) + '\n')
    (out / MANIFEST).write_text(json.dumps(m.as_dict(), indent=1) + '\n')
    return m


@functools.lru_cache(maxsize=1)
def commit() -> str:
    """Return the git commit of the package source ('' outside a checkout), asked once."""
    return source_revision()


def batch_meta(path: StrPath) -> Dict[str, Any]:
    """Return the metadata a batch file was written with (:func:`write_batch`)."""
    import pyarrow.parquet as pq  # heavy: the campaign store only
    md = pq.read_schema(path).metadata or {}
    return dict(json.loads(md[META_KEY])) if META_KEY in md else {}


def versions(names: Iterable[str] = PACKAGES) -> Dict[str, str]:
    """Return the installed version of each package ('' if absent)."""
    out = {}
    for n in names:
        try:
            out[n] = version(n.replace('_', '-')) if n == 'hover_afsmc' else version(n)
        except PackageNotFoundError:
            out[n] = ''
    return out


def provenance(camp: Campaign) -> Dict[str, Any]:
    """Return what a result must record to be reproduced: code, packages, machine, input."""
    return {
        'commit': commit(), 'dirty': uncommitted_changes(),
        'packages': versions(), 'blas': blas_build(),
        'platform': {'system': platform.platform(), 'machine': platform.machine(),
                     'python': platform.python_version(), 'cpus': os.cpu_count(),
                     'executable': sys.executable},
        'campaign': {'name': camp.name, 'file': camp.path, 'sha256': camp.sha256,
                     'seed': camp.seed, 'samples': camp.size, 'text': camp.text},
        'created': datetime.datetime.now().astimezone().isoformat(timespec='seconds'),
    }


def read_results(out: StrPath, traces: bool = False) -> List[Dict[str, Any]]:
    """Return every row of the directory's complete batch files, by (index, controller).

    Parameters
    ----------
    out : path
    traces : bool
        Keep the trace columns (lists); without, they are left out (less memory).

    """
    import pyarrow.parquet as pq  # heavy: the campaign store only
    folder = pathlib.Path(out) / BATCH_DIR
    rows: List[Dict[str, Any]] = []
    for p in sorted(folder.glob('batch-*.parquet')):
        table = pq.read_table(p)
        if not traces:
            table = table.drop_columns([c for c in TRACES if c in table.column_names])
        rows.extend(table.to_pylist())
    rows.sort(key=lambda r: (r['index'], r['controller']))
    return rows
