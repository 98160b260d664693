"""The report: sections in order, the matrix helpers on a small batch."""

from dataclasses import replace

import pytest

from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis.claims import CLAIM_BY_KEY
from hover_afsmc.analysis.report import compare, flip_conditions, matrix_table
from hover_afsmc.core.simulator import simulate


class _Run:
    def __init__(self, sc, controller):
        self.scenario, self.controller = sc.name, controller
        self.trajectory = simulate(sc, controller)
        self.fault_time = sc.fault_time
        self.label = f'{sc.name}/{controller}'


def _short(sc, duration=10.6):
    return replace(sc, sim=replace(sc.sim, duration=duration))


# slow: the report records the source's revision (git, a process).
@pytest.mark.slow
def test_report_sections_in_order_without_the_offline_parts(scenarios, tmp_path):
    runs = [_Run(_short(scenarios[n]), c) for n in ('normal', 'lip_u2') for c in ('afsmc', 'lqr')]
    rows, verdicts = compare(runs, tmp_path, offline=False)
    text = (tmp_path / 'report.md').read_text()
    order = [text.index(h) for h in ("## 1. The paper's claims", '## 8. Figures',
                                     '## 9. Metrics of the recorded runs',
                                     '## 10. What made this report')]
    assert order == sorted(order)
    assert 'Interpretation matrix' not in text and 'On the bench' not in text
    for name in ('attitude_normal.png', 'attitude_lip_u2.png', 'forces_lip_u2_afsmc.png',
                 'peak_forces.png', 'metrics.csv'):
        assert (tmp_path / name).stat().st_size > 0
    # 10.6 s runs are not the scenarios' full 30 s: no verdict is taken from them.
    assert all(v.source == '' for v in verdicts)
    assert {r['scenario'] for r in rows} == {'normal', 'lip_u2'}


def test_matrix_helpers_on_a_small_batch():
    lip = _short(mx.variant_scenario(mx.Variant('lip_u2', 0.5)), 11.5)
    held = _short(mx.variant_scenario(mx.Variant('lip_u2', mx.HELD)), 11.5)
    assert lip.faults[0].stuck_at == 0.5 and held.faults[0].stuck_at is None
    result = mx.run_designs([(d, sc) for d in (mx.AFSMC, mx.LQR) for sc in (lip, held)],
                            'paper')
    assert result.runs == 6                     # and the healthy twin of each design
    assert result.row('paper', mx.LQR, mx.Variant('normal')) is not None
    claim = CLAIM_BY_KEY['fig7']
    v = result.verdict(claim, mx.READINGS[0], mx.Variant('lip_u2', 0.5))
    assert v.verdict in ('supported', 'not supported') and 'LQR (44)' in v.evidence
    table = matrix_table(result)
    assert table.count('\n') == len(mx.READINGS) + 2 + 1 and '·' in table
    assert isinstance(flip_conditions(claim, v, result), str)


def test_variants_and_presets():
    q = mx.variant_scenario(mx.Variant('loe_u2', 0.25), 'quanser')
    assert q.plant.K_p == pytest.approx(0.1188) and q.faults[0].effectiveness == 0.25
    assert q.name == 'loe_u2 lambda=0.25'
    assert mx.default_variant('lip_u2') == mx.Variant('lip_u2', 0.5)
    assert mx.default_variant('lip_u2_hold') == mx.Variant('lip_u2_hold', mx.HELD)


@pytest.mark.slow
def test_the_offline_parts_alone_fill_the_cache_the_report_reads(tmp_path):
    """What ``paper_demo`` computes beside the graph is every job the report then asks for."""
    from hover_afsmc.analysis.cache import Cache
    from hover_afsmc.analysis.report import compute, offline_parts
    first = Cache(tmp_path, 2)
    offline_parts(first, duration=0.3, sweeps=False)
    assert first.misses > 0 and first.hits == 0
    again = Cache(tmp_path, 2)
    res = compute([], cache=again, duration=0.3, sweeps=False)
    assert again.misses == 0 and again.hits == first.misses
    assert res.bench is not None and res.bench.perturbed is not None


@pytest.mark.slow
def test_the_offline_parts_beside_the_graph_stop_with_their_workers(tmp_path, monkeypatch):
    import time
    import psutil
    from hover_afsmc.cli import paper_demo
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    beside = paper_demo.OfflineBeside(('afsmc', 'lqr'))
    workers = []
    deadline = time.monotonic() + 60
    while len(workers) < 2 and time.monotonic() < deadline:     # its pool at work
        time.sleep(0.2)
        workers = [c for c in psutil.Process(beside.process.pid).children()
                   if 'resource_tracker' not in ' '.join(c.cmdline())]
    assert len(workers) >= 2
    t0 = time.monotonic()
    beside.stop()
    assert time.monotonic() - t0 < paper_demo.STOP_WAIT
    assert beside.process.exitcode == 128 + 15   # its own exit, not the kill
    gone, alive = psutil.wait_procs(workers, timeout=5)
    assert not alive
    assert not list(tmp_path.rglob('*.tmp'))


@pytest.mark.slow
def test_paper_offline_stops_its_offline_parts_at_ctrl_c(tmp_path):
    """Ctrl-C while the runs and the offline parts go on side by side: one line, exit 130."""
    import os
    import signal
    import subprocess
    import sys
    import time
    import psutil
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / 'cache'))
    proc = subprocess.Popen(
        [sys.executable, '-m', 'hover_afsmc.cli.paper_offline', '--out', str(tmp_path / 'out'),
         '--no-cache'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
        start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    workers = []
    deadline = time.monotonic() + 60
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        workers = [c for c in psutil.Process(proc.pid).children()
                   if 'resource_tracker' not in ' '.join(c.cmdline())]
    assert len(workers) >= 2, 'the offline parts never started their processes'
    os.kill(proc.pid, signal.SIGINT)        # the parent alone: it must stop its workers
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130, out[-2000:]
    assert out.rstrip().splitlines()[-1] == 'paper_offline: interrupted'
    assert 'Traceback' not in out
    _, alive = psutil.wait_procs(workers, timeout=5)
    assert not alive
