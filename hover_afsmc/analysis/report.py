"""The comparison of runs: metrics table, figures and the paper's claims, as Markdown."""

import pathlib

from hover_afsmc.analysis.claims import evaluate, TRACK_BAND
from hover_afsmc.analysis.plots import attitude_figure, forces_figure
from hover_afsmc.analysis.tables import markdown_table, write_csv
from hover_afsmc.core.metrics import run_metrics
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.scenario import load_scenario

FIGURE_OF = {'normal': 5, 'loe_u2': 6, 'lip_u2': 7, 'loe_u1': 8}
ORDER = ('normal', 'loe_u2', 'lip_u2', 'loe_u1')


def _edges(scenario_name, duration):
    try:
        sc = load_scenario(scenario_name)
    except Exception:   # noqa: B902 - a user's scenario file may be gone; no edges then
        return []
    return SquareWave(sc.reference).edges(duration)


def compare(runs, out_dir, title='hover_afsmc: comparison of runs', source=''):
    """Write metrics.md, metrics.csv, the figures and report.md; return (rows, verdicts).

    Parameters
    ----------
    runs : list
        Objects with ``scenario``, ``controller``, ``trajectory`` and ``fault_time``
        (:class:`~hover_afsmc.analysis.bags.RecordedRun`).

    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    healthy = {r.controller: r.trajectory for r in runs if r.scenario == 'normal'}
    rows = []
    key = {s: i for i, s in enumerate(ORDER)}
    runs = sorted(runs, key=lambda r: (key.get(r.scenario, 99), r.scenario, r.controller))
    for r in runs:
        t_fault = r.fault_time if r.fault_time is not None else (
            10.0 if r.scenario == 'normal' else None)
        duration = float(r.trajectory.t[-1]) if len(r.trajectory.t) else 0.0
        m = run_metrics(r.trajectory, healthy.get(r.controller) if r.scenario != 'normal'
                        else None, t_fault, _edges(r.scenario, duration))
        m['scenario'] = r.scenario
        rows.append(m)
    table = markdown_table(rows)
    (out / 'metrics.md').write_text(table + '\n')
    write_csv(rows, out / 'metrics.csv')
    images = []
    for scen in dict.fromkeys(r.scenario for r in runs):
        group = {r.controller: r.trajectory for r in runs if r.scenario == scen}
        fault = next((r.fault_time for r in runs if r.scenario == scen), None)
        fig = FIGURE_OF.get(scen)
        name = f'attitude_{scen}.png'
        attitude_figure(group, out / name, f'{scen}' + (f' (paper Fig. {fig})' if fig else ''),
                        fault)
        images.append((f'{scen}: roll, pitch and yaw', name))
        for c, tr in sorted(group.items()):
            fname = f'forces_{scen}_{c}.png'
            forces_figure(tr, out / fname, f'{scen} / {c}: rotor forces', fault)
            images.append((f'{scen} / {c}: rotor forces commanded and applied', fname))
    verdicts = evaluate(rows)
    lines = [f'# {title}', '']
    if source:
        lines += [source, '']
    lines += ["## The paper's claims", '',
              f'Thresholds: tracking means a settled RMS error below {TRACK_BAND * 57.29578:.1f}'
              ' deg (1 s after each reference step left out); obvious errors mean at '
              'least that and twice the AFSMC error.', '',
              '| figure | claim | verdict | numbers |', '|---|---|---|---|']
    for v in verdicts:
        lines.append(f'| {v.figure} | {v.claim} | **{v.verdict}** | {v.evidence} |')
    lines += ['', '## Metrics (angles in degrees)', '', table, '', '## Figures', '']
    for caption, name in images:
        lines += [f'### {caption}', '', f'![{caption}]({name})', '']
    (out / 'report.md').write_text('\n'.join(lines))
    return rows, verdicts
