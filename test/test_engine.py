"""The batched engine: its streamed metrics are the metrics of the full trajectories."""

from dataclasses import replace
import math

import numpy as np
import pytest

from hover_afsmc.core.engine import reference_edges, Run, run_batch
from hover_afsmc.core.faults import ActuatorFault, FaultMode
from hover_afsmc.core.metrics import AXES, run_metrics, STREAMED_PER_AXIS, STREAMED_SCALAR
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import _trajectory, simulate

DURATION = 3.0


def _base(rig='ideal'):
    if rig == 'hardware':
        sc = resolve('normal', overrides=[parse_override('rig:=hardware')]).scenario
    else:
        sc = load_scenario('normal')
    return replace(sc, sim=replace(sc.sim, duration=DURATION), faults=())


def _batch(base):
    """Healthy runs, faults with twins (one with its onset inside a step's settle window)."""
    loe = ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.4, None, 1.2)
    lip = ActuatorFault(1, FaultMode.LOCK_IN_PLACE, 1.0, 0.3, 2.1)
    hold = ActuatorFault(4, FaultMode.LOCK_IN_PLACE, 1.0, None, 0.75)
    runs = [Run(base, 'afsmc'), Run(base, 'lqr')]
    for ctrl, fault in (('afsmc', loe), ('lqr', loe), ('afsmc', lip), ('lqr', hold)):
        i = len(runs)
        runs.append(Run(replace(base, faults=(fault,)), ctrl, healthy=i + 1))
        runs.append(Run(base, ctrl, onset=fault.at))
    other = replace(base, reference=replace(base.reference, amplitude=(0.02, 0.01, 0.0)))
    runs.append(Run(other, 'afsmc', x0=(0.01, 0.0, -0.01, 0.0, 0.005, 0.0)))
    return runs


@pytest.mark.parametrize('rig', ['ideal', 'hardware'])
def test_streamed_metrics_equal_the_metrics_of_the_full_trajectories(rig):
    base = _base(rig)
    runs = _batch(base)
    res = run_batch(runs, stride=1, single=False)
    assert (res.diverged_at < 0).all()
    trajs = [_trajectory(res, r, i) for i, r in enumerate(runs)]
    compared = 0
    for i, r in enumerate(runs):
        healthy = trajs[r.healthy] if r.healthy is not None else None
        full = run_metrics(trajs[i], healthy, r.window_start(), reference_edges(r.scenario))
        for name in STREAMED_PER_AXIS:
            if name.startswith('dev_') and healthy is None:
                assert np.isnan(res.metrics[name][i]).all()
                continue
            for a, axis in enumerate(AXES):
                assert res.metrics[name][i, a] == pytest.approx(
                    full[f'{name}_{axis}'], rel=1e-9, abs=1e-15), (i, name, axis)
                compared += 1
        for name in STREAMED_SCALAR:
            if name == 'recovery_time' and healthy is None:
                assert math.isnan(res.metrics[name][i])
                continue
            assert res.metrics[name][i] == pytest.approx(full[name], rel=1e-9, abs=1e-15), \
                (i, name)
            compared += 1
    assert compared > 100
    # The faults did something: the comparison is not of zeros.
    assert np.nanmax(res.metrics['dev_peak']) > 1e-4


def test_a_diverged_run_has_no_metrics_and_its_twin_run_keeps_its_own():
    base = _base()
    runs = [Run(base, 'lqr', x0=(0.995, 19.0, 0.0, 0.0, 0.0, 0.0), healthy=1),
            Run(base, 'lqr')]
    res = run_batch(runs, stride=1, single=False)
    assert res.diverged_at[0] >= 0 and res.diverged_at[1] < 0
    for v in res.metrics.values():
        assert np.isnan(v[0]).all()
    assert np.isfinite(res.metrics['settled_rms_post'][1]).all()
    # Its trace ends where it diverged.
    assert len(res.trace(0, 'x')) == res.diverged_at[0] + 1


def test_the_scalar_path_is_the_simulator_and_the_batch_agrees_to_rounding():
    base = replace(_base(), faults=(ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.5,
                                                  None, 1.0),))
    single = simulate(base, 'afsmc')
    res = run_batch([Run(base, 'afsmc'), Run(base, 'lqr')], stride=1, single=False)
    assert np.abs(res.trace(0, 'x') - single.x).max() <= 1e-12
    one = run_batch([Run(base, 'afsmc')], stride=1)
    assert np.array_equal(one.trace(0, 'x'), single.x)
    assert np.array_equal(one.trace(0, 'f'), single.f)


def test_a_batch_of_two_timings_is_refused():
    base = _base()
    other = replace(base, sim=replace(base.sim, duration=1.0))
    with pytest.raises(ValueError, match='timing or rig'):
        run_batch([Run(base, 'afsmc'), Run(other, 'afsmc')])


@pytest.mark.parametrize('rig', ['ideal', 'hardware'])
def test_stacked_controllers_compute_the_bits_of_their_members(rig, monkeypatch):
    """Designs and models of one controller run as one object, each row as on its own.

    The step-by-step path's stacking (the compiled loop takes each row's constants).
    """
    import hover_afsmc.core.engine as engine
    base = _base(rig)
    heavier = replace(base.plant, J_phi=base.plant.J_phi * 1.2)
    runs = []
    for ctrl in ('afsmc', 'lqr', 'lqi'):
        params = base.controller_params(ctrl)
        other = (replace(params, k=tuple(1.5 * k for k in params.k)) if ctrl == 'afsmc'
                 else replace(params, R=tuple(2.0 * r for r in params.R)))
        for design in (params, other):
            for plant in (base.plant, heavier):
                sc = replace(base, plant=plant,
                             faults=(ActuatorFault(2, FaultMode.LOSS_OF_EFFECTIVENESS, 0.4,
                                                   None, 1.0),))
                runs.append(Run(sc, ctrl, design))
    calls = []
    stack = engine._stacked
    monkeypatch.setattr(engine, '_stacked', lambda c: calls.append(len(stack(c))) or stack(c))
    merged = run_batch(runs, stride=1, fused=False)
    monkeypatch.setattr(engine, '_stacked', list)
    alone = run_batch(runs, stride=1, fused=False)
    kernels = __import__('hover_afsmc.core.kernels', fromlist=['ENABLED']).ENABLED
    assert calls == [3 if kernels else 6]     # AFSMC stacks only with its compiled kernel
    for name, data in alone.traces.items():
        assert np.array_equal(merged.traces[name], data, equal_nan=True), name
