"""The example controller: its law, its batch, its linear model, and that hover_afsmc finds it."""

import numpy as np
import pytest

from hover_afsmc.core import linear
from hover_afsmc.core.controllers import available_controllers, controller_class
from hover_afsmc.core.params import ParameterError, PLANT_PRESETS
from hover_mine.controller import MineController, MineParams

DT = 1e-3
P = PLANT_PRESETS['paper']


def test_hover_afsmc_finds_it_by_name():
    assert 'mine' in available_controllers()
    assert controller_class('mine') is MineController


def test_the_law_is_pid_on_the_errors():
    ctrl = MineController(P, DT)
    x = np.zeros(6)
    y_d = np.array([0.01, -0.02, 0.0])
    ctrl.compute(x, y_d, np.zeros(3))
    nu = ctrl.virtual_input(x, y_d, np.zeros(3))        # a second step: I = 2 dt e
    p = MineParams()
    expected = np.array(p.ki) * 2 * DT * y_d + np.array(p.kp) * y_d
    np.testing.assert_allclose(nu, expected, rtol=1e-12)


def test_a_batch_row_equals_its_single_run():
    rng = np.random.default_rng(3)
    xs, ref = rng.normal(0, 0.02, (5, 6)), rng.normal(0, 0.02, (5, 3))
    batch = MineController(P, DT)
    batch.reset((5,))
    one = MineController(P, DT)
    ub = [batch.compute(xs, ref, np.zeros((5, 3))) for _ in range(3)]
    u1 = [one.compute(xs[2], ref[2], np.zeros(3)) for _ in range(3)]
    np.testing.assert_allclose(np.array(ub)[:, 2], np.array(u1), rtol=0, atol=1e-15)


def test_its_linear_model_closes_a_stable_loop():
    z, _, _ = linear.loop_poles(MineController(P, DT))
    assert np.abs(z).max() < 1.0


def test_a_gain_out_of_range_is_refused():
    with pytest.raises(ParameterError, match='kp'):
        MineParams(kp=(-1.0, 1.0, 1.0))
