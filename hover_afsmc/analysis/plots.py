"""Figures in the layout of the paper's Figures 5-8, and rotor-force plots (PNG)."""

import math
from typing import Mapping, Optional, Tuple, TYPE_CHECKING

import matplotlib
import numpy as np
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 - the backend must be chosen first

if TYPE_CHECKING:     # for the annotations only
    from hover_afsmc.core._types import StrPath
    from hover_afsmc.core.simulator import Trajectory

COLOURS = {'afsmc': '#d62728', 'lqr': '#1f77b4', 'lqi': '#2ca02c', 'LQR re-designed': '#9467bd',
           'LQI': '#2ca02c', 'AFSMC': '#d62728', 'LQR (44)': '#1f77b4'}
LABELS = {'afsmc': 'AFSMC', 'lqr': 'LQR', 'lqi': 'LQI'}
AXES = ('roll', 'pitch', 'yaw')


def _stack_layout(fig: 'matplotlib.figure.Figure') -> None:
    """Place a column of axes that share x, with a title above: fixed margins (in inches).

    Not tight_layout: it draws each figure once more to find the same place.
    """
    height = fig.get_figheight()
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.55 / height, top=1 - 0.5 / height,
                        hspace=0.12)


def attitude_figure(runs: Mapping[str, 'Trajectory'], path: 'StrPath', title: str,
                    fault_time: Optional[float] = None) -> None:
    """Roll, pitch, yaw against time: reference, then each controller; fault marked.

    Parameters
    ----------
    runs : dict
        controller name -> Trajectory (same scenario).
    path : path
        PNG to write.

    """
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    ref_drawn = False
    for name, tr in sorted(runs.items()):
        for i, ax in enumerate(axes):
            if not ref_drawn:
                ax.plot(tr.t, np.degrees(tr.ref[:, i]), 'k--', lw=1.0,
                        label='reference')
            ax.plot(tr.t, np.degrees(tr.x[:, 2 * i]), lw=1.1,
                    color=COLOURS.get(name), label=LABELS.get(name, name))
        ref_drawn = True
    for i, ax in enumerate(axes):
        ax.set_ylabel(f'{AXES[i]} (deg)')
        ax.grid(alpha=0.3)
        if fault_time is not None:
            ax.axvline(fault_time, color='grey', lw=1.0, ls=':')
    if fault_time is not None:
        axes[0].annotate('fault', (fault_time, axes[0].get_ylim()[1]), fontsize=8,
                         color='grey', ha='left', va='top')
    axes[0].legend(loc='upper right', fontsize=8, ncol=3)
    axes[-1].set_xlabel('time (s)')
    fig.suptitle(title)
    _stack_layout(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def forces_figure(tr: 'Trajectory', path: 'StrPath', title: str,
                  fault_time: Optional[float] = None) -> None:
    """Rotor forces u1..u4: commanded (before faults) and applied (after), in N."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    names = ('u1 (right)', 'u2 (front)', 'u3 (left)', 'u4 (back)')
    for i, ax in enumerate(axes):
        ax.plot(tr.t, tr.u[:, i], lw=1.0, label='commanded')
        ax.plot(tr.t, tr.f[:, i], lw=1.0, ls='--', label='applied')
        ax.set_ylabel(f'{names[i]} (N)')
        ax.grid(alpha=0.3)
        if fault_time is not None:
            ax.axvline(fault_time, color='grey', lw=1.0, ls=':')
    axes[0].legend(loc='upper right', fontsize=8)
    axes[-1].set_xlabel('time (s)')
    fig.suptitle(title)
    _stack_layout(fig)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def peak_forces_figure(groups: Mapping[str, Mapping[str, Tuple[float, float]]], path: 'StrPath',
                       title: str) -> None:
    """Draw grouped bars of the largest commanded and applied rotor force per run.

    Parameters
    ----------
    groups : dict
        scenario -> {controller label: (commanded peak, applied peak)} (N).
    path : path
        PNG to write.

    """
    scen = list(groups)
    names = list(dict.fromkeys(n for g in groups.values() for n in g))
    width = 0.8 / max(len(names), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(scen) + 2), 4.0))
    for j, name in enumerate(names):
        xs = [i + (j - (len(names) - 1) / 2) * width for i in range(len(scen))]
        cmd = [groups[s].get(name, (math.nan, math.nan))[0] for s in scen]
        app = [groups[s].get(name, (math.nan, math.nan))[1] for s in scen]
        colour = COLOURS.get(name)
        ax.bar(xs, cmd, width * 0.95, color=colour, alpha=0.35,
               label=f'{LABELS.get(name, name)} commanded')
        ax.bar(xs, app, width * 0.55, color=colour, label=f'{LABELS.get(name, name)} applied')
    ax.set_xticks(range(len(scen)))
    ax.set_xticklabels(scen, rotation=20, ha='right', fontsize=8)
    ax.set_ylabel('peak |F_i| (N)')
    ax.grid(alpha=0.3, axis='y')
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
