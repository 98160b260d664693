"""The report's sections on the two rigs: Markdown tables of :class:`~.rigs.RigResults`.

:func:`~hover_afsmc.analysis.rigs.run_rigs` computes the results; :func:`render` (section
2) and :func:`render_sensitivity` (sections 5 and 6) render them for the report.

Angles in degrees.  A verdict on the hardware rig is judged with one encoder count of
resolution (:func:`~hover_afsmc.analysis.claims.judge`): ``–?`` marks a verdict that is
not decidable on the bench.
"""

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hover_afsmc.analysis import linear_table as lt
from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis import rigs
from hover_afsmc.analysis.claims import Claim, CLAIMS, ENCODER_COUNT, judge, SUPPORTED
from hover_afsmc.analysis.claims import SYMBOL, Verdict
from hover_afsmc.analysis.tables import deg, header, row, run_cell, setting, worst
from hover_afsmc.core.metrics import BAND, SETTLE_TIME


#: The columns of the claims table: (title, case, plant, baseline on that rig).
#: The bench's headline is the `quanser` plant (the Hover's own constants); the `paper`
#: plant is the paper's constants on the bench's parts.
COLUMNS: Tuple[Tuple[str, rigs.RigCase, str, mx.Design], ...] = (
    ('ideal (R1: LQR (44) in N)', rigs.IDEAL, 'paper', mx.LQR),
    ('hardware, `quanser` plant (the bench)', rigs.HARDWARE, 'quanser', rigs.BENCH_LQR),
    ("hardware, `paper` plant (the paper's constants on the bench's parts)", rigs.HARDWARE,
     'paper', rigs.BENCH_LQR),
)


def _nums(v: Verdict, res: rigs.RigResults, case: rigs.RigCase, plant: str,
          subject: mx.Design, baseline: mx.Design) -> str:
    """Return ``subject/baseline`` settled RMS (deg), ``div.`` for a diverged run."""
    var = rigs.claim_variant(v.claim.scenario)
    out = []
    for side, d in (('subject', subject), ('baseline', baseline)):
        row = res.row(case, plant, d, var)
        if row is not None and row['exit_reason'] != 'completed':
            out.append('div.')
        else:
            out.append(deg(v.numbers.get(side)))
    return '/'.join(out)


def verdict_cell(res: rigs.RigResults, claim: Claim, case: rigs.RigCase, plant: str,
                 subject: mx.Design, baseline: mx.Design, band: float = BAND) -> str:
    """Return ``**verdict** a/b``, then its two parts, for one claim under one case and plant.

    The two parts: whether the subject is within the band, and how many times lower its
    error is than the baseline's (a clear win that misses the band reads as one).
    """
    v = res.verdict(claim, case, plant, subject, baseline, band)
    note = ''
    s, b = v.numbers.get('subject', math.nan), v.numbers.get('baseline', math.nan)
    if v.numbers and not any(math.isnan(x) for x in (s, b)):
        if abs(s - b) < ENCODER_COUNT:
            note = ' (within one count)'
    return (f'**{v.verdict}** {_nums(v, res, case, plant, subject, baseline)}{note}'
            f'{_two_parts(res, claim, case, plant, subject, baseline, s, b, band)}')


def _two_parts(res: rigs.RigResults, claim: Claim, case: rigs.RigCase, plant: str,
               subject: mx.Design, baseline: mx.Design, s: float, b: float,
               band: float) -> str:
    """Return ``; band ✓|✗; N× lower than the baseline`` (empty without numbers)."""
    if math.isnan(s):
        return ''
    var = rigs.claim_variant(claim.scenario)
    brow = res.row(case, plant, baseline, var)
    inside = 'within the band' if s < band else 'outside the band'
    if abs(s - band) < case.resolution:
        inside = 'within one count of the band'
    if brow is not None and brow['exit_reason'] != 'completed':
        return f'; {inside}; the baseline diverges'
    if math.isnan(b) or abs(s - b) < ENCODER_COUNT:     # no ratio between equals
        return f'; {inside}'
    ratio = b / s if s > 0 else math.inf
    r = ratio if ratio >= 1 else 1 / ratio
    times = f'{r:.0f}' if r >= 100 else f'{r:.3g}'
    better = f'{times}× {"lower" if ratio >= 1 else "higher"} than the baseline'
    return f'; {inside}; {better}'


def _changes(verdicts: Sequence[Verdict]) -> str:
    first = verdicts[0].verdict
    flips = [f'{title.split(" (")[0]}: {v.verdict}'
             for (title, _, _, _), v in zip(COLUMNS[1:], verdicts[1:]) if v.verdict != first]
    return 'holds on both rigs' if not flips else 'flips (' + '; '.join(flips) + ')'


def summary(res: rigs.RigResults) -> List[Tuple[Claim, List[Verdict]]]:
    """Return each claim with its verdict under each of :data:`COLUMNS` (for the CLI)."""
    return [(c, [res.verdict(c, case, plant, mx.AFSMC, base)
                 for _, case, plant, base in COLUMNS]) for c in CLAIMS]


def claims_markdown(res: rigs.RigResults) -> str:
    """Format the paper's claims under both rigs: against the paper's LQR, and the LQI."""
    head = ['claim', 'baseline'] + [t for t, _, _, _ in COLUMNS] + ['what changes']
    lines = header(head)
    for claim in CLAIMS:
        for base_name in ('LQR', 'LQI'):
            cells, verdicts = [], []
            for _, case, plant, base in COLUMNS:
                b = base if base_name == 'LQR' else mx.LQI
                verdicts.append(res.verdict(claim, case, plant, mx.AFSMC, b))
                cells.append(verdict_cell(res, claim, case, plant, mx.AFSMC, b))
            what = _changes(verdicts)
            label = ('LQR (44) in N; on the bench in volts' if base_name == 'LQR'
                     else 'LQI (matched bandwidth)')
            lines.append(row([f'{claim.figure}: {claim.text}', label] + cells + [what]))
    return '\n'.join(lines)


#: The key rows of the matrix on both rigs: (label, plant, subject, baseline).
KEY_ROWS: Tuple[Tuple[str, str, mx.Design, mx.Design], ...] = (
    ('R1: LQR (44) in N, `paper`', 'paper', mx.AFSMC, rigs.LQR_FORCE),
    ('R2: LQR (44) in volts, `paper`', 'paper', mx.AFSMC, mx.LQR_VOLTS),
    ('R3: LQR (44) in N, `quanser`', 'quanser', mx.AFSMC, rigs.LQR_FORCE),
    ('R4: LQR (44) in volts, `quanser`', 'quanser', mx.AFSMC, mx.LQR_VOLTS),
    ('R1 against the LQR re-designed', 'paper', mx.AFSMC, mx.LQR_PLANT),
    ('R1 against the LQI', 'paper', mx.AFSMC, mx.LQI),
)


def matrix_markdown(res: rigs.RigResults) -> str:
    """Format the matrix's key rows, each claim's cell on the ideal and hardware rig."""
    head = ['reading'] + [f'{c.figure}{" yaw" if c.key == "fig5_yaw" else ""} {rig}'
                          for c in CLAIMS for rig in ('ideal', 'hardware')]
    lines = header(head)
    for label, plant, subj, base in KEY_ROWS:
        cells = []
        for c in CLAIMS:
            for case in (rigs.IDEAL, rigs.HARDWARE):
                # The ideal matrix names the LQR of (44) in N without an override.
                b = mx.LQR if (not case.hardware and base == rigs.LQR_FORCE) else base
                v = res.verdict(c, case, plant, subj, b)
                cells.append(f'{SYMBOL.get(v.verdict, "?")} '
                             f'{_nums(v, res, case, plant, subj, b)}')
        lines.append(row([label] + cells))
    return '\n'.join(lines)


def designs_markdown(res: rigs.RigResults) -> str:
    """Format AFSMC, LQR and LQI side by side on both rigs (settled / peak / force)."""
    cols: List[Tuple[str, rigs.RigCase, str, mx.Design]] = []
    for title, case, plant, lqr in COLUMNS:
        rig = title.split(' (')[0]
        for d in (mx.AFSMC, lqr, mx.LQI):
            cols.append((f'{d.label}, {rig}', case, plant, d))
    lines = header(['run'] + [c[0] for c in cols])
    for name in rigs.CLAIM_SCENARIOS:
        var = rigs.claim_variant(name)
        cells = [run_cell(res.row(case, plant, d, var), var.value is not None)
                 for _, case, plant, d in cols]
        lines.append(row([var.label] + cells))
    return '\n'.join(lines)


def ablation_markdown(res: rigs.RigResults) -> str:
    """Format what each setting of the hardware file does: settled RMS with and without."""
    head = ['setting', 'without'] + [rigs.claim_variant(n).label for n in rigs.CLAIM_SCENARIOS]
    lines = header(head)
    bench = {'afsmc': mx.AFSMC, 'lqi': mx.LQI, 'lqr': mx.LQR_VOLTS}
    for ab in rigs.ablations():
        cells = []
        for name in rigs.CLAIM_SCENARIOS:
            var = rigs.claim_variant(name)
            parts = []
            for plant in rigs.PLANTS:
                with_it = res.row(rigs.HARDWARE, plant, bench[ab.controller], var)
                without = res.row(rigs.HARDWARE, plant, ab.design, var)
                parts.append(f'{_settled(with_it, var)} → {_settled(without, var)}')
            cells.append(' / '.join(parts))
        lines.append(row([f'{ab.controller}: {ab.name} = {setting(ab.setting)}',
                          setting(ab.without)] + cells))
    return '\n'.join(lines)


def _settled(row: Optional[Dict[str, Any]], var: mx.Variant) -> str:
    if row is None:
        return '-'
    if row['exit_reason'] != 'completed':
        return 'div.'
    v, _ = worst(row, 'settled_rms_post' if var.value is not None else 'settled_rms_all')
    return deg(v)


def sensitivity_markdown(res: rigs.RigResults, plant: str) -> str:
    """Format the verdicts against the motor lag and the filter cutoff, with the margins."""
    cases = ([(rigs.TAU_CASES[0], 0.0, 20.0)]
             + [(rigs.HARDWARE, 0.0048, 20.0)]
             + [(c, t, 20.0) for c, t in zip(rigs.TAU_CASES[1:], rigs.TAUS[1:])]
             + [(c, 0.0048, f) for c, f in zip(rigs.CUTOFF_CASES, rigs.CUTOFFS)])
    return _sweep_table(res, plant, cases)


def operating_markdown(res: rigs.RigResults, plant: str) -> str:
    """Format the verdicts against the bias, the rate limit and (14)'s current limit.

    The margins of (14) are those of its linearization, the lag R J / K_m^2 (the current
    limit and the drag are not in a linear loop).
    """
    def tau_of(case: rigs.RigCase) -> float:
        rig = case.scenario('normal').rig
        if rig.motor_model == 'electrical':
            j = rig.motor_inertia + rig.prop_inertia
            return rig.motor_resistance * j / rig.motor_constant ** 2
        return rig.motor_tau
    return _sweep_table(res, plant, [(rigs.HARDWARE, 0.0048, 20.0)] + [
        (c, tau_of(c), 20.0) for c in rigs.OPERATING_CASES])


def _sweep_table(res: rigs.RigResults, plant: str,
                 cases: Sequence[Tuple[rigs.RigCase, float, float]]) -> str:
    """Format the claims' verdicts of sweep cases (case, lag (s), cutoff (Hz)), margins."""
    head = (['case'] + [f'{c.figure}{" yaw" if c.key == "fig5_yaw" else ""} vs LQR volts'
                        for c in CLAIMS] + ['Fig. 7 vs LQI', 'AFSMC PM roll / yaw',
                                            'LQI PM roll / yaw', 'LQR volts PM roll / yaw'])
    lines = header(head)
    fig7 = next(c for c in CLAIMS if c.key == 'fig7')
    for case, tau, cutoff in cases:
        key = (case.key if case is not rigs.HARDWARE
               else 'hardware (τ = 4.8 ms, rate filter 20 Hz)')
        if case.hardware and case is not rigs.HARDWARE and case.key not in res.sweeps:
            continue
        # Near instability a settled RMS says little: a verdict resting on a loop that is
        # unstable or under the minimum margin is flagged, not scored.
        # Each design's loop at the point, once: for the flags and for the margin cells.
        point = {d: lt.point_margins(cutoff, tau, label) for d, label in SWEEP_MARGINS.items()}
        flags = {d: lt.margin_flag(*m) for d, m in point.items()}
        cells = [_short(res, c, case, plant, rigs.BENCH_LQR, sweep_flag(flags, rigs.BENCH_LQR))
                 for c in CLAIMS]
        cells.append(_short(res, fig7, case, plant, mx.LQI, sweep_flag(flags, mx.LQI)))
        cells += [lt.margin_cell(*point[d]) for d in SWEEP_MARGINS]
        lines.append(row([key] + cells))
    return '\n'.join(lines)


#: The designs of the sweep tables, by the label of their bench loop's margins, in the
#: order of the tables' margin columns.
SWEEP_MARGINS: Dict[mx.Design, str] = {mx.AFSMC: 'AFSMC, bench settings',
                                       mx.LQI: 'LQI, bench settings',
                                       rigs.BENCH_LQR: 'LQR (44), volts'}


def sweep_flag(flags: Dict[mx.Design, Optional[str]], baseline: mx.Design) -> Optional[str]:
    """Return the flag of a verdict of the AFSMC against ``baseline`` at one sweep point.

    Parameters
    ----------
    flags : dict
        {design: :func:`hover_afsmc.analysis.linear_table.margin_flag` of its loop there}.
    baseline : Design
        The design the AFSMC is judged against.

    Returns
    -------
    str or None
        ``AFSMC PM 3.0°; LQI unstable, abs(z) ...``: each of the two loops the verdict
        rests on that is near instability; None when neither is.
    """
    why = [f'{d.label} {flags[d]}' for d in (mx.AFSMC, baseline) if flags.get(d)]
    return '; '.join(why) or None


def _short(res: rigs.RigResults, claim: Claim, case: rigs.RigCase, plant: str,
           baseline: mx.Design, flag: Optional[str] = None) -> str:
    """Return ``✓ a/b``: the verdict's symbol and the AFSMC's and baseline's settled RMS.

    ``flag``: why a loop of the verdict is near instability there (:func:`sweep_flag`); a ✓
    is then shown as ``⚠ (flag)``, not scored.
    """
    v = res.verdict(claim, case, plant, mx.AFSMC, baseline)
    symbol = SYMBOL.get(v.verdict, '?')
    if flag and v.verdict == SUPPORTED:
        symbol = f'⚠ ({flag})'
    return f'{symbol} {_nums(v, res, case, plant, mx.AFSMC, baseline)}'


def window_markdown(res: rigs.RigResults) -> str:
    """Format the claims' verdicts for other settle windows and bands, on both rigs."""
    cols = [('ideal', rigs.IDEAL, 'paper', mx.LQR),
            ('bench `quanser`', rigs.HARDWARE, 'quanser', rigs.BENCH_LQR),
            ('bench `paper`', rigs.HARDWARE, 'paper', rigs.BENCH_LQR)]
    head = ['settle window', 'band'] + [f'{c.figure}{" yaw" if c.key == "fig5_yaw" else ""} '
                                        f'{rig}' for c in CLAIMS for rig, _, _, _ in cols]
    lines = header(head)
    for settle, band in rigs.WINDOWS:
        cells = []
        for c in CLAIMS:
            var = rigs.claim_variant(c.scenario)
            for rig, case, plant, base in cols:
                src = res.ideal if not case.hardware else res.hardware
                lab = plant if not case.hardware else case.label(plant)
                a = src.window_rows.get((lab, mx.AFSMC.label, var.label, settle, band))
                b = src.window_rows.get((lab, base.label, var.label, settle, band))
                v = judge(c, a, b, (mx.AFSMC.label, base.label), band, case.resolution)
                default = settle == SETTLE_TIME and band == BAND
                text = f'{SYMBOL.get(v.verdict)} {deg(v.numbers.get("subject"))}/' \
                       f'{deg(v.numbers.get("baseline"))}'
                ref = res.verdict(c, case, plant, mx.AFSMC, base).verdict
                cells.append(f'**{text}**' if v.verdict != ref and not default else text)
        lines.append(row([f'{settle:g} s', f'{math.degrees(band):g}°'] + cells))
    return '\n'.join(lines)


def perturbation_markdown(res: rigs.RigResults) -> str:
    """Format the ideal rig's verdicts under each perturbation; a flip in bold."""
    pert = res.perturbed
    if pert is None:
        return ''
    head = ['check', 'as computed'] + [rigs.PERTURBATIONS[k] for k in rigs.PERTURBATIONS]
    lines = header(head)

    def row_of(label: str, d: mx.Design, var: mx.Variant) -> Optional[Dict[str, Any]]:
        if label == '':
            return res.ideal.row('paper', d, var)
        return pert.row(label, d, var)

    for base in (mx.LQR, mx.LQI):
        for c in CLAIMS:
            var = rigs.claim_variant(c.scenario)
            outs = []
            for label in ('',) + tuple(rigs.PERTURBATIONS):
                v = judge(c, row_of(label, mx.AFSMC, var), row_of(label, base, var),
                          (mx.AFSMC.label, base.label))
                outs.append((v.verdict, f'{SYMBOL.get(v.verdict)} {deg(v.numbers.get("subject"))}'
                             f'/{deg(v.numbers.get("baseline"))}'))
            lines.append(_flag_row(f'{c.figure}{" yaw" if c.key == "fig5_yaw" else ""} '
                                   f'against the {base.label}', outs))
    lim = mx.Variant('lip_u2_limited')
    for d_aw, d_no in ((mx.AFSMC, mx.AFSMC_NO_AW), (mx.LQI, mx.LQI_NO_AW)):
        for kind, key in (('settled RMS', 'settled_rms_post'), ('peak deviation', 'dev_peak')):
            outs = []
            for label in ('',) + tuple(rigs.PERTURBATIONS):
                src = 'limited' if label == '' else label
                a = (res.ideal if label == '' else pert).row(src, d_aw, lim)
                b = (res.ideal if label == '' else pert).row(src, d_no, lim)
                outs.append(_benefit(a, b, key))
            lines.append(_flag_row(f"lip_u2_limited: anti-windup lowers the {d_aw.label}'s "
                                   f'{kind}', outs))
    for name in ('normal', 'yaw_step'):
        outs = []
        for label in ('',) + tuple(rigs.PERTURBATIONS):
            if label == '':
                row = res.ideal.row('paper', mx.AFSMC_LITERAL_AFTER,
                                    rigs.claim_variant(name))
            else:
                row = pert.row(label, mx.AFSMC_LITERAL_AFTER, rigs.claim_variant(name))
            if row is None:
                outs.append(('-', '-'))
            elif row['exit_reason'] != 'completed':
                outs.append(('diverged', f'diverges at {row["duration"]:.2f} s'))
            else:
                s, _ = worst(row, 'settled_rms_all')
                outs.append(('finite', f'finite, {deg(s)}'))
        lines.append(_flag_row(f'R7 (s = e + k ė, update after the output), {name}', outs))
    return '\n'.join(lines)


def bench_perturbation_markdown(res: rigs.RigResults, plant: str) -> str:
    """Format the bench's verdicts under each of its asymmetries on ``plant``; a flip in bold."""
    cases = [c for c in rigs.BENCH_PERTURBATION_CASES if c.key in res.sweeps]
    if not cases:
        return ''
    head = ['check', 'hardware'] + [
        f'{c.key} ({", ".join(o.split(":", 1)[1] for o in c.overrides)})' for c in cases]
    lines = header(head)
    for base in (rigs.BENCH_LQR, mx.LQI):
        for c in CLAIMS:
            outs = []
            for case in [rigs.HARDWARE] + cases:
                v = res.verdict(c, case, plant, mx.AFSMC, base)
                outs.append((v.verdict, _short(res, c, case, plant, base)))
            lines.append(_flag_row(f'{c.figure}{" yaw" if c.key == "fig5_yaw" else ""} '
                                   f'against the {base.label}', outs))
    return '\n'.join(lines)


def _benefit(a: Optional[Dict[str, Any]], b: Optional[Dict[str, Any]], key: str
             ) -> Tuple[str, str]:
    if a is None or b is None:
        return ('-', '-')
    if b['exit_reason'] != 'completed':
        va, _ = worst(a, key)
        return ('yes', f'yes ({deg(va)} against diverged)')
    if a['exit_reason'] != 'completed':
        return ('no', 'no (diverges)')
    va, _ = worst(a, key)
    vb, _ = worst(b, key)
    return ('yes' if va < vb else 'no', f'{"yes" if va < vb else "no"} ({deg(va)} against '
                                        f'{deg(vb)})')


def _flag_row(label: str, outs: List[Tuple[str, str]]) -> str:
    ref = outs[0][0]
    cells = [outs[0][1]] + [f'**{t}** (flips)' if k != ref else t for k, t in outs[1:]]
    return row([label] + cells)


def settings_markdown() -> str:
    """Format the settings file's values, one line each."""
    lines = header(['node', 'parameter', 'value'])
    for node, values in rigs.settings().items():
        for k, v in values.items():
            lines.append(row([node, f'`{k}`', setting(rigs._value(v))]))
    return '\n'.join(lines)


def render(bench: rigs.RigResults) -> List[str]:
    """Return section 2 of the report: the claims on both rigs, the designs, the settings."""
    return [
        '## 2. On the bench: the claims under both rigs', '',
        "`ideal` is the paper's equations as printed; `hardware` the Quanser loop on the bench "
        "(volts, ±24 V amplifier, motor lag 4.8 ms, encoders of 0.044°, Quanser's 20 Hz rate "
        'filter) with the controller settings of `config/rigs/hardware.yaml` below.  The '
        "errors are the true state's.  On the bench the LQR of (44) runs at its design gain, "
        "in volts; the `quanser` plant set is the bench's own constants (yaw torque K_t/K_f "
        "per N, no gyroscopic term), the `paper` set the scenario files'.  A verdict on the "
        'bench is judged with one encoder count of resolution: *not decidable on the bench* '
        '(–?) when every deciding margin is below one count.  Each cell: the verdict, then '
        "the AFSMC's and the baseline's settled RMS (deg).", '',
        claims_markdown(bench), '',
        "### The interpretation matrix's key rows on both rigs", '',
        "At the scenario files' fault sizes (λ = 0.5, ū₂ = +0.5 N); on the bench, the AFSMC "
        "and the LQI with the settings below, each reading's LQR as it reads (44).", '',
        matrix_markdown(bench), '',
        '### AFSMC, LQR and LQI side by side', '',
        'Settled RMS error (worst axis) / peak deviation from the healthy run (healthy: the '
        'settled peak error), its axis / largest applied rotor force (N).', '',
        designs_markdown(bench), '',
        '### The controller settings on the bench, and what each does', '',
        settings_markdown(), '',
        "Each setting undone (the package's default; a boolean negated): the settled RMS "
        'error (worst axis, deg) with it → without it, on the `paper` / `quanser` plant.  '
        'docs/hardware.md says why each is needed.', '',
        ablation_markdown(bench), '']


def render_sensitivity(bench: rigs.RigResults) -> List[str]:
    """Return sections 5 and 6: the sensitivity of the verdicts, the perturbation checks."""
    lines = ['## 5. Sensitivity of the verdicts', '']
    if bench.sweeps:
        for plant in rigs.PLANTS:
            lines += [f'### Motor lag and rate filter, `{plant}` plant', '',
                      'The hardware rig with one stage changed; each claim against the LQR of '
                      "(44) in volts (the bench's), Fig. 7 also against the LQI; the phase "
                      'margins roll / yaw (deg) of the linear loop with the same stages, of '
                      'each controller (bold with its largest abs(z): unstable; ⚠: a phase '
                      f'margin under {lt.MIN_MARGIN:g}°).  A verdict whose AFSMC or baseline '
                      'loop is unstable or under that margin there is flagged ⚠, not scored '
                      '✓.', '',
                      sensitivity_markdown(bench, plant), '',
                      f'### The operating point, `{plant}` plant', '',
                      'The bias voltage, the rate limit on the desired angles, and the motor '
                      'as (14) with the current limit (5 A peak, 3 A continuous; the '
                      'margins: its linearization, a lag R J / K_m², without the limit).', '',
                      operating_markdown(bench, plant), '']
    lines += ['### The settle window and the band', '',
              f'The verdicts with other settle windows (s left out after each reference step; '
              f'{SETTLE_TIME:g} s by default) and bands ({math.degrees(BAND):g}° by default), on '
              'the same runs: the ideal rig (AFSMC against the LQR of (44) in N) and the '
              'hardware rig (`quanser` and `paper` plants, against the LQR in volts).  Bold: '
              'a verdict that '
              "differs from the default window and band's.", '',
              window_markdown(bench), '']
    if bench.perturbed is not None:
        lines += ['## 6. Perturbation checks', '',
                  "The ideal rig's verdicts with a perturbation that breaks an exact "
                  'cancellation (J_φ = J_θ makes ψ = 0 invariant; L L⁻ = I is exact only to '
                  'rounding).  Bold: a result that flips under it.', '',
                  perturbation_markdown(bench), '']
        for plant in rigs.PLANTS:
            table = bench_perturbation_markdown(bench, plant)
            if table:
                lines += [f'On the bench, `{plant}` plant: its asymmetries, none published '
                          "(K_f per rotor, J_φ ≠ J_θ, the yaw bearing, the encoders' zeros).  "
                          'Bold: a verdict that flips under it.', '', table, '']
    return lines
