"""Metrics on signals whose answers are known."""

import math

import numpy as np
import pytest

from hover_afsmc.core.metrics import error_stats, recovery_time, settled_mask, step_windows


def test_error_stats_of_a_constant():
    t = np.arange(1000) * 1e-3
    e = np.column_stack([np.full(1000, 2.0), np.zeros(1000), -np.ones(1000)])
    s = error_stats(t, e)
    np.testing.assert_allclose(s['rms'], [2.0, 0.0, 1.0])
    np.testing.assert_allclose(s['iae'], [2.0, 0.0, 1.0])
    np.testing.assert_allclose(s['peak'], [2.0, 0.0, 1.0])


def test_recovery_time():
    t = np.arange(3000) * 1e-3
    dev = np.zeros((3000, 3))
    dev[1000:1500, 1] = 0.01                      # outside the band from 1.0 to 1.5 s
    assert recovery_time(t, dev, 1.0) == 0.5
    assert recovery_time(t, np.zeros((3000, 3)), 1.0) == 0.0
    dev[-1, 2] = 1.0
    assert math.isinf(recovery_time(t, dev, 1.0))


def test_settled_mask_drops_a_second_after_each_edge():
    t = np.arange(10000) * 1e-3
    m = settled_mask(t, [0.0, 4.0])
    assert not m[0] and not m[999] and m[1000] and not m[4000] and m[5000]


def test_recovery_leaves_out_the_step_windows_after_the_fault():
    t = np.arange(20000) * 1e-3
    dev = np.zeros((20000, 3))
    dev[10000:10500, 0] = 0.01      # the fault's own transient: 10.0 to 10.5 s
    dev[12000:12300, 1] = 0.01      # a changed step transient after the step at 12 s
    assert recovery_time(t, dev, 10.0, edges=[8.0, 12.0, 16.0]) == pytest.approx(0.5)
    # Without the windows the changed step transient counts.
    assert recovery_time(t, dev, 10.0) == pytest.approx(2.3)
    # A violation outside every window after the step still counts.
    dev[14000, 2] = 0.01
    assert recovery_time(t, dev, 10.0, edges=[8.0, 12.0, 16.0]) == pytest.approx(4.001)


def test_recovery_that_ends_inside_a_step_window_is_put_at_its_end():
    t = np.arange(20000) * 1e-3
    dev = np.zeros((20000, 3))
    dev[10000:12000, 0] = 0.01      # out of the band right up to the step at 12 s
    assert recovery_time(t, dev, 10.0, edges=[12.0]) == pytest.approx(3.0)   # 13 s - 10 s


def test_step_windows_only_after_the_fault():
    t = np.arange(10000) * 1e-3
    m = step_windows(t, [2.0, 4.0, 8.0], t0=3.0, settle=1.0)
    assert not m[2500] and m[4000] and m[4999] and not m[5000] and m[8500]


def test_run_metrics_reports_peaks_and_forces(healthy_runs, scenarios):
    from hover_afsmc.core.metrics import run_metrics
    from hover_afsmc.core.reference import SquareWave
    from hover_afsmc.core.simulator import simulate
    sc = scenarios['lip_u2']
    tr = simulate(sc, 'lqr')
    m = run_metrics(tr, healthy_runs['lqr'], 10.0, SquareWave(sc.reference).edges(30.0))
    assert m['force_peak_all'] == pytest.approx(np.abs(tr.u).max())
    assert m['applied_peak_all'] == pytest.approx(np.abs(tr.f).max())
    dev = tr.x[10000:, 0::2] - healthy_runs['lqr'].x[10000:, 0::2]
    assert max(m[f'dev_peak_{a}'] for a in ('roll', 'pitch', 'yaw')) == pytest.approx(
        np.abs(dev).max())
    assert m['dev_fault_peak_pitch'] == pytest.approx(np.abs(dev[:2000, 1]).max())
    assert m['ref_peak_yaw'] == 0.0 and m['ref_peak_roll'] == pytest.approx(math.radians(2))
