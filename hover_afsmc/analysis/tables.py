"""Metrics tables in Markdown and CSV."""

import csv
import math

#: Columns of the summary table: (header, metrics key, scale).  Angles shown in degrees.
SUMMARY_COLUMNS = (
    ('RMS pre roll', 'rms_pre_roll', 'deg'), ('RMS pre pitch', 'rms_pre_pitch', 'deg'),
    ('RMS pre yaw', 'rms_pre_yaw', 'deg'),
    ('RMS post roll', 'rms_post_roll', 'deg'), ('RMS post pitch', 'rms_post_pitch', 'deg'),
    ('RMS post yaw', 'rms_post_yaw', 'deg'),
    ('settled RMS post pitch', 'settled_rms_post_pitch', 'deg'),
    ('settled RMS post yaw', 'settled_rms_post_yaw', 'deg'),
    ('peak post yaw', 'peak_post_yaw', 'deg'),
    ('dev RMS roll', 'dev_rms_roll', 'deg'), ('dev RMS pitch', 'dev_rms_pitch', 'deg'),
    ('dev RMS yaw', 'dev_rms_yaw', 'deg'), ('recovery', 'recovery_time', 's'),
    ('effort RMS', 'effort_rms_all', 'N'),
)


def _fmt(value, unit):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    if isinstance(value, float) and math.isinf(value):
        return 'never'
    if unit == 'deg':
        return f'{math.degrees(value):.3f}'
    return f'{value:.3f}'


def markdown_table(rows, columns=SUMMARY_COLUMNS):
    """Format a Markdown table, one row per run: scenario, controller, then ``columns``."""
    head = ['scenario', 'controller'] + [f'{h} ({u})' for h, _, u in columns]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['scenario'], r['controller']]
        cells += [_fmt(r.get(key), unit) for _, key, unit in columns]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def write_csv(rows, path):
    """Every metric of every run, one row each; angles in rad as computed."""
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, 'w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
