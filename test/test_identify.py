"""hover_identify on synthetic step tests made by the rig with known stages and noise."""

import csv
import math

import numpy as np
import pytest

from hover_afsmc.analysis.identify import FITTED, identify, read_step_test
from hover_afsmc.analysis.identify import StepTest, step_test_voltages
from hover_afsmc.cli import hover_identify
from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.params import PLANT_PRESETS
from hover_afsmc.core.plant import HoverPlant
from hover_afsmc.core.rig import RigParams
from hover_afsmc.core.runconfig import load_scenario, resolve

DT = 0.001
TRUE = dict(thrust_map='physical', motor_tau=0.015, deadband_voltage=0.4, prop_drag=3e-6,
            yaw_viscous=0.004, yaw_coulomb=0.002)


def _record(noise_seed=3, **over):
    rig = RigParams(rig='hardware', sensor_noise=2e-4, noise_seed=noise_seed,
                    **{**TRUE, **over})
    from hover_afsmc.core.stepper import LoopStepper
    v = step_test_voltages(DT)
    loop = LoopStepper(HoverPlant(PLANT_PRESETS['quanser']), FaultModel(), DT, rig=rig)
    angles = []
    for k in range(len(v)):
        angles.append(loop.measure()[0::2])
        loop.step(v[k])
    assert not loop.diverged
    return StepTest(np.arange(len(v)) * DT, v, np.array(angles))


@pytest.fixture(scope='module', params=[3, 5])
def recording(request):
    return _record(noise_seed=request.param)


def _write_csv(path, test, names=('time', 'V1', 'V2', 'V3', 'V4', 'roll', 'pitch', 'yaw')):
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in np.column_stack([test.t, test.volts, test.angles]):
            w.writerow([repr(float(x)) for x in row])


def test_each_stage_is_recovered_within_5_percent_or_its_interval(recording):
    fit = identify(recording, PLANT_PRESETS['quanser'], RigParams(rig='hardware'))
    for name in FITTED:
        lo, hi = fit.intervals[name]
        true = TRUE[name]
        assert abs(fit.values[name] / true - 1) <= 0.05 or lo <= true <= hi, (name, fit)
    # The intervals say something: the lag to within +-50 %, the drag to a few decades,
    # the yaw bearing's friction to within +-50 %.
    for name in ('motor_tau', 'yaw_viscous', 'yaw_coulomb'):
        lo, hi = fit.intervals[name]
        assert hi - lo < TRUE[name], (name, lo, hi)
    lo, hi = fit.intervals['prop_drag']
    assert hi / lo < 1000.0


@pytest.mark.slow
def test_the_cli_reads_csv_and_mat_and_writes_a_file_runs_accept(tmp_path, recording, capsys):
    from scipy.io import savemat
    _write_csv(tmp_path / 'step.csv', recording)
    savemat(tmp_path / 'step.mat', {'ans': np.vstack([recording.t, recording.volts.T,
                                                      recording.angles.T])})
    a, b = read_step_test(tmp_path / 'step.csv'), read_step_test(tmp_path / 'step.mat')
    assert np.array_equal(a.volts, recording.volts) and np.array_equal(b.angles,
                                                                       recording.angles)
    out = tmp_path / 'bench.yaml'
    assert hover_identify.main([str(tmp_path / 'step.mat'), '--out', str(out)]) == 0
    sc = resolve('normal', [out]).scenario
    assert sc.rig.hardware and sc.rig.thrust_map == 'physical'
    assert sc.rig.motor_tau == pytest.approx(TRUE['motor_tau'], rel=0.5)
    assert load_scenario('normal', str(out)).rig == sc.rig


def test_a_missing_or_non_numeric_signal_is_refused_in_one_line_and_no_file(
        tmp_path, recording, capsys):
    _write_csv(tmp_path / 'no_yaw.csv', recording, ('time', 'V1', 'V2', 'V3', 'V4', 'roll',
                                                    'pitch', 'psi'))
    bad = tmp_path / 'text.csv'
    _write_csv(bad, recording)
    lines = bad.read_text().splitlines()
    cells = lines[5].split(',')
    cells[2] = 'n/a'                      # V2
    lines[5] = ','.join(cells)
    bad.write_text('\n'.join(lines))
    out = tmp_path / 'fit.yaml'
    for path, word in ((tmp_path / 'no_yaw.csv', 'yaw'), (bad, 'V2')):
        capsys.readouterr()
        assert hover_identify.main([str(path), '--out', str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert '\n' not in err and word in err and 'signal' in err, err
        assert not out.exists()
    assert not list(tmp_path.glob('*.tmp'))


def test_without_a_yaw_coast_the_fit_says_so(recording):
    n = int(round(9.8 / DT))             # the doublets only
    short = StepTest(recording.t[:n], recording.volts[:n], recording.angles[:n])
    with pytest.raises(ValueError, match='coast'):
        identify(short, PLANT_PRESETS['quanser'], RigParams(rig='hardware'))
    assert math.isfinite(short.dt)
