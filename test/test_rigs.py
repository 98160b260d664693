"""The claims on both rigs: the encoder-count rule, the cache, the tables on tiny runs."""

import math
import os
import pickle

import numpy as np
import pytest

from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis import rig_report, rigs
from hover_afsmc.analysis.cache import Cache
from hover_afsmc.analysis.claims import CLAIM_BY_KEY, count_note, ENCODER_COUNT, judge
from hover_afsmc.analysis.claims import NOT_DECIDABLE, NOT_SUPPORTED, SUPPORTED
from hover_afsmc.core.metrics import AXES

DEG = math.radians(1.0)


def _row(settled, key='settled_rms_post', **extra):
    row = {'exit_reason': 'completed', 'ref_peak_yaw': 2 * DEG, 'recovery_time': 0.0}
    for a in AXES:
        for k in (key, 'settled_rms_all', 'settled_peak_all', 'dev_peak', 'peak_all', 'rms_all'):
            row[f'{k}_{a}'] = settled
    row.update(extra)
    return row


def test_one_encoder_count():
    assert math.degrees(ENCODER_COUNT) == pytest.approx(0.0439, abs=1e-4)


def test_differences_below_one_count_are_said_to_be_so():
    """Fig. 5's "both track" on 0.000 against 0.017 deg: supported, no win for either."""
    v = judge(CLAIM_BY_KEY['fig5_track'], _row(0.0), _row(0.017 * DEG))
    assert v.verdict == SUPPORTED and 'within one encoder count' in v.evidence
    assert count_note(0.0, 0.05 * DEG) == ''


def test_a_verdict_within_one_count_of_its_test_is_not_decidable_on_the_bench():
    claim = CLAIM_BY_KEY['fig7']
    # The AFSMC 0.09 deg: under the 0.1 deg band by less than a count (0.044 deg).
    a, b = _row(0.09 * DEG), _row(0.9 * DEG)
    assert judge(claim, a, b).verdict == SUPPORTED                     # the ideal rule
    v = judge(claim, a, b, resolution=ENCODER_COUNT)
    assert v.verdict == NOT_DECIDABLE and 'AFSMC below the band' in v.evidence
    # By more than a count either way, the bench decides.
    assert judge(claim, _row(0.03 * DEG), b, resolution=ENCODER_COUNT).verdict == SUPPORTED
    assert judge(claim, _row(0.2 * DEG), b, resolution=ENCODER_COUNT).verdict == NOT_SUPPORTED
    # Not supported on one failing test by less than a count, another by more: decided.
    v = judge(claim, _row(0.11 * DEG), _row(0.12 * DEG), resolution=ENCODER_COUNT)
    assert v.verdict == NOT_SUPPORTED
    # A diverged baseline falls whatever the resolution.
    v = judge(claim, _row(0.01 * DEG), _row(0.0, exit_reason='diverged'),
              resolution=ENCODER_COUNT)
    assert v.verdict == SUPPORTED


def test_the_band_is_a_parameter_of_the_test():
    claim = CLAIM_BY_KEY['fig6']
    a, b = _row(0.07 * DEG), _row(0.5 * DEG)
    assert judge(claim, a, b).verdict == SUPPORTED
    assert judge(claim, a, b, band=0.05 * DEG).verdict == NOT_SUPPORTED


def test_a_fault_claim_without_a_healthy_run_says_so():
    """No '- ()' when the deviation from a healthy run is missing."""
    a, b = _row(0.01 * DEG), _row(0.5 * DEG)
    for r in (a, b):
        for ax in AXES:
            del r[f'dev_peak_{ax}']
    v = judge(CLAIM_BY_KEY['fig6'], a, b)
    assert 'no healthy run to compare with' in v.evidence and '()' not in v.evidence


def test_the_cache_computes_once_per_key(tmp_path):
    calls = []
    cache = Cache(tmp_path)
    for _ in range(2):
        assert cache.get('job', ('a', 1), lambda: calls.append(1) or {'x': 1}) == {'x': 1}
    assert calls == [1] and cache.hits == 1 and cache.misses == 1
    cache.get('job', ('a', 2), lambda: calls.append(2) or 2)
    assert calls == [1, 2]
    (f,) = [p for p in tmp_path.iterdir() if p.read_bytes() == pickle.dumps(
        {'x': 1}, protocol=pickle.HIGHEST_PROTOCOL)]
    f.write_bytes(b'damaged')                       # a damaged entry is computed again
    assert cache.get('job', ('a', 1), lambda: 3) == 3
    off = Cache(None)
    assert off.get('job', 1, lambda: 4) == 4 and off.misses == 1


@pytest.mark.slow
def test_jobs_on_two_processes_give_the_results_of_one_and_are_cached(tmp_path, tiny):
    """get_all on worker processes: the rig batches' rows, in order, stored as get stores."""
    cases = [rigs.TAU_CASES[1], rigs.CUTOFF_CASES[0]]
    jobs = [('rig', ('two', c.key), rigs.run_case,
             (rigs.replace(c, duration=0.3), rigs.SWEEP_DESIGNS), c.key) for c in cases]
    said = []
    two = Cache(tmp_path, workers=2).get_all(jobs, said.append)
    # repr: every float to the last bit, NaN equal to NaN
    assert [repr(r.rows) for r in two] == [repr(tiny.sweeps[c.key].rows) for c in cases]
    assert len(said) == 2 and all('2 processes' in m for m in said)
    assert [m.split(': done, ')[1][:6] for m in said] == ['1 of 2', '2 of 2']  # as they end
    again = Cache(tmp_path, workers=2)
    assert [repr(r.rows) for r in again.get_all(jobs)] == [repr(r.rows) for r in two]
    assert again.hits == 2 and again.misses == 0


@pytest.mark.slow
def test_the_workers_blas_runs_on_one_thread_unless_the_environment_says(monkeypatch):
    monkeypatch.delenv('OPENBLAS_NUM_THREADS', raising=False)
    monkeypatch.setenv('OMP_NUM_THREADS', '3')                 # the user's: it stays
    names = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS')
    jobs = [(f'env {k}', k, os.getenv, (k,), k) for k in names]
    assert Cache(None, workers=2).get_all(jobs) == ['1', '3']
    assert 'OPENBLAS_NUM_THREADS' not in os.environ and os.environ['OMP_NUM_THREADS'] == '3'


def test_the_hardware_settings_follow_their_rules():
    """c_psi = l J_psi / J_phi; the LQI's weights give the AFSMC's PID with that c."""
    from hover_afsmc.core import linear
    from hover_afsmc.core.controllers import make_controller
    from hover_afsmc.core.controllers.afsmc import surface_gains
    sc = rigs.HARDWARE.scenario('normal')
    assert sc.rig.hardware and sc.lqr.output == 'volts'
    p = sc.plant
    assert sc.afsmc.c[2] == pytest.approx(p.l * p.J_psi / p.J_phi, abs=5e-4)
    afsmc = make_controller('afsmc', p, 1e-3, sc.afsmc)
    k_e, k_de = surface_gains(afsmc.params)
    g = np.array(afsmc.params.c) * afsmc.params.eta * afsmc.basis_energy()
    kp, ki, kd = linear.pid_equivalent(k_e, k_de, np.array(afsmc.params.k), g)
    lqi = make_controller('lqi', p, 1e-3, sc.lqi)
    np.testing.assert_allclose(np.diag(lqi.gain_int), ki, rtol=3e-3)
    np.testing.assert_allclose(lqi.gain[np.arange(3), [0, 2, 4]], kp, rtol=3e-3)
    np.testing.assert_allclose(lqi.gain[np.arange(3), [1, 3, 5]], kd, rtol=3e-3)
    names = {(a.controller, a.name) for a in rigs.ablations()}
    assert {('afsmc', 'c'), ('afsmc', 'tau'), ('afsmc', 'anti_windup'), ('lqr', 'output'),
            ('lqi', 'Q_int')} <= names


def _margins(*pm):
    from hover_afsmc.core.linear import Margins
    return [Margins(p, 50.0, 10.0, 200.0) for p in pm]


def test_a_sweep_point_under_10_degrees_or_unstable_is_flagged():
    """The rule of every sweep point: 9° is flagged, 11° not, an unstable loop is."""
    from hover_afsmc.analysis import linear_table as lt
    assert lt.MIN_MARGIN == 10.0
    assert lt.margin_flag(0.99, _margins(11.0, 11.0, 40.0)) is None
    assert lt.margin_flag(0.99, _margins(40.0, 40.0, 9.0)) == 'PM 9.0°'
    assert lt.margin_flag(0.99, _margins(9.96, 12.0, 12.0)) == 'PM 10.0°'
    # Unstable whatever the margins say, and an axis without a crossover is not short.
    assert lt.margin_flag(1.0021, _margins(60.0, 60.0, 60.0)).startswith('unstable, abs(z) 1.0021')
    assert lt.margin_flag(float('nan'), _margins(60.0, 60.0, 60.0)).startswith('unstable')
    assert lt.margin_flag(0.99, _margins(float('nan'), 30.0, 30.0)) is None
    assert lt.margin_cell(0.99, _margins(9.0, 9.0, 9.0)) == '9 / 9 ⚠'
    assert lt.margin_cell(0.99, _margins(11.0, 11.0, 11.0)) == '11 / 11'
    assert lt.margin_cell(1.01, _margins(11.0, 11.0, 11.0)).startswith('**11 / 11** (abs(z)')


class _Supported:
    """Results whose every verdict is supported (the flag alone decides the symbol)."""

    def verdict(self, claim, case, plant, subject, baseline, band=None):
        from hover_afsmc.analysis.claims import Verdict
        return Verdict(claim, SUPPORTED, '', {'subject': 0.01, 'baseline': 1.0})

    def row(self, case, plant, design, var):
        return None


def test_a_flagged_verdict_is_never_scored_supported():
    """Either loop of a verdict near instability flags it: the AFSMC's or its baseline's."""
    claim = CLAIM_BY_KEY['fig7']
    flags = {mx.AFSMC: None, mx.LQI: 'PM 9.0°', rigs.BENCH_LQR: None}
    assert rig_report.sweep_flag(flags, rigs.BENCH_LQR) is None
    assert rig_report.sweep_flag(flags, mx.LQI) == 'LQI PM 9.0°'
    flags[mx.AFSMC] = 'unstable, abs(z) 1.0104'
    assert rig_report.sweep_flag(flags, rigs.BENCH_LQR) == 'AFSMC unstable, abs(z) 1.0104'
    res = _Supported()
    for flag, scored in ((None, True), ('AFSMC PM 9.0°', False), ('LQI PM 9.0°', False)):
        cell = rig_report._short(res, claim, rigs.HARDWARE, 'quanser', mx.LQI, flag)
        assert cell.startswith('✓') is scored and ('⚠' in cell) is not scored, cell
    # The sweep tables draw the flag from every controller's own loop at the point.
    assert set(rig_report.SWEEP_MARGINS) == {mx.AFSMC, mx.LQI, rigs.BENCH_LQR}


@pytest.fixture(scope='module')
def tiny():
    """Every job of the report's rig sections, on runs of 0.3 s (the tables' structure)."""
    return rigs.run_rigs(Cache(None), duration=0.3)


def test_the_rig_tables_on_tiny_runs(tiny):
    assert set(tiny.sweeps) == {c.key for c in rigs.TAU_CASES + rigs.CUTOFF_CASES
                                + rigs.OPERATING_CASES + rigs.BENCH_PERTURBATION_CASES}
    claims = rig_report.claims_markdown(tiny)
    assert claims.count('\n') == 2 * len(rigs.CLAIMS) + 1
    assert 'hardware, `quanser` plant' in claims
    for plant in rigs.PLANTS:
        table = rig_report.sensitivity_markdown(tiny, plant)
        assert table.count('\n') == 1 + 1 + len(rigs.TAUS) + len(rigs.CUTOFFS)
        assert 'τ = 50 ms' in table and 'rate filter 5 Hz' in table
        # The AFSMC's loop is unstable at 30 ms behind the filter: flagged, never a ✓.
        row = next(line for line in table.splitlines() if line.startswith('| τ = 30 ms'))
        assert '✓' not in row.split('|')[2] and '⚠' in row or '✗' in row.split('|')[2]
        ops = rig_report.operating_markdown(tiny, plant)
        assert ops.count('\n') == 1 + 1 + len(rigs.OPERATING_CASES)
        assert 'bias 0 V' in ops and '(14), 5 A, J_p = 3 J_m' in ops
        bench = rig_report.bench_perturbation_markdown(tiny, plant)
        assert bench.count('\n') == 1 + 2 * len(rigs.CLAIMS)
        assert all(c.key in bench for c in rigs.BENCH_PERTURBATION_CASES)
    window = rig_report.window_markdown(tiny)
    assert window.count('\n') == 1 + len(rigs.WINDOWS)
    assert '| 0.5 s | 0.05° |' in window and '| 2 s | 0.2° |' in window
    keys = rig_report.matrix_markdown(tiny)
    assert keys.count('\n') == 1 + len(rig_report.KEY_ROWS)
    assert rig_report.ablation_markdown(tiny).count('\n') == 1 + len(rigs.ablations())
    assert rig_report.designs_markdown(tiny).count('\n') == 1 + len(rigs.CLAIM_SCENARIOS)
    pert = rig_report.perturbation_markdown(tiny)
    assert all(rigs.PERTURBATIONS[k] in pert for k in rigs.PERTURBATIONS)


def test_the_perturbations_reach_the_runs(tiny):
    """psi0 = 1e-6 rad starts the yaw; J_phi != J_theta and pinv run their own rows."""
    pert = tiny.perturbed
    normal = rigs.claim_variant('normal')
    for key in rigs.PERTURBATIONS:
        assert pert.row(key, mx.AFSMC, normal) is not None
    assert pert.row('psi0', mx.LQR, normal)['peak_all_yaw'] > 0.0
    assert tiny.ideal.row('paper', mx.LQR, normal)['peak_all_yaw'] == 0.0
