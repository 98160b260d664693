"""Metrics on signals whose answers are known."""

import math

import numpy as np

from hover_afsmc.core.metrics import error_stats, recovery_time, settled_mask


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
