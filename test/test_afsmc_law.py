"""The AFSMC law (23), (31), (32) against answers computed by hand from theta_hat = 0."""

import math

import numpy as np
import pytest

from hover_afsmc.core.controllers.afsmc import AfsmcController, fuzzy_basis
from hover_afsmc.core.params import AfsmcParams, PLANT_PRESETS, PlantParams

DT = 1e-3
CENTERS = (-1.0, -0.67, -0.33, 0.0, 0.33, 0.67, 1.0)


def _memberships(z, sigma=0.14):
    """The normalized memberships of (45), by hand (math.exp, no NumPy)."""
    mu = [math.exp(-0.5 * ((z - c) / sigma) ** 2) for c in CENTERS]
    total = sum(mu)
    return [m / total for m in mu]


def _xi(e, de, p):
    """xi of (29) for one axis: the outer product of the two normalized memberships."""
    return np.outer(_memberships(e / p.e_scale, p.sigma), _memberships(de / p.de_scale, p.sigma))


def _surface(e, de, p):
    return de + p.k[0] * e if p.surface == 'de_plus_k_e' else e + p.k[0] * de


# Errors per axis, chosen to fall on several fuzzy sets (z up to 0.6).
E1, DE1 = np.array([0.02, -0.013, 0.006]), np.array([0.1, -0.25, 0.4])
E2, DE2 = np.array([0.035, -0.02, -0.004]), np.array([-0.05, 0.3, 0.6])


@pytest.mark.parametrize('surface', ['de_plus_k_e', 'e_plus_k_de'])
@pytest.mark.parametrize('update', ['before_output', 'after_output'])
def test_two_steps_from_zero_match_the_hand_computation(surface, update):
    p = AfsmcParams(surface=surface, update=update, c=(1.5, 0.7, 2.0))
    ctrl = AfsmcController(PLANT_PRESETS['paper'], DT, p)
    x = np.zeros(6)
    # x = 0: e = y_d, de = dy_d.
    nu1 = ctrl.virtual_input(x, E1, DE1)
    nu2 = ctrl.virtual_input(x, E2, DE2)
    rate, kg, decay = DT * p.eta, p.k[0] / p.gamma ** 2, 1.0 - DT * p.eta * p.tau
    for i in range(3):
        c = p.c[i]
        xi1, xi2 = _xi(E1[i], DE1[i], p), _xi(E2[i], DE2[i], p)
        s1, s2 = _surface(E1[i], DE1[i], p), _surface(E2[i], DE2[i], p)
        # Step 1: ds/dt = 0 (no previous s); theta_1 = dt eta (k s_1 / gamma^2) xi_1.
        theta1 = rate * kg * s1 * xi1
        # Step 2: ds/dt = (s_2 - s_1) / dt; theta_2 = decay theta_1 + dt eta (...) xi_2.
        theta2 = decay * theta1 + rate * ((s2 - s1) / DT + kg * s2) * xi2
        if update == 'before_output':
            expect1, expect2 = c * (xi1 * theta1).sum(), c * (xi2 * theta2).sum()
        else:
            expect1, expect2 = 0.0, c * (xi2 * theta1).sum()
        assert nu1[i] == pytest.approx(expect1, rel=1e-12, abs=1e-300)
        assert nu2[i] == pytest.approx(expect2, rel=1e-12)
        np.testing.assert_allclose(ctrl.theta_hat[i], theta2, rtol=1e-12, atol=1e-300)


def test_first_step_in_closed_form():
    """One step from rest: nu = c dt eta k s / gamma^2 |xi|^2, |xi|^2 = prod of sums."""
    p = AfsmcParams()
    ctrl = AfsmcController(PLANT_PRESETS['paper'], DT, p)
    nu = ctrl.virtual_input(np.zeros(6), E1, DE1)
    for i in range(3):
        m1, m2 = _memberships(E1[i] / p.e_scale), _memberships(DE1[i] / p.de_scale)
        energy = sum(v * v for v in m1) * sum(v * v for v in m2)
        s = DE1[i] + 10.0 * E1[i]
        assert nu[i] == pytest.approx(DT * 20.0 * 10.0 * s * energy, rel=1e-12)


def test_the_sdot_filter_is_a_first_order_lag():
    """A ramp in s gives a constant raw ds/dt = a; the filtered value is a (1 - (1-alpha)^n)."""
    tf = 0.02
    p = AfsmcParams(sdot_filter=tf)
    ctrl = AfsmcController(PLANT_PRESETS['paper'], DT, p)
    a = np.array([0.5, -1.0, 2.0])                 # rad/s^2: de grows linearly, e = 0
    alpha = DT / (tf + DT)
    out = []
    for n in range(200):
        ctrl.virtual_input(np.zeros(6), np.zeros(3), a * n * DT)
        out.append(ctrl.sdot.copy())
    out = np.array(out)
    n = np.arange(200)[:, None]
    np.testing.assert_allclose(out, a * (1.0 - (1.0 - alpha) ** n), rtol=1e-12, atol=1e-15)
    # ... the sampled version of 1 - exp(-t / T_f): within 3 % of it after one time constant.
    k = int(round(tf / DT))
    assert out[k, 0] == pytest.approx(a[0] * (1.0 - math.exp(-1.0)), rel=0.03)


def test_no_filter_means_the_plain_backward_difference():
    ctrl = AfsmcController(PLANT_PRESETS['paper'], DT, AfsmcParams())
    ctrl.virtual_input(np.zeros(6), E1, DE1)
    ctrl.virtual_input(np.zeros(6), E2, DE2)
    np.testing.assert_allclose(ctrl.sdot, ((DE2 + 10 * E2) - (DE1 + 10 * E1)) / DT, rtol=1e-12)


@pytest.mark.parametrize('surface', ['de_plus_k_e', 'e_plus_k_de'])
@pytest.mark.parametrize('update', ['before_output', 'after_output'])
def test_small_signal_model_is_the_law_near_rest(surface, update):
    """The linear model of small_signal() reproduces the law for small errors from rest."""
    p = AfsmcParams(surface=surface, update=update, sdot_filter=0.005)
    ctrl = AfsmcController(PLANT_PRESETS['paper'], DT, p)
    a, b, c, d = ctrl.small_signal()
    rng = np.random.default_rng(5)
    errs = rng.normal(scale=1e-7, size=(300, 6))
    ctrl.virtual_input(np.zeros(6), errs[0, :3], errs[0, 3:])   # the first step has no ds/dt
    # Start the linear model from the controller's state after step 0: [w, s, ds/dt].
    xi0 = fuzzy_basis(np.zeros(2), np.array(p.centers), p.sigma)
    state = np.concatenate([(ctrl.theta_hat * xi0).sum(axis=(-2, -1)),
                            ctrl.sliding_surface(errs[0, :3], errs[0, 3:]), ctrl.sdot])
    worst = 0.0
    for err in errs[1:]:
        nu = ctrl.virtual_input(np.zeros(6), err[:3], err[3:])
        nu_lin = c @ state + d @ err
        state = a @ state + b @ err
        worst = max(worst, np.abs(nu - nu_lin).max() / np.abs(nu_lin).max())
    assert worst < 1e-4


def test_anti_windup_stops_theta_hat_under_a_limit():
    """With a 0.05 N limit and a constant error, the output stops growing only with AW."""
    plant = PlantParams(input_limit=0.05)
    out = {}
    for aw in (True, False):
        ctrl = AfsmcController(plant, DT, AfsmcParams(anti_windup=aw))
        ref = np.array([0.02, 0.0, 0.0])
        for _ in range(3000):
            u = ctrl.compute(np.zeros(6), ref, np.zeros(3))
        out[aw] = (np.abs(u).max(), ctrl.excess[0])
    # Without anti-windup the commanded force keeps growing far past the limit ...
    assert out[False][0] > 10 * 0.05
    # ... with it, the output stays where one more gradient step would first cross the limit.
    assert out[True][0] < 2 * 0.05
    assert out[True][1] > 0.0          # the limit still cuts it: frozen, not unwound


def test_anti_windup_has_no_effect_without_a_limit():
    a = AfsmcController(PLANT_PRESETS['paper'], DT, AfsmcParams(anti_windup=True))
    b = AfsmcController(PLANT_PRESETS['paper'], DT, AfsmcParams(anti_windup=False))
    for k in range(50):
        x = np.full(6, 1e-3 * k)
        np.testing.assert_array_equal(a.compute(x, E1, DE1), b.compute(x, E1, DE1))
    assert not a.excess.any()
