"""Outputs of a fault sweep: CSV, heatmaps, the AFSMC-LQR difference map, a summary.

As every report: :func:`compute` makes the summary's data from the rows, :func:`render`
its Markdown, :func:`figures` its images.
"""

import csv
from dataclasses import dataclass, field
import math
import pathlib
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.analysis.plots import plt
from hover_afsmc.analysis.tables import header, row
from hover_afsmc.core._types import StrPath
from hover_afsmc.core.metrics import BAND

#: A row of the sweep: a grid point's fields and its metrics (:func:`.sweep.run_sweep`).
_Row = Mapping[str, Any]
#: One map: actuators, fault values, deviation RMS (deg) (actuator, value), diverged.
_Map = Tuple[List[int], List[float], npt.NDArray[np.float64], npt.NDArray[np.bool_]]

FIELDS = ('controller', 'actuator', 'mode', 'value', 'onset', 'amplitude', 'bounded',
          'diverged_at', 'dev_rms', 'dev_peak', 'peak_error', 'recovery')
MODE_TITLES = {'loe': ('loss of effectiveness', 'lambda (-)'),
               'lip': ('lock-in-place', 'stuck force (N); "hold": the force held at the fault')}


def write_csv(rows: Sequence[_Row], path: StrPath) -> None:
    """One row per grid point; angles in rad, times in s."""
    with open(path, 'w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in FIELDS})


def _matrix(rows: Sequence[_Row], controller: str, mode: str, onset: float, amplitude: float
            ) -> Optional[_Map]:
    sel = [r for r in rows if r['controller'] == controller and r['mode'] == mode
           and r['onset'] == onset and r['amplitude'] == amplitude]
    if not sel:
        return None
    values = sorted({r['value'] for r in sel}, key=lambda v: (not math.isnan(v), v))
    acts = sorted({r['actuator'] for r in sel})
    z = np.full((len(acts), len(values)), np.nan)
    div = np.zeros_like(z, dtype=bool)
    for r in sel:
        j = next(i for i, v in enumerate(values)
                 if (math.isnan(v) and math.isnan(r['value'])) or v == r['value'])
        i = acts.index(r['actuator'])
        z[i, j] = math.degrees(r['dev_rms']) if r['bounded'] else np.nan
        div[i, j] = not r['bounded']
    return acts, values, z, div


def _ticks(values: Sequence[float]) -> List[str]:
    return ['hold' if math.isnan(v) else f'{v:.3g}' for v in values]


def _label(ax: Any, values: Sequence[float], acts: Sequence[int], mode: str) -> None:
    """Tick and label a map's axes: fault values across, actuators up."""
    ax.set_xticks(range(len(values)), _ticks(values), rotation=60, fontsize=7)
    ax.set_yticks(range(len(acts)), [f'u{a}' for a in acts])
    ax.set_xlabel(MODE_TITLES[mode][1])


def _save(fig: Any, path: pathlib.Path) -> str:
    """Lay out, write and close a figure; return the file name."""
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def heatmaps(rows: Sequence[_Row], out_dir: StrPath) -> List[str]:
    """Write one heatmap per controller, mode, onset and amplitude; returns file names."""
    out = pathlib.Path(out_dir)
    names = []
    keys = sorted({(r['controller'], r['mode'], r['onset'], r['amplitude']) for r in rows})
    for ctrl, mode, onset, amp in keys:
        # Never None: the keys come from the rows.
        acts, values, z, div = _matrix(rows, ctrl, mode, onset, amp)  # type: ignore[misc]
        fig, ax = plt.subplots(figsize=(max(5, 0.5 * len(values) + 2), 0.6 * len(acts) + 2))
        im = ax.imshow(z, aspect='auto', cmap='viridis', origin='lower')
        fig.colorbar(im, ax=ax, label='deviation from healthy run, RMS (deg)')
        for i, j in zip(*np.nonzero(div)):
            ax.plot(j, i, 'rx', ms=10, mew=2)
        _label(ax, values, acts, mode)
        ax.set_title(f'{ctrl.upper()}: {MODE_TITLES[mode][0]}, onset {onset:g} s, amplitude '
                     f'{amp:g} deg (x: diverged)', fontsize=9)
        names.append(_save(fig, out / f'heatmap_{ctrl}_{mode}_t{onset:g}_a{amp:g}.png'))
    return names


def difference_maps(rows: Sequence[_Row], out_dir: StrPath) -> List[str]:
    """AFSMC minus LQR deviation (deg); negative: AFSMC holds closer to healthy."""
    out = pathlib.Path(out_dir)
    names = []
    keys = sorted({(r['mode'], r['onset'], r['amplitude']) for r in rows})
    for mode, onset, amp in keys:
        a = _matrix(rows, 'afsmc', mode, onset, amp)
        q = _matrix(rows, 'lqr', mode, onset, amp)
        if a is None or q is None:
            continue
        acts, values, za, da = a
        _, _, zq, dq = q
        diff = za - zq
        lim = np.nanmax(np.abs(diff)) if np.isfinite(diff).any() else 1.0
        fig, axes = plt.subplots(1, 3, figsize=(15, 0.6 * len(acts) + 2.5))
        for ax, data, label, d in ((axes[0], za, 'AFSMC', da), (axes[1], zq, 'LQR', dq)):
            im = ax.imshow(data, aspect='auto', cmap='viridis', origin='lower')
            fig.colorbar(im, ax=ax, label='deviation RMS (deg)')
            for i, j in zip(*np.nonzero(d)):
                ax.plot(j, i, 'rx', ms=8, mew=2)
            ax.set_title(label)
        im = axes[2].imshow(diff, aspect='auto', cmap='RdBu_r', origin='lower',
                            vmin=-lim or -1, vmax=lim or 1)
        fig.colorbar(im, ax=axes[2], label='AFSMC - LQR (deg)')
        axes[2].set_title('difference (blue: AFSMC better)')
        for ax in axes:
            _label(ax, values, acts, mode)
        fig.suptitle(f'{MODE_TITLES[mode][0]}, onset {onset:g} s, amplitude {amp:g} deg')
        names.append(_save(fig, out / f'difference_{mode}_t{onset:g}_a{amp:g}.png'))
    return names


@dataclass
class SweepSummary:
    """What a sweep's summary says, computed from its rows (:func:`compute`).

    Attributes
    ----------
    band : float
        The band a fault is held within, deviation RMS after the fault (rad).
    totals : list of tuple
        Per controller and mode: (controller, mode, points, bounded, holds, worst
        deviation RMS of the bounded points (rad; NaN if none)).
    ranges : list of tuple
        Per controller, mode and actuator: (controller, mode, actuator, points, the fault
        values it holds at, sorted; NaN: "hold").
    versus : tuple of int, optional
        (faults run with both, AFSMC deviates less, LQR less), if both were run.

    """

    band: float
    totals: List[Tuple[str, str, int, int, int, float]] = field(default_factory=list)
    ranges: List[Tuple[str, str, int, int, List[float]]] = field(default_factory=list)
    versus: Optional[Tuple[int, int, int]] = None


def _holds(r: _Row, band: float) -> bool:
    return bool(r['bounded'] and math.degrees(r['dev_rms']) < math.degrees(band))


def compute(rows: Sequence[_Row]) -> SweepSummary:
    """Return the fault region each controller survives, and where one beats the other."""
    out = SweepSummary(BAND)
    controllers = sorted({r['controller'] for r in rows})
    modes = sorted({r['mode'] for r in rows})
    for ctrl in controllers:
        for mode in modes:
            sel = [r for r in rows if r['controller'] == ctrl and r['mode'] == mode]
            if not sel:
                continue
            bounded = [r for r in sel if r['bounded']]
            holds = [r for r in bounded if _holds(r, BAND)]
            worst = max((r['dev_rms'] for r in bounded), default=math.nan)
            out.totals.append((ctrl, mode, len(sel), len(bounded), len(holds), worst))
    for ctrl in controllers:
        for mode in modes:
            for a in sorted({r['actuator'] for r in rows}):
                sel = [r for r in rows if r['controller'] == ctrl and r['mode'] == mode
                       and r['actuator'] == a]
                if sel:
                    ok = [r['value'] for r in sel if _holds(r, BAND)]
                    out.ranges.append((ctrl, mode, a, len(sel),
                                       sorted(ok, key=lambda v: (not math.isnan(v), v))))
    pairs: Dict[Tuple[Any, ...], Dict[str, _Row]] = {}
    for r in rows:
        key = (r['actuator'], r['mode'], r['value'] if not math.isnan(r['value']) else 'hold',
               r['onset'], r['amplitude'])
        pairs.setdefault(key, {})[r['controller']] = r
    both = [p for p in pairs.values() if 'afsmc' in p and 'lqr' in p]
    if both:
        def score(r: _Row) -> float:
            return r['dev_rms'] if r['bounded'] else math.inf
        out.versus = (len(both), sum(score(p['afsmc']) < score(p['lqr']) for p in both),
                      sum(score(p['lqr']) < score(p['afsmc']) for p in both))
    return out


def render(result: SweepSummary, images: Sequence[str], options: str) -> str:
    """Return the summary as Markdown: the tables, the comparison and the images."""
    band = math.degrees(result.band)
    lines = ['# Fault sweep', '', f'Grid: {options}', '',
             f'"Holds" means the loop stayed bounded and its deviation from the healthy run '
             f'stayed under {band:g} deg RMS after the fault.', '']
    lines += header(['controller', 'mode', 'points', 'bounded', 'holds',
                     'worst deviation (deg)'])
    for ctrl, mode, n, bounded, holds, worst in result.totals:
        lines.append(row([ctrl, mode, n, bounded, holds, f'{math.degrees(worst):.3f}']))
    lines += ['', '## Per actuator: the range that holds', '']
    for ctrl, mode, a, n, ok in result.ranges:
        text = ', '.join(_ticks(ok)) or 'none'
        lines.append(f'- {ctrl} {mode} u{a}: holds at {len(ok)}/{n}: {text}')
    if result.versus is not None:
        n, a_better, q_better = result.versus
        lines += ['', '## AFSMC against LQR', '',
                  f'Of {n} faults run with both: AFSMC deviates less at {a_better}, '
                  f'LQR at {q_better}, equal at {n - a_better - q_better}.']
    lines += ['', '## Images', ''] + [f'![{n}]({n})' for n in images]
    return '\n'.join(lines) + '\n'


def figures(rows: Sequence[_Row], out_dir: StrPath) -> List[str]:
    """Write the heatmaps and the difference maps; return their file names."""
    return heatmaps(rows, out_dir) + difference_maps(rows, out_dir)
