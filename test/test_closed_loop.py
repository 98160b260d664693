"""The closed loop on the offline simulator: finite, tracking, and the CSV contract."""

import math

import numpy as np
import pytest

from hover_afsmc.core.metrics import run_metrics
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.simulator import ExitReason, simulate, Trajectory


@pytest.mark.parametrize('controller', ['afsmc', 'lqr'])
def test_healthy_run_is_finite_and_tracks(healthy_runs, scenarios, controller):
    tr = healthy_runs[controller]
    sc = scenarios['normal']
    assert tr.exit_reason is ExitReason.COMPLETED
    assert len(tr.t) == 30000 and np.all(np.isfinite(tr.x))
    m = run_metrics(tr, None, None, SquareWave(sc.reference).edges(30.0))
    # Away from the steps (1 s after each), the error is under a tenth of a degree ...
    for axis in ('roll', 'pitch', 'yaw'):
        assert m[f'settled_rms_all_{axis}'] < math.radians(0.1)
    # ... and the output follows the square wave, not merely stays small.
    roll = tr.x[:, 0]
    assert np.corrcoef(roll, tr.ref[:, 0])[0, 1] > 0.9


def test_rows_chain_by_rk4_under_the_applied_force(healthy_runs, scenarios):
    tr = healthy_runs['afsmc']
    plant = HoverPlant(scenarios['normal'].plant)
    for k in (0, 1, 3999, 4000, 12345, 29998):
        np.testing.assert_array_equal(plant.step(tr.x[k], tr.f[k], 1e-3), tr.x[k + 1])


def test_fault_run_applies_the_fault_from_10_s(scenarios):
    tr = simulate(scenarios['loe_u2'], 'lqr')
    k = 10000
    np.testing.assert_array_equal(tr.f[:k, 1], tr.u[:k, 1])
    np.testing.assert_allclose(tr.f[k:, 1], 0.5 * tr.u[k:, 1], rtol=1e-15)
    np.testing.assert_array_equal(tr.f[:, [0, 2, 3]], tr.u[:, [0, 2, 3]])
    tr = simulate(scenarios['lip_u2'], 'afsmc')
    assert np.all(tr.f[k:, 1] == 0.5) and not np.all(tr.f[:k, 1] == 0.5)


def test_csv_round_trips_bit_for_bit(healthy_runs, tmp_path):
    tr = healthy_runs['lqr']
    path = tmp_path / 'run.csv'
    tr.to_csv(path)
    back = Trajectory.from_csv(path)
    for name in ('t', 'x', 'ref', 'u', 'f'):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))


def test_the_wave_table_has_the_bits_of_position_at_each_step():
    from hover_afsmc.core.params import ReferenceParams
    rng = np.random.default_rng(0)
    for _ in range(10):
        p = ReferenceParams(amplitude=tuple(rng.uniform(-5, 5, 3)),
                            period=tuple(rng.uniform(0.5, 20, 3)),
                            phase=tuple(rng.uniform(-3, 3, 3)),
                            offset=tuple(rng.uniform(-2, 2, 3)))
        wave, dt = SquareWave(p), float(rng.choice([1e-3, 5e-4]))
        table = wave.table(25000, dt)
        assert np.array_equal(table, [wave.position(k * dt) for k in range(25000)])
        assert len(np.unique(table[:, 0])) == 2      # the wave steps within the table
