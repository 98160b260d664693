"""Phase and gain margins of the loop on the bench, against analytic answers."""

import math

import numpy as np
import pytest

from hover_afsmc.core import linear
from hover_afsmc.core.controllers import make_controller
from hover_afsmc.core.params import PAPER_LQR_GAIN, PLANT_PRESETS
from hover_afsmc.core.rig import RigParams

P = PLANT_PRESETS['paper']
B_ROLL = P.l / P.J_phi


def test_integrator_with_a_delay():
    """L = K e^(-jw T) / (jw): crossover K, PM = 90 deg - K T, GM at w = pi / (2 T)."""
    k, td = 50.0, 0.004
    m = linear.margins(lambda w: k * np.exp(-1j * w * td) / (1j * w), 1e-2, 1e4)
    assert m.crossover == pytest.approx(k, rel=1e-9)
    assert m.phase_margin == pytest.approx(90.0 - math.degrees(k * td), abs=1e-6)
    wp = math.pi / (2 * td)
    assert m.phase_crossover == pytest.approx(wp, rel=1e-9)
    assert m.gain_margin == pytest.approx(20 * math.log10(wp / k), abs=1e-6)


def test_double_integrator_with_pd():
    """L = b (K_p + K_d jw) / (jw)^2: w_c^4 = b^2 (K_p^2 + K_d^2 w_c^2), PM = atan(K_d w_c/K_p)."""
    b, kp, kd = 3.0, 100.0, 20.0
    m = linear.margins(lambda w: b * (kp + 1j * kd * w) / (1j * w) ** 2, 1e-2, 1e5)
    bb, cc = (b * kd) ** 2, (b * kp) ** 2
    wc = math.sqrt((bb + math.sqrt(bb * bb + 4 * cc)) / 2)
    assert m.crossover == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin == pytest.approx(math.degrees(math.atan(kd * wc / kp)), abs=1e-6)
    assert m.gain_margin == math.inf and len(m.crossovers) == 1


def test_the_sampled_lqr_roll_loop_is_the_pd_loop_half_a_sample_later():
    """(44) on roll, sampled at 1 ms: the PD loop's PM less the ZOH's w_c dt / 2."""
    kp, kd = PAPER_LQR_GAIN[0][2], PAPER_LQR_GAIN[0][5]
    bb, cc = (B_ROLL * kd) ** 2, (B_ROLL * kp) ** 2
    wc = math.sqrt((bb + math.sqrt(bb * bb + 4 * cc)) / 2)
    pm = math.degrees(math.atan(kd * wc / kp) - wc * 1e-3 / 2)
    ctrl = make_controller('lqr', P, 1e-3)
    roll = linear.axis_margins(ctrl)[0]
    assert roll.crossover == pytest.approx(wc, rel=2e-3)
    assert roll.phase_margin == pytest.approx(pm, abs=0.05)
    # A one-sample delay keeps |L| and takes w_c dt more phase at the same crossover.
    late = linear.axis_margins(ctrl, linear.LoopParts(compute_delay=True))[0]
    assert late.crossover == pytest.approx(roll.crossover, rel=1e-9)
    assert late.phase_margin == pytest.approx(roll.phase_margin
                                              - math.degrees(roll.crossover * 1e-3), abs=1e-6)


def test_the_loop_without_parts_is_the_loop_of_the_ideal_rig():
    for name in ('afsmc', 'lqr', 'lqi'):
        ctrl = make_controller(name, P, 1e-3)
        _, ideal, _ = linear.loop_poles(ctrl)
        _, mine = linear.rig_loop_poles(ctrl, linear.LoopParts.of_rig(RigParams(), 1e-3))
        assert mine == pytest.approx(ideal, abs=1e-12)


def test_the_lag_costs_phase_and_the_filter_is_exact_at_low_frequency():
    ctrl = make_controller('afsmc', P, 1e-3)
    healthy = linear.axis_margins(ctrl)
    lagged = linear.axis_margins(ctrl, linear.LoopParts(motor_tau=0.02))
    assert all(b.phase_margin < a.phase_margin - 30 for a, b in zip(healthy, lagged))
    hw = linear.LoopParts.of_rig(RigParams(rig='hardware', motor_tau=0.0), 1e-3)
    assert hw.rate_filter is not None and hw.motor_tau == 0.0
    z = np.exp(1j * 0.1 * 1e-3)
    exact = linear.axis_loop_response(linear.rig_loop(ctrl), 0, [z])
    filt = linear.axis_loop_response(linear.rig_loop(ctrl, hw), 0, [z])
    assert abs(filt[0] / exact[0] - 1) < 1e-3


def test_500_hz_with_a_delay_the_lqr_yaw_loop_is_unstable():
    """(44) in the force reading runs 278x its design gain in yaw: at 500 Hz, delayed, |z| > 1."""
    parts = linear.LoopParts(compute_delay=True)
    _, lqr = linear.rig_loop_poles(make_controller('lqr', P, 2e-3), parts)
    _, afsmc = linear.rig_loop_poles(make_controller('afsmc', P, 2e-3), parts)
    assert lqr == pytest.approx(1.2563, abs=1e-4) and afsmc == pytest.approx(0.9858, abs=1e-4)
    assert linear.axis_margins(make_controller('lqr', P, 2e-3), parts)[2].phase_margin < 0


def test_loop_at_a_time_reduces_to_the_diagonal_when_decoupled():
    ctrl = make_controller('lqr', P, 1e-3)
    loop = linear.rig_loop(ctrl)
    z = np.exp(1j * np.array([1.0, 10.0, 100.0]) * 1e-3)
    full = -linear.frequency_response(loop, z)
    for axis in range(3):
        np.testing.assert_allclose(linear.axis_loop_response(loop, axis, z),
                                   full[:, axis, axis], rtol=1e-12)
