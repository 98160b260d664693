"""The claims' verdicts on rows whose answer is known, and the batched runs they use."""

import math
from dataclasses import replace

import numpy as np
import pytest

from hover_afsmc.analysis.claims import CLAIM_BY_KEY, evaluate, judge, NOT_SUPPORTED
from hover_afsmc.analysis.claims import NOT_TESTABLE, SUPPORTED
from hover_afsmc.core.metrics import AXES, BAND
from hover_afsmc.core.params import AfsmcParams, PLANT_PRESETS
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate, simulate_many


def _row(settled, peak=0.0, key='settled_rms_post', yaw_ref=math.radians(2.0), **extra):
    row = {'exit_reason': 'completed', 'ref_peak_yaw': yaw_ref, 'recovery_time': 0.0}
    for a in AXES:
        row[f'{key}_{a}'] = settled
        row[f'settled_peak_all_{a}'] = peak
        row[f'settled_rms_all_{a}'] = settled
        row[f'dev_peak_{a}'] = peak
        row[f'peak_all_{a}'] = peak
        row[f'rms_all_{a}'] = settled
    row.update(extra)
    return row


@pytest.mark.parametrize('subject, baseline, verdict', [
    (0.2 * BAND, 3.0 * BAND, SUPPORTED),
    (0.2 * BAND, 0.9 * BAND, NOT_SUPPORTED),     # the LQR does not fall
    (0.6 * BAND, 1.1 * BAND, NOT_SUPPORTED),     # falls, but not twice the AFSMC
    (1.5 * BAND, 9.0 * BAND, NOT_SUPPORTED),     # the AFSMC does not keep tracking
])
def test_fault_claim_thresholds(subject, baseline, verdict):
    v = judge(CLAIM_BY_KEY['fig6'], _row(subject), _row(baseline))
    assert v.verdict == verdict
    assert v.numbers['subject'] == subject and v.numbers['baseline'] == baseline


def test_a_diverged_baseline_falls_and_a_diverged_subject_does_not_keep_tracking():
    ok, bad = _row(0.1 * BAND), _row(0.1 * BAND, exit_reason='diverged')
    assert judge(CLAIM_BY_KEY['fig7'], ok, bad).verdict == SUPPORTED
    assert judge(CLAIM_BY_KEY['fig7'], bad, _row(5 * BAND)).verdict == NOT_SUPPORTED


def test_yaw_claim_is_not_testable_without_a_yaw_reference():
    zero = _row(0.0, yaw_ref=0.0)
    assert judge(CLAIM_BY_KEY['fig5_yaw'], zero, zero).verdict == NOT_TESTABLE
    rows = [dict(_row(0.0, yaw_ref=0.0), scenario='normal', controller=c)
            for c in ('afsmc', 'lqr')]
    by = {v.claim.key: v.verdict for v in evaluate(rows)}
    assert by['fig5_yaw'] == NOT_TESTABLE and by['fig5_track'] == SUPPORTED
    assert by['fig6'] == NOT_TESTABLE          # no loe_u2 run


def test_yaw_claim_on_a_yaw_square_wave():
    v = judge(CLAIM_BY_KEY['fig5_yaw'], _row(0.01 * BAND), _row(3.3 * BAND))
    assert v.verdict == SUPPORTED


def test_simulate_many_equals_single_runs(scenarios):
    """Designs, plants, references and faults per run, in one batch: equal to simulate()."""
    short = {n: replace(sc, sim=replace(sc.sim, duration=0.6)) for n, sc in scenarios.items()}
    yaw = replace(short['normal'], name='yaw',
                  reference=replace(short['normal'].reference, amplitude=(1.0, -2.0, 2.0)))
    lit = AfsmcParams(surface='e_plus_k_de')
    quanser = replace(short['lip_u2'], name='q', plant=PLANT_PRESETS['quanser'])
    limited = load_scenario('lip_u2_limited')
    limited = replace(limited, sim=replace(limited.sim, duration=0.6))
    runs = [(short['normal'], 'afsmc'), (short['loe_u2'], 'lqr'), (yaw, 'afsmc', lit),
            (short['lip_u2'], 'lqi'), (yaw, 'lqr'), (short['loe_u1'], 'afsmc'),
            (quanser, 'afsmc'), (quanser, 'lqr'), (limited, 'lqi'), (limited, 'afsmc')]
    batch = simulate_many(runs)
    for run, tr in zip(runs, batch):
        sc = run[0] if len(run) == 2 else replace(run[0], afsmc=run[2])
        single = simulate(sc, run[1])
        assert tr.controller == run[1] and tr.scenario == sc.name
        assert np.abs(tr.x - single.x).max() <= 1e-12
        np.testing.assert_array_equal(tr.ref, single.ref)
        assert np.abs(tr.f - single.f).max() <= 1e-12
