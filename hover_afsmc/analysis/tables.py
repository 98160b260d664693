"""Metrics tables in Markdown and CSV, and the formatting every report shares."""

import csv
import math
from typing import Any, Callable, List, Mapping, Optional, Sequence, Tuple

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.metrics import AXES


def deg(v: Optional[float], suffix: str = '') -> str:
    """Format an angle in rad as degrees with 3 decimals, ``-`` for none or NaN."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return '-'
    return f'{math.degrees(v):.3f}{suffix}'


def _first(row: Mapping[str, Any], *keys: str) -> Optional[float]:
    """Return the first of ``keys`` whose value in ``row`` is a number other than NaN."""
    for k in keys:
        v = row.get(k)
        if isinstance(v, (int, float)) and not math.isnan(v):
            return v
    return None


def _worst(row: Mapping[str, Any], stem: str) -> Optional[float]:
    vals: List[Any] = [row.get(f'{stem}_{a}') for a in AXES]
    vals = [v for v in vals if isinstance(v, float) and not math.isnan(v)]
    return max(vals) if vals else None


#: Columns of the summary table: (header, function of a metrics row, unit).  The settled
#: errors are after the fault for a faulty run, over the whole run for a healthy one.
def _settled(stat: str, axis: str) -> Callable[[Mapping[str, Any]], Optional[float]]:
    return lambda r: _first(r, f'settled_{stat}_post_{axis}', f'settled_{stat}_all_{axis}')


#: A column: (header, the value of a metrics row, unit).
Column = Tuple[str, Callable[[Mapping[str, Any]], Any], str]

SUMMARY_COLUMNS: Tuple[Column, ...] = tuple(
    [(f'settled RMS {a}', _settled('rms', a), 'deg') for a in AXES]
    + [(f'settled peak {a}', _settled('peak', a), 'deg') for a in AXES]
    + [(f'dev RMS {a}', (lambda r, a=a: r.get(f'dev_rms_{a}')), 'deg') for a in AXES]
    + [(f'dev peak {a}', (lambda r, a=a: r.get(f'dev_peak_{a}')), 'deg') for a in AXES]
    + [('fault peak', lambda r: _worst(r, 'dev_fault_peak'), 'deg'),
       ('step peak', lambda r: _worst(r, 'dev_step_peak'), 'deg'),
       ('recovery', lambda r: r.get('recovery_time'), 's'),
       ('effort RMS', lambda r: r.get('effort_rms_all'), 'N'),
       ('peak force', lambda r: r.get('force_peak_all'), 'N'),
       ('peak applied', lambda r: r.get('applied_peak_all'), 'N')])


def _fmt(value: Any, unit: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    if isinstance(value, float) and math.isinf(value):
        return 'never'
    if unit == 'deg':
        return f'{math.degrees(value):.3f}'
    return f'{value:.3f}'


def markdown_table(rows: Sequence[Mapping[str, Any]],
                   columns: Sequence[Column] = SUMMARY_COLUMNS) -> str:
    """Format a Markdown table, one row per run: scenario, controller, then ``columns``."""
    head = ['scenario', 'controller'] + [f'{h} ({u})' for h, _, u in columns]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['scenario'], r['controller']]
        cells += [_fmt(get(r), unit) for _, get, unit in columns]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def write_csv(rows: Sequence[Mapping[str, Any]], path: StrPath) -> None:
    """Every metric of every run, one row each; angles in rad as computed."""
    keys: List[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, 'w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
