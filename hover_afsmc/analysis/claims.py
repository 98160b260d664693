"""The paper's claims, stated as tests on measured metrics, with verdicts and numbers.

Thresholds: an error "almost without error" / "keeps tracking" is a settled RMS below
``TRACK_BAND`` (0.1 deg, the recovery band of the metrics); "obvious tracking errors"
means a settled RMS after the fault of at least ``TRACK_BAND`` and at least twice the
AFSMC's.  The settled error leaves out 1 s after each reference step (the step transients
would otherwise dominate every RMS).
"""

from dataclasses import dataclass
import math

TRACK_BAND = math.radians(0.1)
AXES = ('roll', 'pitch', 'yaw')
FAULT_FIGURES = {'loe_u2': 6, 'lip_u2': 7, 'loe_u1': 8}


@dataclass
class Verdict:
    """One claim, whether the runs support it, and the numbers behind the answer."""

    figure: str
    claim: str
    verdict: str            # 'supported', 'partly supported', 'not supported', 'no data'
    evidence: str


def _deg(v):
    return f'{math.degrees(v):.3f} deg'


def _worst(row, key):
    return max(row[f'{key}_{a}'] for a in AXES)


def evaluate(rows):
    """Evaluate every claim on metrics rows (dicts from ``run_metrics``)."""
    by = {(r['scenario'].replace('_healthy', ''), r['controller']): r for r in rows}
    out = []
    a, q = by.get(('normal', 'afsmc')), by.get(('normal', 'lqr'))
    if a and q:
        ok_a = _worst(a, 'settled_rms_all') < TRACK_BAND
        ok_q = _worst(q, 'settled_rms_all') < TRACK_BAND
        out.append(Verdict(
            'Fig. 5', 'Healthy: both controllers track the reference.',
            'supported' if ok_a and ok_q else 'partly supported' if ok_a or ok_q
            else 'not supported',
            f'worst settled RMS error: AFSMC {_deg(_worst(a, "settled_rms_all"))}, '
            f'LQR {_deg(_worst(q, "settled_rms_all"))} (band {_deg(TRACK_BAND)}); '
            f'RMS incl. steps roll AFSMC {_deg(a["rms_all_roll"])}, '
            f'LQR {_deg(q["rms_all_roll"])}'))
        ya, yq = a['rms_all_yaw'], q['rms_all_yaw']
        afsmc_clean = ya < TRACK_BAND / 2
        lqr_worse = yq >= TRACK_BAND / 2 and yq > 2 * ya
        out.append(Verdict(
            'Fig. 5', 'Healthy: AFSMC tracks yaw almost without error, LQR cannot.',
            'supported' if afsmc_clean and lqr_worse else 'not supported',
            f'yaw RMS error AFSMC {_deg(ya)}, LQR {_deg(yq)}'
            + ('' if lqr_worse else ': LQR tracks yaw about as well')))
    else:
        out.append(Verdict('Fig. 5', 'Healthy runs of both controllers.', 'no data',
                           'no normal run of both controllers among the bags'))
    for scen, fig in FAULT_FIGURES.items():
        a, q = by.get((scen, 'afsmc')), by.get((scen, 'lqr'))
        if not (a and q):
            out.append(Verdict(f'Fig. {fig}', f'{scen}: AFSMC keeps tracking, LQR falls.',
                               'no data', 'this scenario was not run with both controllers'))
            continue
        sa, sq = _worst(a, 'settled_rms_post'), _worst(q, 'settled_rms_post')
        if math.isnan(sa) or math.isnan(sq):
            out.append(Verdict(f'Fig. {fig}', f'{scen}: AFSMC keeps tracking, LQR falls.',
                               'no data', 'the runs end before the fault has settled'))
            continue
        da = max(a.get(f'dev_rms_{x}', math.nan) for x in AXES)
        dq = max(q.get(f'dev_rms_{x}', math.nan) for x in AXES)
        keeps = sa < TRACK_BAND
        falls = sq >= TRACK_BAND and sq > 2 * sa
        verdict = ('supported' if keeps and falls else
                   'partly supported: AFSMC keeps tracking, LQR does not fall' if keeps else
                   'partly supported: LQR falls, AFSMC does not keep tracking' if falls else
                   'not supported')
        out.append(Verdict(
            f'Fig. {fig}', f'{scen}: after the fault at 10 s AFSMC keeps tracking while LQR '
                           'falls with obvious tracking errors.', verdict,
            f'worst settled RMS after the fault: AFSMC {_deg(sa)}, LQR {_deg(sq)}; '
            f'deviation from the healthy run (RMS, worst axis): AFSMC {_deg(da)}, '
            f'LQR {_deg(dq)}; recovery: AFSMC {_fmt_rec(a)}, LQR {_fmt_rec(q)}'))
    return out


def _fmt_rec(row):
    v = row.get('recovery_time')
    if v is None:
        return '-'
    return 'never' if math.isinf(v) else f'{v:.2f} s'
