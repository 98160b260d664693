"""One contract, run over every controller behind the shared interface."""

import numpy as np
import pytest

from hover_afsmc.core.controllers import available_controllers, Controller, make_controller
from hover_afsmc.core.params import PLANT_PRESETS

DT = 1e-3


@pytest.fixture(params=available_controllers())
def controller(request):
    return make_controller(request.param, PLANT_PRESETS['paper'], DT)


def _drive(ctrl, n=20, batch=None):
    rng = np.random.default_rng(11)
    xs = rng.normal(scale=0.02, size=(n, 6))
    ref = np.array([0.03, -0.02, 0.01])
    if batch is not None:
        xs = np.repeat(xs[:, None, :], batch, axis=1)
    return np.array([ctrl.compute(x, ref, np.zeros(3)) for x in xs])


def test_is_a_controller(controller):
    assert isinstance(controller, Controller)
    assert controller.name in available_controllers()


def test_output_is_four_finite_forces(controller):
    out = _drive(controller)
    assert out.shape == (20, 4) and np.all(np.isfinite(out))


def test_reset_makes_it_deterministic(controller):
    a = _drive(controller)
    controller.reset()
    b = _drive(controller)
    np.testing.assert_array_equal(a, b)


def test_batch_rows_equal_single_runs(controller):
    single = _drive(controller)
    controller.reset((3,))
    batch = _drive(controller, batch=3)
    for i in range(3):
        np.testing.assert_allclose(batch[:, i], single, rtol=0, atol=1e-14)


def test_rest_on_target_gives_no_force(controller):
    out = controller.compute(np.zeros(6), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(out, 0.0, atol=1e-15)


@pytest.mark.parametrize('axis', [0, 1, 2])
def test_a_positive_error_gives_a_restoring_torque(controller, axis):
    ref = np.zeros(3)
    ref[axis] = 0.02
    for _ in range(5):
        u = controller.compute(np.zeros(6), ref, np.zeros(3))
    nu = controller.allocator.L @ u
    assert nu[axis] > 0
    others = [i for i in range(3) if i != axis]
    np.testing.assert_allclose(nu[others], 0.0, atol=1e-12)


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises(controller, bad):
    x = np.zeros(6)
    x[3] = bad
    with pytest.raises(ValueError, match='not finite'):
        controller.compute(x, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError):
        controller.compute(np.zeros(6), np.array([0.0, bad, 0.0]), np.zeros(3))


def test_wrong_state_shape_raises(controller):
    with pytest.raises(ValueError, match='6 entries'):
        controller.compute(np.zeros(5), np.zeros(3), np.zeros(3))


def test_small_signal_model_reproduces_the_law_near_rest(controller):
    """small_signal() is the linearization of the law that runs (errors of 1e-7 rad)."""
    a, b, c, d = controller.small_signal()
    rng = np.random.default_rng(3)
    errs = rng.normal(scale=1e-7, size=(200, 6))
    state = None
    worst = 0.0
    for k, err in enumerate(errs):
        nu = controller.virtual_input(np.zeros(6), err[:3], err[3:])
        if k == 0:
            # Start the linear model from the law's state after its first step (the first
            # step of AFSMC has no ds/dt yet).
            state = _state_after_first_step(controller, err, a.shape[0])
            continue
        nu_lin = c @ state + d @ err
        state = a @ state + b @ err
        worst = max(worst, np.abs(nu - nu_lin).max() / max(np.abs(nu_lin).max(), 1e-300))
    assert worst < 1e-4


def _state_after_first_step(ctrl, err, n):
    if n == 0:
        return np.zeros(0)
    if hasattr(ctrl, 'integral'):
        return ctrl.integral.copy()
    from hover_afsmc.core.controllers.afsmc import fuzzy_basis
    p = ctrl.params
    xi0 = fuzzy_basis(np.zeros(2), np.array(p.centers), p.sigma)
    return np.concatenate([(ctrl.theta_hat * xi0).sum(axis=(-2, -1)),
                           ctrl.sliding_surface(err[:3], err[3:]), ctrl.sdot])


def test_nothing_is_clipped_without_a_limit(controller):
    _drive(controller)
    assert not controller.excess.any()


def test_one_sided_limit_gives_nonnegative_forces_with_the_same_torques():
    from hover_afsmc.core.params import PlantParams
    plant = PlantParams(input_limit=50.0, input_limit_mode='one_sided')
    for name in available_controllers():
        free = make_controller(name, PLANT_PRESETS['paper'], DT)
        ctrl = make_controller(name, plant, DT)
        for _ in range(5):
            u_free = free.compute(np.zeros(6), np.array([0.03, -0.02, 0.01]), np.zeros(3))
            u = ctrl.compute(np.zeros(6), np.array([0.03, -0.02, 0.01]), np.zeros(3))
        assert u.min() == pytest.approx(0.0, abs=1e-15) and u.min() >= 0.0
        np.testing.assert_allclose(ctrl.allocator.L @ u, free.allocator.L @ u_free,
                                   rtol=1e-12, atol=1e-15)
        assert not ctrl.excess.any()


def test_lqi_integral_holds_beyond_the_bound_of_13():
    from hover_afsmc.core.params import LqiParams, PlantParams
    plant = PlantParams(input_limit=0.05)
    out = {}
    for aw in (True, False):
        ctrl = make_controller('lqi', plant, DT, LqiParams(anti_windup=aw))
        for _ in range(2000):
            ctrl.compute(np.zeros(6), np.array([0.0, 0.02, 0.0]), np.zeros(3))
        out[aw] = ctrl.integral[1]
    # Without anti-windup the integral is the error times the time; with it, it stops.
    assert out[False] == pytest.approx(0.02 * 2000 * DT)
    assert out[True] < 0.1 * out[False]
