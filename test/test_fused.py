"""The compiled loop of a batch agrees with the step-by-step path of every stage."""

from dataclasses import replace

import numpy as np
import pytest

from hover_afsmc.core import fused, kernels
from hover_afsmc.core.engine import Run, run_batch
from hover_afsmc.core.faults import ActuatorFault, FaultMode
from hover_afsmc.core.runconfig import parse_override, resolve

needs_kernels = pytest.mark.skipif(not kernels.ENABLED, reason='the compiled loop needs numba '
                                   '(HOVER_AFSMC_KERNELS=numpy or numba not installed)')

#: Rigs whose stages the loop has, each beside the ideal one: the bench's defaults, then
#: every optional stage switched on.
RIGS = {
    'ideal': [],
    'one_sided': ['input_limit:=4.0', 'input_limit_mode:=one_sided'],
    'hardware': ['rig:=hardware'],
    'hardware_stages': ['rig:=hardware', 'motor_model:=electrical', 'thrust_map:=physical',
                        'compute_delay:=true', 'yaw_viscous:=2.0e-4', 'yaw_coulomb:=1.0e-4',
                        'encoder_offset:=[0.3, -0.2, 0.1]', 'thrust_scale:=[1.05, 1.0, 0.95, 1.0]',
                        'rate_filter:=first_order'],
    'hardware_lag_physical': ['rig:=hardware', 'thrust_map:=physical', 'sensor_noise:=1.0e-4',
                              'noise_seed:=3'],
}


def _runs(rig):
    sc = resolve('normal', overrides=[parse_override(o) for o in RIGS[rig]]).scenario
    sc = replace(sc, sim=replace(sc.sim, duration=2.5), faults=())
    loe = ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.4, None, 0.8)
    hold = ActuatorFault(1, FaultMode.LOCK_IN_PLACE, 1.0, None, 1.3)
    heavier = replace(sc.plant, J_theta=sc.plant.J_theta * 1.3)
    runs = []
    for ctrl in ('afsmc', 'lqr', 'lqi'):
        runs.append(Run(sc, ctrl))
        for fault in (loe, hold):
            runs.append(Run(replace(sc, faults=(fault,)), ctrl, healthy=len(runs) - 1))
        runs.append(Run(replace(sc, plant=heavier), ctrl, x0=(0.02, 0.0, -0.01, 0.1, 0.0, 0.0)))
    return runs


#: How far rounding may grow over a run.  Under a one-sided limit, rotors rest near 0 N,
#: where the rotor speed sqrt(|F| / K_p) of the gyroscopic term has an unbounded slope: a
#: rounding of 1e-15 N there is a speed apart of 1e-8 rad/s.
TOLERANCE = {'one_sided': 1e-6}


@needs_kernels
@pytest.mark.parametrize('rig', sorted(RIGS))
def test_the_compiled_loop_agrees_with_the_step_path_to_rounding(rig):
    tol = TOLERANCE.get(rig, 1e-9)
    runs = _runs(rig)
    step = run_batch(runs, stride=1, fused=False)
    loop = run_batch(runs, stride=1)
    assert np.array_equal(step.diverged_at, loop.diverged_at)
    assert set(loop.traces) == set(step.traces)
    for name, data in step.traces.items():
        scale = max(1.0, float(np.nanmax(np.abs(data))))
        assert np.nanmax(np.abs(loop.traces[name] - data)) <= tol * scale, name
    for name, data in step.metrics.items():
        assert np.array_equal(np.isnan(data), np.isnan(loop.metrics[name])), name
        ok = ~np.isnan(data)
        assert loop.metrics[name][ok] == pytest.approx(data[ok], rel=100 * tol, abs=1e-12), name
    # The runs did something: the faults moved the states, the laws adapted.
    assert np.nanmax(step.metrics['dev_peak']) > 1e-6


@needs_kernels
def test_the_engine_takes_the_compiled_loop_for_built_ins_only(monkeypatch):
    calls = []
    real = fused.run_fused
    monkeypatch.setattr(fused, 'run_fused', lambda *a: calls.append(1) or real(*a))
    runs = _runs('ideal')[:2]
    run_batch(runs)
    assert calls == [1]
    run_batch(runs[:1])                      # one run: the node's scalar path
    run_batch(runs, fused=False)
    assert calls == [1]


def test_a_subclass_of_a_built_in_is_not_taken_for_the_built_in():
    from hover_afsmc.core.controllers import AfsmcController
    from hover_afsmc.core.params import PlantParams

    class Mine(AfsmcController):
        pass

    ctrl = Mine(PlantParams(), 1e-3)
    assert not fused.supported([(ctrl, 1)])
