"""Campaign speed: Dask's embedded cluster against a process pool, and projected wall times.

Prints, side by side in one run, the runs per second per core of the same batches of
campaign samples (AFSMC, 2 s runs, parameter mismatch, no fault: one run per sample)
computed by

- ``dask``: ``campaign run``'s engine on an embedded LocalCluster (one process per core,
  one thread each), results streamed to Parquet files as batches complete;
- ``pool``: a ``ProcessPoolExecutor`` mapping the same ``run_batch`` over the same batches,
  results kept in memory (the fault sweep's engine),

at 10, 100 and 1000 runs per task, alternately, and the overhead of Dask against the pool.
Then the shipped campaign's own cost (30 s runs, both controllers and the healthy twins)
on one core, and the wall time it projects for 10^5 and 10^6 runs.
"""

import os

# The LocalCluster's workers run with one BLAS thread (distributed's pre-spawn
# environment); the pool's processes get the same, before numpy is imported.
for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

import argparse  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402

from hover_afsmc.campaign.cluster import connect, run_campaign  # noqa: E402
from hover_afsmc.campaign.sampling import batches  # noqa: E402
from hover_afsmc.campaign.reader import read_campaign  # noqa: E402
from hover_afsmc.campaign.runner import run_batch  # noqa: E402

BENCH = '''
name: bench
scenario: normal
controllers: [afsmc]
samples: {samples}
seed: 1
duration: {duration}
traces: 0
vary:
  mismatch.J_phi: {{dist: uniform, low: -0.2, high: 0.2}}
  mismatch.J_theta: {{dist: uniform, low: -0.2, high: 0.2}}
  mismatch.K_p: {{dist: uniform, low: -0.2, high: 0.2}}
'''


def _job(args):
    camp, indices = args
    t0 = time.perf_counter()
    rows = run_batch(camp, indices)
    return len(rows), time.perf_counter() - t0


def _pool(pool, camp, size):
    """Return (runs, wall s, s computing in the tasks) of the process pool."""
    t0 = time.perf_counter()
    out = list(pool.map(_job, [(camp, list(r)) for r in batches(camp, size)]))
    return sum(n for n, _ in out), time.perf_counter() - t0, sum(c for _, c in out)


def _dask(client, camp, size, tmp):
    """Return (runs, wall s, s computing in the tasks) of campaign run on the cluster."""
    from distributed import get_task_stream
    out = tempfile.mkdtemp(dir=tmp)
    with get_task_stream(client) as ts:
        t0 = time.perf_counter()
        s = run_campaign(camp, out, batch_size=size, stream=None, client=client)
        wall = time.perf_counter() - t0
    assert s.complete and not s.failed, s.failed
    busy = sum(ss['stop'] - ss['start'] for task in ts.data
               for ss in task['startstops'] if ss['action'] == 'compute')
    return s.runs, wall, busy


def main():
    """Print the tables."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration', type=float, default=2.0, help='s per run in the table')
    p.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    p.add_argument('--repeat', type=int, default=2, help='alternations of the two engines')
    p.add_argument('--skip-projection', action='store_true')
    args = p.parse_args()
    cores = args.workers
    print(f'# campaign engines, {platform.machine()}, {os.cpu_count()} cores, '
          f'{cores} workers of 1 thread each, {time.strftime("%Y-%m-%d")}; AFSMC runs of '
          f'{args.duration:g} s (one run per sample), best of {args.repeat} alternations')
    t0 = time.perf_counter()
    client, cluster = connect(workers=cores)      # the campaign's own embedded cluster
    start_dask = time.perf_counter() - t0
    t0 = time.perf_counter()
    pool = ProcessPoolExecutor(max_workers=cores)
    list(pool.map(int, range(cores)))
    start_pool = time.perf_counter() - t0
    # Warm both up (imports, first allocations): one small batch in every process.
    warm = read_campaign(_write(tempfile.gettempdir(), BENCH.format(samples=2, duration=0.1)))
    client.run(_job, (warm, [0, 1]))
    list(pool.map(_job, [(warm, [0, 1])] * (4 * cores)))
    print(f'start-up: LocalCluster {start_dask:.1f} s, process pool {start_pool:.1f} s '
          '(not in the rates below; both warmed up with a small batch in every process)')
    print("busy: the share of the workers' time spent inside run_batch (the rest is the "
          'engine: scheduling, transfers, idle)')
    print(f'{"runs/task":>9s} {"runs":>6s} {"dask runs/s/core":>17s} '
          f'{"pool runs/s/core":>17s} {"dask / pool":>11s} {"overhead":>9s} '
          f'{"dask busy":>10s} {"pool busy":>10s}')
    with tempfile.TemporaryDirectory() as tmp:
        for size, total in ((10, 200), (100, 800), (1000, 2000)):
            camp = read_campaign(_write(tmp, BENCH.format(samples=total,
                                                          duration=args.duration)))
            best = {'dask': (0.0, 0.0), 'pool': (0.0, 0.0)}
            for _ in range(args.repeat):
                for engine in ('dask', 'pool'):
                    n, wall, busy = (_dask(client, camp, size, tmp) if engine == 'dask'
                                     else _pool(pool, camp, size))
                    best[engine] = max(best[engine], (n / wall / cores, busy / wall / cores))
            ratio = best['dask'][0] / best['pool'][0]
            print(f'{size:9d} {total:6d} {best["dask"][0]:17.2f} {best["pool"][0]:17.2f} '
                  f'{ratio:11.3f} {100 * (1 - ratio):8.1f}% {100 * best["dask"][1]:9.1f}% '
                  f'{100 * best["pool"][1]:9.1f}%')
    pool.shutdown()
    client.close()
    cluster.close()
    if args.skip_projection:
        return
    camp = read_campaign('parameter_mismatch')
    n = 50
    t0 = time.perf_counter()
    rows = run_batch(camp, range(n))
    wall = time.perf_counter() - t0
    rate = len(rows) / wall
    print(f'\nthe shipped campaign parameter_mismatch on one core: {len(rows)} runs of '
          f'{camp.base.sim.duration:g} s ({n} samples x {len(camp.controllers)} controllers, '
          f'each faulty run with its healthy twin) in {wall:.1f} s: {rate:.2f} runs/s/core')
    print(f'{"runs":>9s} {"core-hours":>11s} {"wall, 2 cores":>14s} {"wall, 64 cores":>15s}')
    for total in (camp.runs, 10 ** 5, 10 ** 6):
        core_s = total / rate
        print(f'{total:9d} {core_s / 3600:11.2f} {_hours(core_s / 2):>14s} '
              f'{_hours(core_s / 64):>15s}')


def _hours(seconds):
    if seconds < 3600:
        return f'{seconds / 60:.1f} min'
    return f'{seconds / 3600:.1f} h'


def _write(tmp, text):
    path = os.path.join(tmp, f'bench-{time.monotonic_ns()}.yaml')
    with open(path, 'w') as fh:
        fh.write(textwrap.dedent(text))
    return path


if __name__ == '__main__':
    main()
