"""The LQR gain (44): reproduced from a documented model, and the sign that stabilizes."""

import numpy as np
import pytest
from scipy.linalg import expm

from hover_afsmc.core.controllers.lqr import design_gain, design_model, LqrController
from hover_afsmc.core.params import LqrParams, PAPER_LQR_GAIN, PLANT_PRESETS


def test_design_model_and_q_reproduce_44_within_half_a_percent():
    k = design_gain(LqrParams())
    paper = np.array(PAPER_LQR_GAIN)
    nonzero = paper != 0
    np.testing.assert_allclose(k[nonzero], paper[nonzero], rtol=5e-3)
    np.testing.assert_allclose(k[~nonzero], 0.0, atol=1e-9)


def test_printed_q11_does_not_reproduce_44():
    q = list(LqrParams().Q)
    q[0] = 125.0
    k = design_gain(LqrParams(Q=tuple(q)))
    assert k[2, 0] == pytest.approx(np.sqrt(125 / 0.01), rel=1e-6)       # 111.80
    assert abs(k[2, 0] - PAPER_LQR_GAIN[2][0]) / PAPER_LQR_GAIN[2][0] > 0.05


def test_minus_sign_stabilizes_and_printed_sign_does_not():
    a, b = design_model(LqrParams())
    k = np.array(PAPER_LQR_GAIN)
    assert np.linalg.eigvals(a - b @ k).real.max() < 0       # u = -K (x - x_d)
    assert np.linalg.eigvals(a + b @ k).real.max() > 0       # u = +K (x - x_d), printed


def test_discrete_loop_on_the_paper_plant_is_stable():
    ctrl = LqrController(PLANT_PRESETS['paper'], 1e-3)
    from hover_afsmc.core.plant import HoverPlant
    a, b = HoverPlant().linearize_at_rest()
    k_u = ctrl.allocator.L_inv @ ctrl.gain        # u = -K_u x
    # ZOH discretization by the augmented matrix exponential.
    m = np.zeros((10, 10))
    m[:6, :6], m[:6, 6:] = a * 1e-3, b * 1e-3
    e = expm(m)
    ad, bd = e[:6, :6], e[:6, 6:]
    assert np.abs(np.linalg.eigvals(ad - bd @ k_u)).max() < 1.0


def test_controller_uses_the_44_columns_in_our_state_order():
    ctrl = LqrController(PLANT_PRESETS['paper'], 1e-3)
    nu = ctrl.virtual_input(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
                            np.array([0.01, 0.0, 0.0]), np.zeros(3))
    assert nu[0] == pytest.approx(158.1139 * 0.01) and nu[1] == 0 and nu[2] == 0
    nu = ctrl.virtual_input(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2]), np.zeros(3),
                            np.zeros(3))
    assert nu[2] == pytest.approx(-86.6881 * 0.2)
