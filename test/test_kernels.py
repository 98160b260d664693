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
