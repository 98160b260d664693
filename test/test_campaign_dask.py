"""Campaigns on a real Dask cluster: a scheduler and two workers, processes on localhost.

The same campaign on the embedded LocalCluster and on the cluster gives the same results
sample for sample; a worker killed (SIGKILL) mid-campaign loses no completed batch, and
the campaign still finishes; a campaign process killed mid-run resumes without
recomputing what it wrote; an unreachable scheduler and a bad file are one line each.
"""

import hashlib
import os
import pathlib
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import pytest

pytest.importorskip('distributed', reason='dask distributed is not installed')

from hover_afsmc.campaign.cluster import run_campaign  # noqa: E402
from hover_afsmc.campaign.store import batch_path, read_results  # noqa: E402
from hover_afsmc.campaign.reader import read_campaign  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.dask]

BIN = pathlib.Path(sys.executable).parent
CAMPAIGN = '''
name: dask_small
scenario: normal
controllers: [afsmc, lqr]
samples: {samples}
seed: 4
duration: 1.0
traces: 4
fault: {{actuator: 2, mode: loe, effectiveness: 0.5, at: 0.5}}
vary:
  mismatch.level: {{dist: grid, values: [0.0, 0.2]}}
  mismatch.J_phi: {{dist: uniform, low: -1.0, high: 1.0}}
  mismatch.K_p: {{dist: uniform, low: -1.0, high: 1.0}}
  fault.mode: {{dist: choice, values: [loe, lip]}}
  fault.actuator: {{dist: choice, values: [1, 2, 3, 4]}}
  fault.stuck_at: {{dist: uniform, low: -0.5, high: 0.5}}
  fault.at: {{dist: uniform, low: 0.1, high: 0.9}}
'''
#: The columns compared sample for sample (every metric, the sample's values, a trace).
COLUMNS = ('index', 'controller', 'batch', 'mismatch.level', 'mismatch.J_phi', 'fault.at',
           'fault_mode', 'fault_size', 'settled_rms', 'settled_peak', 'peak_error',
           'effort_rms', 'force_peak', 'dev_rms', 'dev_peak', 'recovery',
           'healthy_settled_rms', 'diverged', 'tracks', 'healthy_tracks', 'recovered')


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _stop(proc):
    """Stop a process we started, and its children (its own session), by its id."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, each in its session."""

    def __init__(self, workers, log_dir):
        self.port = _free_port()
        self.address = f'tcp://127.0.0.1:{self.port}'
        self.log_dir = log_dir
        self.scheduler = self._start('scheduler', 'scheduler', '--host', '127.0.0.1',
                                     '--port', str(self.port), '--no-dashboard')
        self.workers = [self._start(f'worker{i}', 'worker', self.address, '--nthreads', '1',
                                    '--nworkers', '1', '--no-dashboard', '--host', '127.0.0.1')
                        for i in range(workers)]
        self._wait(workers)

    def _start(self, name, *args):
        log = open(self.log_dir / f'{name}.log', 'w')
        return subprocess.Popen([str(BIN / 'dask'), *args], stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)

    def _wait(self, n, timeout=60):
        from distributed import Client
        t0 = time.monotonic()
        with Client(self.address, timeout=30) as c:
            while len(c.nthreads()) < n:
                assert time.monotonic() - t0 < timeout, 'the workers did not connect'
                time.sleep(0.2)

    def close(self):
        for p in self.workers + [self.scheduler]:
            _stop(p)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(2, tmp_path)
    try:
        yield c
    finally:
        c.close()


def _campaign(tmp_path, samples):
    p = tmp_path / 'c.yaml'
    p.write_text(textwrap.dedent(CAMPAIGN.format(samples=samples)))
    return read_campaign(p)


def _table(out):
    return [tuple(r[k] for k in COLUMNS) + (r['trace_theta'],)
            for r in read_results(out, traces=True)]


def _same(a, b):
    """Rows equal exactly, NaN equal to NaN."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        for x, y in zip(ra, rb):
            assert x == y or (x != x and y != y), (ra[:2], x, y)


def test_the_cluster_computes_what_the_embedded_cluster_computes(tmp_path, cluster):
    camp = _campaign(tmp_path, 10)                     # 20 samples, 40 runs, batches of 4
    embedded = run_campaign(camp, str(tmp_path / 'embedded'), workers=2, batch_size=4,
                            stream=None)
    remote = run_campaign(camp, str(tmp_path / 'remote'), scheduler=cluster.address,
                          batch_size=4, stream=None)
    assert embedded.complete and remote.complete and not remote.failed
    assert remote.workers == 2 and remote.done == 5
    a, b = _table(tmp_path / 'embedded'), _table(tmp_path / 'remote')
    assert len(a) == camp.runs == 40
    _same(a, b)


def _digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_a_worker_killed_mid_campaign_loses_no_completed_batch(tmp_path, cluster):
    camp = _campaign(tmp_path, 15)                     # 30 samples, batches of 2: 15 batches
    out = tmp_path / 'killed'
    seen = {}

    def kill_when_three_are_written():
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:
            files = sorted((out / 'batches').glob('batch-*.parquet')) \
                if (out / 'batches').is_dir() else []
            if len(files) >= 3:
                seen.update({f.name: _digest(f) for f in files})
                os.killpg(cluster.workers[0].pid, signal.SIGKILL)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_when_three_are_written)
    killer.start()
    s = run_campaign(camp, str(out), scheduler=cluster.address, batch_size=2, stream=None,
                     in_flight=4)
    killer.join()
    assert cluster.workers[0].wait(timeout=10) is not None, 'the worker was not killed'
    assert seen, 'the kill did not happen mid-campaign'
    assert s.complete and not s.failed and s.done == 15
    files = sorted((out / 'batches').glob('batch-*.parquet'))
    assert [f.name for f in files] == [batch_path(out, b).name for b in range(15)]
    for name, digest in seen.items():            # written before the kill: untouched
        assert _digest(out / 'batches' / name) == digest
    rows = read_results(out)
    keys = [(r['index'], r['controller']) for r in rows]
    assert len(keys) == len(set(keys)) == camp.runs
    # And the same results as a run that lost no worker.
    ref = run_campaign(camp, str(tmp_path / 'ref'), workers=2, batch_size=2, stream=None)
    assert ref.complete
    _same(_table(out), _table(tmp_path / 'ref'))


def _cli(*args, **kw):
    return subprocess.Popen([str(BIN / 'campaign'), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def test_a_killed_campaign_resumes_and_recomputes_nothing_done(tmp_path):
    camp = _campaign(tmp_path, 10)
    out = tmp_path / 'resumed'
    p = _cli('run', camp.path, '--out', out, '--workers', '1', '--batch-size', '2',
             '--no-report')
    try:
        t0 = time.monotonic()
        while not (out / 'batches').is_dir() or \
                len(list((out / 'batches').glob('batch-*.parquet'))) < 2:
            assert p.poll() is None, p.communicate()
            assert time.monotonic() - t0 < 120
            time.sleep(0.05)
    finally:
        os.killpg(p.pid, signal.SIGKILL)         # the campaign and its cluster, at once
        p.wait(timeout=10)
    before = {f.name: (f.stat().st_mtime_ns, _digest(f))
              for f in (out / 'batches').glob('batch-*.parquet')}
    assert 2 <= len(before) < 10
    r = _cli('run', camp.path, '--out', out, '--workers', '2')
    stdout, stderr = r.communicate(timeout=300)
    assert r.returncode == 0, stderr
    assert f'{len(before)} already on disk' in stdout
    for name, (mtime, digest) in before.items():
        f = out / 'batches' / name
        assert f.stat().st_mtime_ns == mtime and _digest(f) == digest
    assert len(list((out / 'batches').glob('batch-*.parquet'))) == 10
    assert not list((out / 'batches').glob('.*.tmp'))
    assert (out / 'report' / 'report.md').is_file()
    ref = run_campaign(camp, str(tmp_path / 'ref'), workers=2, batch_size=2, stream=None)
    assert ref.complete
    _same(_table(out), _table(tmp_path / 'ref'))


def test_an_unreachable_scheduler_and_a_bad_file_are_one_line(tmp_path):
    camp = _campaign(tmp_path, 1)
    port = _free_port()
    r = _cli('run', camp.path, '--out', tmp_path / 'x', '--scheduler',
             f'tcp://127.0.0.1:{port}', '--timeout', '2')
    _, err = r.communicate(timeout=120)
    assert r.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('campaign: error: cannot reach the '
                                                   f'scheduler at tcp://127.0.0.1:{port}')
    assert not (tmp_path / 'x').exists()
    bad = tmp_path / 'bad.yaml'
    bad.write_text(pathlib.Path(camp.path).read_text().replace('mismatch.K_p', 'mismatch.Kp'))
    r = _cli('run', bad, '--out', tmp_path / 'y')
    _, err = r.communicate(timeout=120)
    assert r.returncode == 2 and len(err.strip().splitlines()) == 1
    assert "vary: mismatch.Kp: unknown parameter 'Kp'" in err
    assert not (tmp_path / 'y').exists()        # refused before any work
