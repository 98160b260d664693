"""The report: sections in order, the matrix helpers on a small batch."""

from dataclasses import replace

import pytest

from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis.claims import CLAIM_BY_KEY
from hover_afsmc.analysis.report import compare, flip_conditions, matrix_table
from hover_afsmc.core.simulator import simulate


class _Run:
    def __init__(self, sc, controller):
        self.scenario, self.controller = sc.name, controller
        self.trajectory = simulate(sc, controller)
        self.fault_time = sc.fault_time
        self.label = f'{sc.name}/{controller}'


def _short(sc, duration=10.6):
    return replace(sc, sim=replace(sc.sim, duration=duration))


# slow: the report records the source's revision (git, a process).
@pytest.mark.slow
def test_report_sections_in_order_without_the_offline_parts(scenarios, tmp_path):
    runs = [_Run(_short(scenarios[n]), c) for n in ('normal', 'lip_u2') for c in ('afsmc', 'lqr')]
    rows, verdicts = compare(runs, tmp_path, offline=False)
    text = (tmp_path / 'report.md').read_text()
    order = [text.index(h) for h in ("## 1. The paper's claims", '## 8. Figures',
                                     '## 9. Metrics of the recorded runs',
                                     '## 10. What made this report')]
    assert order == sorted(order)
    assert 'Interpretation matrix' not in text and 'On the bench' not in text
    for name in ('attitude_normal.png', 'attitude_lip_u2.png', 'forces_lip_u2_afsmc.png',
                 'peak_forces.png', 'metrics.csv'):
        assert (tmp_path / name).stat().st_size > 0
    # 10.6 s runs are not the scenarios' full 30 s: no verdict is taken from them.
    assert all(v.source == '' for v in verdicts)
    assert {r['scenario'] for r in rows} == {'normal', 'lip_u2'}


def test_matrix_helpers_on_a_small_batch():
    lip = _short(mx.variant_scenario(mx.Variant('lip_u2', 0.5)), 11.5)
    held = _short(mx.variant_scenario(mx.Variant('lip_u2', mx.HELD)), 11.5)
    assert lip.faults[0].stuck_at == 0.5 and held.faults[0].stuck_at is None
    result = mx.run_designs([(d, sc) for d in (mx.AFSMC, mx.LQR) for sc in (lip, held)],
                            'paper')
    assert result.runs == 6                     # and the healthy twin of each design
    assert result.row('paper', mx.LQR, mx.Variant('normal')) is not None
    claim = CLAIM_BY_KEY['fig7']
    v = result.verdict(claim, mx.READINGS[0], mx.Variant('lip_u2', 0.5))
    assert v.verdict in ('supported', 'not supported') and 'LQR (44)' in v.evidence
    table = matrix_table(result)
    assert table.count('\n') == len(mx.READINGS) + 2 + 1 and '·' in table
    assert isinstance(flip_conditions(claim, v, result), str)


def test_variants_and_presets():
    q = mx.variant_scenario(mx.Variant('loe_u2', 0.25), 'quanser')
    assert q.plant.K_p == pytest.approx(0.1188) and q.faults[0].effectiveness == 0.25
    assert q.name == 'loe_u2 lambda=0.25'
    assert mx.default_variant('lip_u2') == mx.Variant('lip_u2', 0.5)
    assert mx.default_variant('lip_u2_hold') == mx.Variant('lip_u2_hold', mx.HELD)
