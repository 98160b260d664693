"""The linear analysis at rest against poles and gains computed by hand."""

import math

import numpy as np
import pytest
from scipy.signal import bilinear, tf2ss

from hover_afsmc.core import linear
from hover_afsmc.core.controllers import make_controller
from hover_afsmc.core.controllers.afsmc import surface_gains
from hover_afsmc.core.controllers.lqr import design_model
from hover_afsmc.core.params import AfsmcParams, LqrParams, PAPER_LQR_GAIN, PLANT_PRESETS
from hover_afsmc.core.rig import tustin
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import ExitReason, simulate

DT = 1e-3
P = PLANT_PRESETS['paper']
B_ROLL = P.l / P.J_phi            # 3.5688 rad/s^2 per N
B_YAW = 1.0 / P.J_psi             # 9.0909 rad/s^2 per N m


@pytest.mark.parametrize('preset', sorted(PLANT_PRESETS))
def test_healthy_input_gains_do_not_depend_on_the_preset(preset):
    g = linear.input_gains(PLANT_PRESETS[preset])
    np.testing.assert_allclose(g, np.diag([B_ROLL, B_ROLL, B_YAW]), atol=1e-12)


def test_loss_of_effectiveness_gains_by_hand():
    """LOE of u2 (front): pitch gain (1 + lambda)/2, yaw (3 + lambda)/4, coupling r(1-l)/2."""
    lam, r = 0.5, P.C_D / P.K_p
    g = linear.input_gains(P, linear.effectiveness((2, lam)))
    assert g[1, 1] == pytest.approx(B_ROLL * (1 + lam) / 2)
    assert g[2, 2] == pytest.approx(B_YAW * (3 + lam) / 4)
    assert g[2, 1] == pytest.approx(r * (1 - lam) / 2 / P.J_psi)
    assert g[0, 0] == pytest.approx(B_ROLL)


def test_lqr_roll_poles_by_the_quadratic_formula():
    """(44) on the plant: s^2 + b K_d s + b K_p with b = l / J_phi; roots by hand."""
    kp, kd = PAPER_LQR_GAIN[0][2], PAPER_LQR_GAIN[0][5]
    p, q = B_ROLL * kd, B_ROLL * kp
    hand = sorted([(-p - math.sqrt(p * p - 4 * q)) / 2, (-p + math.sqrt(p * p - 4 * q)) / 2])
    ctrl = make_controller('lqr', P, DT)
    a, b = linear.plant_input_model(P)
    s = linear.continuous_poles(a, b, ctrl.gain)
    for root in hand:
        assert np.min(np.abs(s - root)) < 1e-9 * abs(root)
    assert hand[0] == pytest.approx(-145.27, abs=0.01) and hand[1] == pytest.approx(-3.884,
                                                                                    abs=1e-3)


def test_sampled_lqr_roll_poles_by_hand():
    """ZOH double integrator with u = -(K y + D dy): z^2 - tr z + det, tr and det by hand."""
    kp, kd = PAPER_LQR_GAIN[0][2], PAPER_LQR_GAIN[0][5]
    b = B_ROLL
    tr = 2.0 - b * kp * DT ** 2 / 2 - b * kd * DT
    det = (1 - b * kp * DT ** 2 / 2) * (1 - b * kd * DT) \
        + (DT - b * kd * DT ** 2 / 2) * b * kp * DT
    hand = np.roots([1.0, -tr, det])
    z, _, _ = linear.loop_poles(make_controller('lqr', P, DT))
    for root in hand:
        assert np.min(np.abs(z - root)) < 1e-9


def test_design_model_poles_by_hand():
    """Quanser's model with (44): s^2 + b K_d s + b K_p, b = 0.424 (roll), 0.0327 (yaw)."""
    a, b = design_model(LqrParams())
    s = linear.continuous_poles(a, b, np.array(PAPER_LQR_GAIN))
    for bb, kp, kd in ((0.424, 158.1139, 41.7939), (0.0327, 122.4745, 86.6881)):
        for root in np.roots([1.0, bb * kd, bb * kp]):
            assert np.min(np.abs(s - root)) < 1e-9


def test_44_read_in_the_papers_state_order_is_unstable():
    """Columns of (44) taken as [phi, dphi, theta, dtheta, psi, dpsi]: unstable on both."""
    k = np.array(PAPER_LQR_GAIN)
    a, b = linear.plant_input_model(P)
    assert linear.continuous_poles(a, b, k).real.max() > 1.0
    a2 = np.zeros((6, 6))
    a2[0, 1] = a2[2, 3] = a2[4, 5] = 1.0
    b2 = np.zeros((6, 3))
    b2[1, 0], b2[3, 1], b2[5, 2] = 0.424, 0.424, 0.0327
    assert linear.continuous_poles(a2, b2, k).real.max() > 1.0


def test_pid_equivalent_by_hand():
    """Standard form: K_d = g, K_p = 2 k g, K_i = k^2 g with g = c eta |xi(0)|^2."""
    kp, ki, kd = linear.pid_equivalent([10.0] * 3, [1.0] * 3, [10.0] * 3, [2.0] * 3)
    np.testing.assert_allclose([kp[0], ki[0], kd[0]], [40.0, 200.0, 2.0])
    kp, ki, kd = linear.pid_equivalent([1.0] * 3, [10.0] * 3, [10.0] * 3, [2.0] * 3)
    np.testing.assert_allclose([kp[0], ki[0], kd[0]], [202.0, 20.0, 20.0])


def test_default_lqi_has_the_afsmc_pid_gains():
    """The LQI defaults are the inverse LQR of the AFSMC's PID equivalent (docs)."""
    afsmc = make_controller('afsmc', P, DT)
    k_e, k_de = surface_gains(afsmc.params)
    g = np.array(afsmc.params.c) * afsmc.params.eta * afsmc.basis_energy()
    kp, ki, kd = linear.pid_equivalent(k_e, k_de, np.array(afsmc.params.k), g)
    lqi = make_controller('lqi', P, DT)
    np.testing.assert_allclose(np.diag(lqi.gain_int), ki, rtol=2e-3)
    np.testing.assert_allclose(lqi.gain[np.arange(3), [0, 2, 4]], kp, rtol=2e-3)
    np.testing.assert_allclose(lqi.gain[np.arange(3), [1, 3, 5]], kd, rtol=2e-3)


def test_lqi_weights_for_poles_round_trip():
    poles = [-20.0 + 15.0j, -20.0 - 15.0j, -6.0]
    q = linear.lqi_weights_for_poles(poles, B_ROLL, 0.01)
    from hover_afsmc.core.params import LqiParams
    ctrl = make_controller('lqi', P, DT, LqiParams(Q_int=(q[0],) * 3, Q_angle=(q[1],) * 3,
                                                   Q_rate=(q[2],) * 3))
    # Roll alone: s^3 + b K_d s^2 + b K_p s + b K_i.
    got = np.roots([1.0, B_ROLL * ctrl.gain[0, 1], B_ROLL * ctrl.gain[0, 0],
                    B_ROLL * ctrl.gain_int[0, 0]])
    for p in poles:
        assert np.min(np.abs(got - p)) < 1e-6 * abs(p)
    with pytest.raises(ValueError):
        linear.lqi_weights_for_poles([-1.0 + 10.0j, -1.0 - 10.0j, -1.0], B_ROLL, 0.01)


def test_literal_surface_updated_after_output_is_unstable_in_yaw():
    """Finding 3: only s = e + k de with the update after the output leaves |z| < 1."""
    for surface, update, unstable in (('e_plus_k_de', 'after_output', True),
                                      ('e_plus_k_de', 'before_output', False),
                                      ('de_plus_k_e', 'after_output', False),
                                      ('de_plus_k_e', 'before_output', False)):
        ctrl = make_controller('afsmc', P, DT, AfsmcParams(surface=surface, update=update))
        _, max_z, _ = linear.loop_poles(ctrl)
        assert (max_z > 1.0) == unstable, (surface, update, max_z)


@pytest.mark.parametrize('update, diverges', [('after_output', True), ('before_output', False)])
def test_the_nonlinear_loop_agrees_from_a_small_yaw_offset(update, diverges):
    """From psi = 0.01 deg, the literal surface diverges within 300 steps only after-output."""
    from dataclasses import replace
    sc = load_scenario('normal')
    sc = replace(sc, afsmc=replace(sc.afsmc, surface='e_plus_k_de', update=update),
                 sim=replace(sc.sim, duration=2.0))
    x0 = np.zeros(6)
    x0[4] = math.radians(0.01)
    traj = simulate(sc, 'afsmc', x0)
    diverged = traj.exit_reason is ExitReason.DIVERGED
    assert (diverged and len(traj.t) <= 300) if diverges else not diverged


def test_the_second_identity_of_38_has_the_wrong_sign():
    """s'G e' = -(e'/2 + s)'G(e'/2 + s) + e'G e'/4 + s'G s, as printed, is -s'G e'."""
    rng = np.random.default_rng(2)
    g = np.diag([B_ROLL, B_ROLL, B_YAW])
    s, e = rng.normal(size=3), rng.normal(size=3)
    printed = -(e / 2 + s) @ g @ (e / 2 + s) + e @ g @ e / 4 + s @ g @ s
    corrected = -(s - e / 2) @ g @ (s - e / 2) + e @ g @ e / 4 + s @ g @ s
    assert printed == pytest.approx(-(s @ g @ e))
    assert corrected == pytest.approx(s @ g @ e)


def test_proof_conditions():
    from hover_afsmc.analysis.linear_table import proof_rows
    rows = {(r['preset'], r['fault']): r for r in proof_rows()}
    h = rows[('paper', 'healthy')]
    assert h['asymmetry'] == 0.0 and h['eig_max'] == pytest.approx(B_YAW) and h['holds']
    assert rows[('paper', 'LIP u2')]['asymmetry'] > 0.1
    q = rows[('quanser', 'LOE u2, λ = 0.5')]
    assert q['eig_min'] < 0.0 and not q['holds']


@pytest.mark.parametrize('num, den', [([1.0, -1.0], [1.0, 0.0]),
                                      ([37.7, 0.0, -37.7], [1.0, -1.8, 0.81]),
                                      ([0.2], [1.0, -0.8]),
                                      ([1.0, 2.0, 3.0, 4.0], [2.0, 0.1, 0.2, 0.3])])
def test_transfer_ss_is_scipys_controllable_canonical_form(num, den):
    n = max(len(num), len(den))
    want = tf2ss(np.r_[num, np.zeros(n - len(num))], np.r_[den, np.zeros(n - len(den))])
    for w, got in zip(want, linear.transfer_ss(num, den)):
        np.testing.assert_allclose(got, np.atleast_2d(w), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize('num, den', [([1.0], [1.0, 3.0, 2.0]), ([2.0, 3.0, 4.0], [1.0, 5.0, 6.0]),
                                      ([314.0, 0.0], [1.0, 314.0]),
                                      ([9.9e4, 0.0], [1.0, 560.0, 9.9e4])])
def test_tustin_is_scipys_bilinear(num, den):
    b, a = bilinear(num, den, fs=1e3)
    got_b, got_a = tustin(num, den, 1e-3)
    np.testing.assert_allclose(got_b / got_a[0], b / a[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_a / got_a[0], a / a[0], rtol=1e-12, atol=1e-12)
