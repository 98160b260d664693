"""The attitude model (11)/(15)-(17) and its RK4 integration."""

import numpy as np
import pytest

from hover_afsmc.core.params import PLANT_PRESETS, PlantParams
from hover_afsmc.core.plant import DivergenceError, HoverPlant


@pytest.fixture(params=sorted(PLANT_PRESETS))
def plant(request):
    return HoverPlant(PLANT_PRESETS[request.param])


def test_coefficients_follow_17():
    c = PlantParams().coefficients()
    assert c['b1'] == pytest.approx(0.197 / 0.0552)
    assert c['b3'] == pytest.approx(0.0036 / (0.11 * 0.0036))
    assert c['a3'] == pytest.approx(-0.1188 / 0.0552)
    assert c['a1'] == pytest.approx((0.0552 - 0.11) / 0.0552)


def test_jacobian_at_rest_matches_finite_differences(plant):
    a, b = plant.linearize_at_rest()
    x0, u0, h = np.zeros(6), np.zeros(4), 1e-6
    a_fd = np.column_stack([(plant.derivative(x0 + h * e, u0) - plant.derivative(x0 - h * e, u0))
                            / (2 * h) for e in np.eye(6)])
    b_fd = np.column_stack([(plant.derivative(x0, u0 + h * e) - plant.derivative(x0, u0 - h * e))
                            / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(a, a_fd, atol=1e-6)
    np.testing.assert_allclose(b, b_fd, rtol=1e-6, atol=1e-9)
    assert b[1, 0] > 0 and b[1, 2] < 0      # roll: F_r up, F_l down
    assert b[3, 1] > 0 and b[3, 3] < 0      # pitch: F_f up, F_b down


def test_derivative_matches_printed_model_at_a_moving_point():
    p = PlantParams()
    plant = HoverPlant(p)
    x = np.array([0.01, 0.3, -0.02, -0.2, 0.05, 0.4])
    u = np.array([0.5, 0.2, 0.1, 0.4])
    w = np.sqrt(u / p.K_p)
    ob = w[2] + w[0] - w[3] - w[1]
    dphi, dth, dpsi = x[1], x[3], x[5]
    expect_phi = ((p.J_theta - p.J_psi) * dpsi * dth - p.K_fax * dphi ** 2
                  - p.J_r * ob * dth + p.l * (u[0] - u[2])) / p.J_phi
    expect_th = ((p.J_psi - p.J_phi) * dpsi * dphi - p.K_fay * dth ** 2
                 + p.J_r * ob * dphi + p.l * (u[1] - u[3])) / p.J_theta
    expect_psi = ((p.J_phi - p.J_theta) * dphi * dth - p.K_faz * dpsi ** 2
                  + p.C_D / p.K_p * (u[0] + u[2] - u[1] - u[3])) / p.J_psi
    d = plant.derivative(x, u)
    np.testing.assert_allclose(d, [dphi, expect_phi, dth, expect_th, dpsi, expect_psi],
                               rtol=1e-12)


def test_rk4_is_fourth_order():
    plant = HoverPlant()
    x0 = np.array([0.0, 0.5, 0.0, -0.4, 0.0, 0.8])
    u = np.array([0.3, 0.1, 0.2, 0.05])

    def run(dt, t_end=0.2):
        x = x0
        for _ in range(int(round(t_end / dt))):
            x = plant.step(x, u, dt)
        return x

    ref = run(1e-5)
    e1 = np.abs(run(4e-3) - ref).max()
    e2 = np.abs(run(2e-3) - ref).max()
    assert 12.0 < e1 / e2 < 20.0    # 2^4 = 16 for a fourth-order method


def test_batch_step_equals_single_steps():
    plant = HoverPlant()
    rng = np.random.default_rng(7)
    xs = rng.normal(scale=0.2, size=(5, 6))
    us = rng.normal(scale=0.5, size=(5, 4))
    batch = plant.step(xs, us, 1e-3)
    for i in range(5):
        np.testing.assert_allclose(batch[i], plant.step(xs[i], us[i], 1e-3), rtol=0,
                                   atol=1e-15)


def test_step_raises_on_nan():
    with pytest.raises(DivergenceError):
        HoverPlant().step(np.array([np.nan, 0, 0, 0, 0, 0]), np.zeros(4), 1e-3)


def test_input_limit_clips():
    plant = HoverPlant(PlantParams(input_limit=1.0))
    np.testing.assert_array_equal(plant.saturate(np.array([2.0, -3.0, 0.5, -1.0])),
                                  [1.0, -1.0, 0.5, -1.0])
    assert HoverPlant().saturate(np.array([50.0]))[0] == 50.0


def test_one_sided_limit_clips_to_thrust_only():
    plant = HoverPlant(PlantParams(input_limit=1.0, input_limit_mode='one_sided'))
    np.testing.assert_array_equal(plant.saturate(np.array([2.0, -3.0, 0.5, -0.0])),
                                  [1.0, 0.0, 0.5, 0.0])
    no_top = HoverPlant(PlantParams(input_limit_mode='one_sided'))
    np.testing.assert_array_equal(no_top.saturate(np.array([50.0, -1.0, 0.0, 3.0])),
                                  [50.0, 0.0, 0.0, 3.0])


@pytest.mark.parametrize('mode, scale', [('one_sided', 1.0), ('symmetric', 2.0)])
def test_virtual_bounds_are_those_of_13(mode, scale):
    """One-sided: |U_phi|, |U_theta| <= K_p w^2, |U_psi| <= 2 C_D w^2, as printed in (13)."""
    for preset in sorted(PLANT_PRESETS):
        p = PlantParams(**{**PLANT_PRESETS[preset].__dict__, 'input_limit': 1.5,
                           'input_limit_mode': mode})
        bounds = HoverPlant(p).limit.virtual_bounds(p.yaw_ratio)
        np.testing.assert_allclose(bounds, scale * 1.5 * np.array([1.0, 1.0, 2 * p.C_D / p.K_p]))
    assert np.all(np.isinf(HoverPlant().limit.virtual_bounds(1.0)))
