"""The one formatting module of the reports: numbers, cells, Markdown tables, CSV.

Every report (the comparison of runs, the bench's sections, the fault sweep, the
campaign) renders its numbers and tables through these functions, so that one quantity
reads the same everywhere: an angle in degrees with three decimals, ``-`` for none,
``never`` for a time that never came.
"""

import csv
import math
from typing import Any, Callable, List, Mapping, Optional, Sequence, Tuple

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.metrics import AXES


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def deg(v: Optional[float], suffix: str = '') -> str:
    """Format an angle in rad as degrees with 3 decimals, ``-`` for none or NaN."""
    if _missing(v):
        return '-'
    return f'{math.degrees(v):.3f}{suffix}'   # type: ignore[arg-type]


def num(v: Optional[float], spec: str = '.3g', suffix: str = '') -> str:
    """Format a number by ``spec`` with ``suffix``; ``-`` for none or NaN, ``never`` for inf."""
    if _missing(v):
        return '-'
    if math.isinf(v):                          # type: ignore[arg-type]
        return 'never'
    return f'{v:{spec}}{suffix}'


def setting(v: Any) -> str:
    """Format a parameter's value as a parameter file writes it (``[1, 2]``, ``true``)."""
    if isinstance(v, tuple):
        return '[' + ', '.join(f'{x:g}' for x in v) + ']'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    return f'{v:g}' if isinstance(v, float) else str(v)


def interval(p: float, low: float, high: float) -> str:
    """Format a probability and its interval as percentages: ``50.0 % [40.4, 59.6]``."""
    return f'{100 * p:.1f} % [{100 * low:.1f}, {100 * high:.1f}]'


def proportion(k: int, n: int, p: float, low: float, high: float) -> str:
    """Format ``k`` of ``n`` as a percentage with its interval: ``50.0 % [40.4, 59.6] (k/n)``."""
    if n == 0:
        return '-'
    return f'{interval(p, low, high)} ({k}/{n})'


def share(k: int, n: int) -> str:
    """Format ``k`` of ``n`` as a percentage: ``12.5 % (1/8)``; ``-`` for none."""
    return f'{100 * k / n:.1f} % ({k}/{n})' if n else '-'


def worst(row: Mapping[str, Any], key: str) -> Tuple[float, str]:
    """Return (max over axes of ``row[key_axis]``, its axis); NaN and '' if absent."""
    vals = [(row.get(f'{key}_{a}', math.nan), a) for a in AXES]
    vals = [(v, a) for v, a in vals if not math.isnan(v)]
    return max(vals) if vals else (math.nan, '')


def run_cell(row: Optional[Mapping[str, Any]], faulty: bool) -> str:
    """Format a run as settled RMS / peak deviation and its axis / peak applied force (N).

    A faulty run's settled error is after the fault and its peak the deviation from the
    healthy run; a healthy run's are over the whole run.  ``-`` for no run, ``diverged``.
    """
    if row is None:
        return '-'
    if row['exit_reason'] != 'completed':
        return 'diverged'
    s, _ = worst(row, 'settled_rms_post' if faulty else 'settled_rms_all')
    p, axis = worst(row, 'dev_peak' if faulty else 'settled_peak_all')
    return f'{deg(s)} / {deg(p)} {axis} / {row["applied_peak_all"]:.2f}'


def header(cells: Sequence[str]) -> List[str]:
    """Return a Markdown table's header line and its separator."""
    return [row(cells), '|' + '---|' * len(cells)]


def row(cells: Sequence[Any]) -> str:
    """Return one line of a Markdown table."""
    return '| ' + ' | '.join(str(c) for c in cells) + ' |'


def _first(row: Mapping[str, Any], *keys: str) -> Optional[float]:
    """Return the first of ``keys`` whose value in ``row`` is a number other than NaN."""
    for k in keys:
        v = row.get(k)
        if isinstance(v, (int, float)) and not math.isnan(v):
            return v
    return None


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
    + [('fault peak', lambda r: worst(r, 'dev_fault_peak')[0], 'deg'),
       ('step peak', lambda r: worst(r, 'dev_step_peak')[0], 'deg'),
       ('recovery', lambda r: r.get('recovery_time'), 's'),
       ('effort RMS', lambda r: r.get('effort_rms_all'), 'N'),
       ('peak force', lambda r: r.get('force_peak_all'), 'N'),
       ('peak applied', lambda r: r.get('applied_peak_all'), 'N')])


def _cell(value: Any, unit: str) -> str:
    if unit == 'deg' and not (isinstance(value, float) and math.isinf(value)):
        return deg(value)
    return num(value, '.3f')


def markdown_table(rows: Sequence[Mapping[str, Any]],
                   columns: Sequence[Column] = SUMMARY_COLUMNS) -> str:
    """Format a Markdown table, one row per run: scenario, controller, then ``columns``."""
    lines = header(['scenario', 'controller'] + [f'{h} ({u})' for h, _, u in columns])
    for r in rows:
        lines.append(row([r['scenario'], r['controller']]
                         + [_cell(get(r), unit) for _, get, unit in columns]))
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
