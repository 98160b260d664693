"""Outputs of a fault sweep: CSV, heatmaps, the AFSMC-LQR difference map, a summary."""

import csv
import math
import pathlib
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.analysis.plots import plt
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


def summary(rows: Sequence[_Row], images: Sequence[str], options: str) -> str:
    """Markdown: the fault region each controller survives, and where one beats the other."""
    band = math.degrees(BAND)
    lines = ['# Fault sweep', '', f'Grid: {options}', '',
             f'"Holds" means the loop stayed bounded and its deviation from the healthy run '
             f'stayed under {band:g} deg RMS after the fault.', '',
             '| controller | mode | points | bounded | holds | worst deviation (deg) |',
             '|---|---|---|---|---|---|']
    for ctrl in sorted({r['controller'] for r in rows}):
        for mode in sorted({r['mode'] for r in rows}):
            sel = [r for r in rows if r['controller'] == ctrl and r['mode'] == mode]
            if not sel:
                continue
            bounded = [r for r in sel if r['bounded']]
            holds = [r for r in bounded if math.degrees(r['dev_rms']) < band]
            worst = max((math.degrees(r['dev_rms']) for r in bounded), default=math.nan)
            lines.append(f'| {ctrl} | {mode} | {len(sel)} | {len(bounded)} | {len(holds)} | '
                         f'{worst:.3f} |')
    lines += ['', '## Per actuator: the range that holds', '']
    for ctrl in sorted({r['controller'] for r in rows}):
        for mode in sorted({r['mode'] for r in rows}):
            for a in sorted({r['actuator'] for r in rows}):
                sel = [r for r in rows if r['controller'] == ctrl and r['mode'] == mode
                       and r['actuator'] == a]
                if not sel:
                    continue
                ok = [r['value'] for r in sel if r['bounded']
                      and math.degrees(r['dev_rms']) < band]
                text = ', '.join('hold' if math.isnan(v) else f'{v:.3g}' for v in sorted(
                    ok, key=lambda v: (not math.isnan(v), v))) or 'none'
                lines.append(f'- {ctrl} {mode} u{a}: holds at {len(ok)}/{len(sel)}: {text}')
    pairs: Dict[Tuple[Any, ...], Dict[str, _Row]] = {}
    for r in rows:
        key = (r['actuator'], r['mode'], r['value'] if not math.isnan(r['value']) else 'hold',
               r['onset'], r['amplitude'])
        pairs.setdefault(key, {})[r['controller']] = r
    both = [p for p in pairs.values() if 'afsmc' in p and 'lqr' in p]
    if both:
        def score(r: _Row) -> float:
            return r['dev_rms'] if r['bounded'] else math.inf
        a_better = sum(score(p['afsmc']) < score(p['lqr']) for p in both)
        q_better = sum(score(p['lqr']) < score(p['afsmc']) for p in both)
        lines += ['', '## AFSMC against LQR', '',
                  f'Of {len(both)} faults run with both: AFSMC deviates less at {a_better}, '
                  f'LQR at {q_better}, equal at {len(both) - a_better - q_better}.']
    lines += ['', '## Images', ''] + [f'![{n}]({n})' for n in images]
    return '\n'.join(lines) + '\n'
