"""Run a campaign on Dask distributed: an embedded LocalCluster, or a cluster's scheduler.

Each task is one batch of samples for the batched simulator
(:func:`hover_afsmc.campaign.runner.run_batch`, a plain function: this module is the only
one that knows Dask).  Tasks are submitted with ``pure=False``, at most a few per worker
thread at a time; as each completes, the client writes its rows to the output directory
(:mod:`hover_afsmc.campaign.store`), so the workers need no shared disk, and a
campaign stopped or killed resumes where it stopped.  A worker that dies takes its running
task with it; the scheduler runs that task again elsewhere, and a batch that was written
is never run again.
"""

from dataclasses import dataclass, field
import logging
import math
import os
import sys
import time
from typing import Any, Dict, List, Optional, TextIO, Tuple

from hover_afsmc.campaign.runner import run_batch
from hover_afsmc.campaign.sampling import batches
from hover_afsmc.campaign.spec import Campaign
from hover_afsmc.campaign.store import check, done_batches, prepare, remove_stale
from hover_afsmc.campaign.store import worker_provenance
from hover_afsmc.campaign.store import write_batch
from hover_afsmc.core.controllers import ControllerFault


class SchedulerError(RuntimeError):
    """The scheduler cannot be reached; the message is one line."""


@dataclass
class Summary:
    """What a run did.

    Attributes
    ----------
    batches : int
        In the campaign.
    skipped : int
        Already on disk at the start (a resume).
    done : int
        Computed and written by this run.
    failed : list of (int, str)
        Batch id and one line on why.
    fault : str
        What a controller did that stopped the campaign (the first
        :class:`~hover_afsmc.core.controllers.ControllerFault`), '' if none did.
    wall : float
        s from the first submission to the last result.
    runs : int
        Runs (samples x controllers) computed by this run.
    workers, threads : int
        Of the cluster.

    """

    batches: int
    skipped: int = 0
    done: int = 0
    failed: List[Tuple[int, str]] = field(default_factory=list)
    fault: str = ''
    wall: float = 0.0
    runs: int = 0
    workers: int = 0
    threads: int = 0

    @property
    def complete(self) -> bool:
        """Tell whether every batch of the campaign is on disk."""
        return self.skipped + self.done == self.batches


def _task(camp: Campaign, batch: int, indices: List[int]
          ) -> Tuple[int, Optional[List[Dict[str, Any]]], Dict[str, Any]]:
    """Run one batch on a worker: its id, its rows, and what computed them.

    A controller that misbehaves is returned, not raised: no rows and ``{'fault': what it
    did}``, so that the worker logs no traceback and the campaign stops in one line.
    """
    try:
        return batch, run_batch(camp, indices), worker_provenance()
    except ControllerFault as exc:
        return batch, None, {'fault': str(exc)}


class Progress:
    """A progress line: batches done, running and failed, samples, rate and time left.

    On a terminal the line is redrawn in place; elsewhere a plain line is printed at most
    every ``every`` seconds, and at the end.
    """

    def __init__(self, total: int, skipped: int, runs_per_batch: float,
                 stream: Optional[TextIO] = None, every: float = 5.0) -> None:
        self.total = total
        self.skipped = skipped
        self.runs_per_batch = runs_per_batch
        self.stream = stream
        self.tty = bool(stream is not None and getattr(stream, 'isatty', lambda: False)())
        self.every = 0.2 if self.tty else every
        self.t0 = time.monotonic()
        self._last = -math.inf
        self._shown: Tuple[int, int] = (-1, -1)

    def line(self, done: int, running: int, failed: int) -> str:
        """Return the progress line for ``done`` batches of this run."""
        el = time.monotonic() - self.t0
        have = self.skipped + done
        left = self.total - have - failed
        rate = done * self.runs_per_batch / el if el > 0 else 0.0
        eta = '?' if done == 0 else _hms(el / done * left)
        return (f'campaign: {have}/{self.total} batches done ({100.0 * have / self.total:.0f} '
                f'%), {running} running, {failed} failed; {rate:.1f} runs/s; ETA {eta}')

    def update(self, done: int, running: int, failed: int, final: bool = False) -> None:
        """Show the line if it is due (always when ``final``)."""
        if self.stream is None:
            return
        now = time.monotonic()
        if not final and now - self._last < self.every:
            return
        self._last = now
        text = self.line(done, running, failed)
        if final and not self.tty and (done, failed) == self._shown:
            return                       # the last line printed said it already
        self._shown = (done, failed)
        if self.tty:
            self.stream.write('\r' + text + '\x1b[K' + ('\n' if final else ''))
        else:
            self.stream.write(text + '\n')
        self.stream.flush()


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    return f'{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}'


#: How often a batch lost with a dying worker (not failed: its task never raised) is
#: submitted again before the campaign reports it as failed.
LOST_RETRIES = 3

#: Dask settings of the embedded cluster's workers, for batches that only compute.
#: distributed's defaults set ``MALLOC_TRIM_THRESHOLD_`` in each worker (which also turns
#: off glibc's adaptive mmap threshold, so NumPy's arrays are mapped and unmapped again)
#: and sample every worker's stack every 10 ms; together they made a batch 30-45 % slower
#: than in a process pool (docs/campaigns.md, bench/bench_campaign.py).
WORKER_CONFIG: Dict[str, Any] = {
    'distributed.nanny.pre-spawn-environ': {'OMP_NUM_THREADS': 1, 'MKL_NUM_THREADS': 1,
                                            'OPENBLAS_NUM_THREADS': 1},
    'distributed.worker.profile.enabled': False,
}


def connect(scheduler: Optional[str] = None, workers: Optional[int] = None,
            timeout: float = 10.0) -> Tuple[Any, Any]:
    """Return (client, cluster or None): a LocalCluster of ``workers`` processes, or a scheduler.

    Raises
    ------
    SchedulerError
        The scheduler at ``scheduler`` does not answer within ``timeout`` s (one line).

    """
    from distributed import Client, LocalCluster  # heavy: dask, the campaign tool only
    if scheduler:
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SchedulerError(f'cannot reach the scheduler at {scheduler}: {msg}') from None
    import dask  # heavy: the campaign tool only
    n = workers or os.cpu_count() or 1
    # Read by each nanny when it starts: the workers of this cluster keep these settings.
    with dask.config.set(WORKER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=':0', silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _why(future: Any) -> str:
    try:
        exc = future.exception(timeout=5)
    except Exception as e:    # noqa: B902 - the reason is only reported
        exc = e
    text = str(exc).strip().splitlines()
    return f'{type(exc).__name__}: {text[0] if text else ""}'.rstrip(': ')


def run_campaign(camp: Campaign, out: str, scheduler: Optional[str] = None,
                 workers: Optional[int] = None, batch_size: Optional[int] = None,
                 stream: Optional[TextIO] = sys.stderr, timeout: float = 10.0,
                 in_flight: Optional[int] = None, client: Any = None) -> Summary:
    """Run every batch of ``camp`` not yet in ``out``, writing each as it completes.

    Parameters
    ----------
    camp : Campaign
    out : str
        The output directory (made, or resumed).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running scheduler; default an embedded LocalCluster.
    workers : int, optional
        Worker processes of the LocalCluster (one thread each); default one per core.
    batch_size : int, optional
        Samples per task (default 100; a resume keeps the recorded one).
    stream : file, optional
        Where the progress goes (None: nowhere).
    timeout : float
        s to wait for the scheduler.
    in_flight : int, optional
        Tasks submitted at a time (default twice the worker threads, at least 4).
    client : distributed.Client, optional
        Use this client (tests, benchmarks); it is left open.

    Raises
    ------
    SchedulerError
        The scheduler cannot be reached.
    StoreError
        The output directory holds another campaign.

    """
    check(out, camp, batch_size)          # before anything starts: another campaign there?
    own = client is None
    cluster = None
    if own:
        client, cluster = connect(scheduler, workers, timeout)
    try:
        manifest = prepare(out, camp, batch_size)
        ranges = batches(camp, manifest.batch_size)
        done_before = done_batches(out, camp)
        remove_stale(out)
        todo = [b for b in range(len(ranges)) if b not in done_before]
        summary = Summary(batches=len(ranges), skipped=len(done_before))
        if not todo:
            return summary
        from distributed import as_completed  # heavy: dask, the campaign tool only
        threads = sum(client.nthreads().values())
        summary.workers, summary.threads = len(client.nthreads()), threads
        window = in_flight or max(2 * threads, 4)
        runs_per_batch = manifest.batch_size * len(camp.controllers)
        progress = Progress(len(ranges), len(done_before), runs_per_batch, stream)
        pending = iter(todo)
        batch_of: Dict[str, int] = {}
        ac = as_completed()
        t0 = time.monotonic()

        def submit() -> None:
            if summary.fault:        # the same controller would fail every batch left
                return
            b = next(pending, None)
            if b is not None:
                f = client.submit(_task, camp, b, list(ranges[b]), pure=False)
                batch_of[f.key] = b
                ac.add(f)

        for _ in range(window):
            submit()
        running = 0
        last_poll = -math.inf
        retried: Dict[int, int] = {}
        for fut in ac:
            b = batch_of.pop(fut.key)
            if fut.status == 'finished':
                bid, rows, who = fut.result()
                if rows is None:
                    summary.fault = summary.fault or who['fault']
                    summary.failed.append((b, who['fault']))
                else:
                    write_batch(out, camp, bid, rows, who)
                    summary.done += 1
                    summary.runs += len(rows)
            elif fut.status != 'error' and retried.get(b, 0) < LOST_RETRIES:
                # Lost with a worker that died holding it (done but not yet fetched, or
                # cancelled): the batch is computed again, in the same slot of the window.
                retried[b] = retried.get(b, 0) + 1
                fut.release()
                again = client.submit(_task, camp, b, list(ranges[b]), pure=False)
                batch_of[again.key] = b
                ac.add(again)
                continue
            else:
                summary.failed.append((b, _why(fut) if fut.status == 'error'
                                       else f'lost {LOST_RETRIES + 1} times ({fut.status})'))
            fut.release()
            submit()
            now = time.monotonic()
            if now - last_poll > 1.0:       # one call to the scheduler per second at most
                last_poll = now
                proc = client.processing()
                # Assigned to a worker: executing, or next in its queue (a worker
                # holds up to ~1.1 tasks per thread); at most one per thread runs.
                running = min(threads, sum(1 for keys in proc.values() for k in keys
                                           if k in batch_of))
            progress.update(summary.done, running, len(summary.failed))
        summary.wall = time.monotonic() - t0
        progress.update(summary.done, 0, len(summary.failed), final=True)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return summary
