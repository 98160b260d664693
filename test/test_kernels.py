"""The compiled kernels against the pure-NumPy path they stand in for."""

from dataclasses import replace
import os
import subprocess
import sys

import numpy as np
import pytest

from hover_afsmc.core import kernels
from hover_afsmc.core.controllers.afsmc import AfsmcController
from hover_afsmc.core.params import AfsmcParams, PLANT_PRESETS, PlantParams
from hover_afsmc.core.plant import _step_one, COEFFICIENTS, HoverPlant, StackedPlantParams

pytestmark = pytest.mark.skipif(not kernels.ENABLED,
                                reason=f'the kernels are off here ({kernels.path()})')
DT = 1e-3


@pytest.mark.parametrize('signed', [False, True])
def test_the_compiled_plant_step_is_the_python_step_to_the_bit(signed):
    params = replace(PlantParams(), signed_drag=signed)
    plant = HoverPlant(params)
    coef = tuple(params.coefficients()[k] for k in COEFFICIENTS)
    rng = np.random.default_rng(4)
    for _ in range(200):
        x = tuple(rng.normal(scale=[0.3, 3.0, 0.3, 3.0, 0.3, 3.0]).tolist())
        u = tuple(rng.normal(scale=2.0, size=4).tolist())
        assert plant.step_list(x, u, DT) == _step_one(x, u, params.K_p, coef, signed, DT)


def test_the_batch_kernel_steps_each_row_as_the_single_one():
    sets = [PLANT_PRESETS['paper'], PLANT_PRESETS['quanser'], PLANT_PRESETS['paper']]
    batch = HoverPlant(StackedPlantParams(sets))
    rng = np.random.default_rng(5)
    x, u = rng.normal(scale=0.2, size=(3, 6)), rng.normal(size=(3, 4))
    out = batch.step(x, u, DT)
    for i, p in enumerate(sets):
        assert tuple(out[i].tolist()) == HoverPlant(p).step_list(x[i].tolist(), u[i].tolist(), DT)


@pytest.mark.parametrize('p', [
    AfsmcParams(),
    AfsmcParams(surface='e_plus_k_de', update='after_output', sdot_filter=0.005),
    AfsmcParams(anti_windup=True, c=(3.0, 2.0, 1.0)),
])
@pytest.mark.parametrize('batch', [(), (4,)])
def test_the_afsmc_kernel_computes_the_numpy_law(p, batch):
    plant = replace(PLANT_PRESETS['paper'], input_limit=0.5)
    fast, ref = AfsmcController(plant, DT, p), AfsmcController(plant, DT, p)
    fast.reset(batch)
    ref.reset(batch)
    rng = np.random.default_rng(6)
    worst = 0.0
    for k in range(300):
        x = rng.normal(scale=[0.03, 0.3, 0.03, 0.3, 0.01, 0.1], size=batch + (6,))
        y_d = np.full(batch + (3,), 0.035 if (k // 100) % 2 else -0.035)
        u_fast = fast.compute(x, y_d, np.zeros(3))
        # The reference: the same controller object's arithmetic, vectorized in NumPy.
        err = np.concatenate((y_d, np.zeros(batch + (3,))), axis=-1) - x[..., [0, 2, 4, 1, 3, 5]]
        nu = ref.virtual_input_numpy(err)
        u_ref = ref.allocator.forces(nu)
        if ref.limit.active:
            ref.excess = nu - np.clip(nu, -ref._nu_max, ref._nu_max)
        worst = max(worst, float(np.abs(u_fast - u_ref).max()))
        np.testing.assert_allclose(fast.theta_hat, ref.theta_hat, rtol=1e-12, atol=1e-15)
    assert worst <= 1e-12 * max(1.0, float(np.abs(u_ref).max()))
    assert np.abs(fast.theta_hat).max() > 1e-6          # it adapted: not a test of zeros


def test_kernel_compile_time_is_reported():
    from hover_afsmc.analysis.provenance import kernels_line
    AfsmcController(PLANT_PRESETS['paper'], DT)
    assert any(name.endswith('_afsmc_one') for name in kernels.compile_seconds())
    # A report says which path made it, and what compiling or loading it cost.
    said = kernels_line()
    assert said.startswith(kernels.path())
    assert f'{sum(kernels.compile_seconds().values()):.2f} s' in said


@pytest.mark.slow
def test_the_numpy_path_runs_when_asked_and_agrees_to_rounding(tmp_path):
    code = ('import sys, numpy as np\n'
            'from dataclasses import replace\n'
            'from hover_afsmc.core import kernels\n'
            'from hover_afsmc.core.runconfig import load_scenario\n'
            'from hover_afsmc.core.simulator import simulate\n'
            'sc = load_scenario("lip_u2")\n'
            'sc = replace(sc, sim=replace(sc.sim, duration=2.5))\n'
            'np.save(sys.argv[1], simulate(sc, "afsmc").x)\n'
            'print(kernels.path())\n')
    out = {}
    for path in ('numba', 'numpy'):
        env = dict(os.environ, **{kernels.ENV: path})
        r = subprocess.run([sys.executable, '-c', code, str(tmp_path / f'{path}.npy')],
                           capture_output=True, text=True, env=env, timeout=300)
        assert r.returncode == 0, r.stderr
        assert r.stdout.split()[0] == path
        out[path] = np.load(tmp_path / f'{path}.npy')
    assert np.abs(out['numba'] - out['numpy']).max() <= 1e-12


@pytest.mark.parametrize('limit, mode', [(0.0, 'symmetric'), (1.5, 'one_sided'),
                                         (2.0, 'symmetric')])
def test_one_runs_compiled_plant_side_is_the_numpy_steps_to_the_bit(limit, mode):
    """The limit (13), faults (18) of every kind, RK4 and the bounds, as LoopStepper's."""
    from hover_afsmc.core.faults import ActuatorFault, FaultMode, FaultModel
    from hover_afsmc.core.stepper import LoopStepper
    plant = HoverPlant(replace(PLANT_PRESETS['paper'], input_limit=limit,
                               input_limit_mode=mode))
    loops = []
    for _ in range(2):
        faults = FaultModel()
        faults.schedule(ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.4, at=0.01))
        faults.schedule(ActuatorFault(3, FaultMode.LOCK_IN_PLACE, at=0.02))
        faults.schedule(ActuatorFault(4, FaultMode.LOCK_IN_PLACE, stuck_at=0.7, at=0.03))
        # Rolling out at 19.5 rad/s: the faults turn active, then the roll leaves the bounds.
        loops.append(LoopStepper(plant, faults, DT, [0.3, 19.5, -0.02, 0.1, 0.0, 0.0]))
    fast, numpy_steps = loops
    assert fast._one is not None
    numpy_steps._one = None
    rng = np.random.default_rng(8)
    for k in range(100):
        u = rng.normal(scale=1.0, size=4)
        f_fast, f_numpy = fast.step(u), numpy_steps.step(u)
        assert f_fast.tolist() == f_numpy.tolist(), k
        assert fast.x == numpy_steps.x and fast.k == numpy_steps.k, k
        assert fast.diverged == numpy_steps.diverged and fast.x_bad == numpy_steps.x_bad
        if fast.diverged:
            break
    assert fast.diverged and fast.k > 30, 'the roll should leave the bounds after the faults'


def test_a_one_run_stepper_loads_its_kernel_when_built_and_stays_at_rest(monkeypatch):
    """A node builds it before its loop's clock starts: the first step must not load it."""
    from hover_afsmc.core import stepper
    from hover_afsmc.core.faults import ActuatorFault, FaultMode, FaultModel
    calls = []
    real = stepper._plant_step_one
    monkeypatch.setattr(stepper, '_plant_step_one', lambda *a: calls.append(a) or real(*a))
    faults = FaultModel()
    faults.schedule(ActuatorFault(2, FaultMode.LOCK_IN_PLACE, at=0.0))     # due at step 0
    loop = stepper.LoopStepper(HoverPlant(PLANT_PRESETS['paper']), faults, DT)
    assert len(calls) == 1
    assert loop.k == 0 and loop.x == (0.0,) * 6 and not loop.f_prev.any()
    assert faults.status()[1]['mode'] is FaultMode.NONE        # nothing turned on
    loop.step(np.ones(4))
    assert len(calls) == 2 and faults.status()[1]['mode'] is FaultMode.LOCK_IN_PLACE


def test_one_afsmc_run_refuses_a_non_finite_input_and_keeps_its_state():
    ctrl = AfsmcController(PLANT_PRESETS['paper'], DT, AfsmcParams())
    ctrl.reset()
    x, ref, zero = np.full(6, 0.01), np.array([0.1, 0.0, 0.0]), np.zeros(3)
    twin = AfsmcController(PLANT_PRESETS['paper'], DT, AfsmcParams())
    twin.reset()
    for bad in (np.array([np.nan, 0, 0, 0, 0, 0.0]), np.array([0, 0, 0, 0, np.inf, 0.0])):
        with pytest.raises(ValueError, match='not finite'):
            ctrl.compute(bad, ref, zero)
    with pytest.raises(ValueError, match='not finite'):
        ctrl.compute(x, np.array([0.0, np.nan, 0.0]), zero)
    for _ in range(3):      # as if the refused calls never happened, first step included
        assert ctrl.compute(x, ref, zero).tolist() == twin.compute(x, ref, zero).tolist()
    assert np.array_equal(ctrl.theta_hat, twin.theta_hat)
