"""The linear analysis of the report: loop gains and closed-loop poles at rest.

For each controller reading, plant preset and fault (healthy, loss of effectiveness of u2
at lambda, lock-in-place of u2): the loop gain per axis against the model the controller
was designed on, the poles of the continuous loop (the LQR and LQI laws; for the AFSMC
its PID equivalent, :func:`~hover_afsmc.core.linear.pid_equivalent`) and the largest
|z| of the loop that runs, sampled at the control period with the controller's own
:meth:`small_signal` (|z| > 1: unstable).
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.analysis import rigs
from hover_afsmc.analysis.rigs import HARDWARE
from hover_afsmc.analysis.tables import header, row
from hover_afsmc.core import linear
from hover_afsmc.core.controllers import make_controller
from hover_afsmc.core.controllers.afsmc import AfsmcController, surface_gains
from hover_afsmc.core.controllers.lqr import design_model, output_map
from hover_afsmc.core.controllers.lqr import design_gain
from hover_afsmc.core.params import AfsmcParams, LqiParams, LqrParams, PLANT_PRESETS, PlantParams
from hover_afsmc.core.rig import RigParams

DT = 1e-3


@dataclass
class LinearRow:
    """One line of the linear-analysis table."""

    controller: str
    presets: str
    fault: str
    gains: str
    coupling: str
    poles: str
    max_z: float


def fmt_poles(poles: npt.ArrayLike, digits: int = 3) -> str:
    """Format poles compactly: ``-145 (x2), -3.88, -19.1±16.4j``; conjugates merged."""
    items: Dict[Tuple[float, float], int] = {}
    for p in np.asarray(poles, dtype=complex):
        if p.imag < -1e-9 * max(1.0, abs(p)):
            continue
        re, im = float(f'{p.real:.{digits}g}'), float(f'{abs(p.imag):.{digits}g}')
        key = (re, im if abs(p.imag) > 1e-9 * max(1.0, abs(p)) else 0.0)
        items[key] = items.get(key, 0) + 1
    out = []
    for (re, im), n in sorted(items.items()):
        text = f'{re:g}' + (f'±{im:g}j' if im else '')
        out.append(text.replace('-', '−') + (f' (×{n})' if n > 1 else ''))
    return ', '.join(out)


def _continuous(plant_params: PlantParams, eff: Optional[npt.ArrayLike],
                k_x: npt.NDArray[np.float64], k_z: Optional[npt.NDArray[np.float64]] = None,
                output: Optional[npt.NDArray[np.float64]] = None) -> npt.NDArray[np.inexact[Any]]:
    """Poles of the continuous loop nu = M (K_x (x_d - x) + K_z int(e)) at rest."""
    a, b = linear.plant_input_model(plant_params, eff)
    b = b @ (np.eye(3) if output is None else output)
    if k_z is None:
        return linear.continuous_poles(a, b, k_x)
    big = np.zeros((9, 9))
    big[:6, :6] = a - b @ k_x
    big[:6, 6:] = b @ k_z
    big[6:, :6] = -np.eye(6)[0::2]          # d int(e)/dt = -y at the reference 0
    s = np.linalg.eigvals(big)
    return s[np.lexsort((s.imag, s.real))]


def _gains(plant_params: PlantParams, eff: Optional[npt.ArrayLike],
           output: Optional[npt.ArrayLike], design_b: npt.NDArray[np.float64]) -> str:
    g = np.diag(linear.input_gains(plant_params, eff, output))
    return ' / '.join(f'{v:.3g}' for v in g / design_b)


def _coupling(plant_params: PlantParams, eff: Optional[npt.ArrayLike]) -> str:
    """Yaw acceleration per unit of pitch acceleration for a pitch command, (-)."""
    g = linear.input_gains(plant_params, eff)
    return f'{g[2, 1] / g[1, 1]:.3g}'


def _pid_gains(ctrl: AfsmcController
               ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                          npt.NDArray[np.float64]]:
    k_e, k_de = surface_gains(ctrl.params)
    gain = np.array(ctrl.params.c) * ctrl.params.eta * ctrl.basis_energy()
    return linear.pid_equivalent(k_e, k_de, np.array(ctrl.params.k) / ctrl.params.gamma ** 2,
                                 gain)


def _row(label: str, name: str, params: Any, eff: npt.NDArray[np.float64], fault: str
         ) -> List[LinearRow]:
    """Compute one (controller, fault) line for every preset; merged if they agree."""
    per: Dict[str, Tuple[str, str, str, float]] = {}
    for preset, pp in PLANT_PRESETS.items():
        ctrl: Any = make_controller(name, pp, DT, params)    # its class follows from name
        if name == 'lqr':
            m = output_map(ctrl.params)
            k = np.linalg.solve(m, ctrl.gain) if ctrl.params.output == 'volts' else ctrl.gain
            _, bd = design_model(ctrl.params)
            design_b = (np.array([bd[5, 0], bd[4, 1], bd[3, 2]])
                        if ctrl.params.gain != 'plant'
                        else np.diag(linear.input_gains(pp, None, m)))
            gains = _gains(pp, eff, m, design_b)
            poles = _continuous(pp, eff, k, output=m)
        elif name == 'lqi':
            gains = _gains(pp, eff, None, np.diag(linear.input_gains(pp)))
            poles = _continuous(pp, eff, ctrl.gain, ctrl.gain_int)
        else:
            kp, ki, kd = _pid_gains(ctrl)
            gains = 'PID ' + ', '.join(f'{a:.4g}/{b:.4g}/{c:.4g}'
                                       for a, b, c in sorted(set(zip(kp, ki, kd))))
            k_x = np.zeros((3, 6))
            k_x[np.arange(3), [0, 2, 4]] = kp
            k_x[np.arange(3), [1, 3, 5]] = kd
            poles = _continuous(pp, eff, k_x, np.diag(ki))
        _, max_z, _ = linear.loop_poles(ctrl, eff)
        per[preset] = (gains, _coupling(pp, eff), fmt_poles(poles), round(max_z, 4))
    groups: Dict[Tuple[str, str, str, float], List[str]] = {}
    for preset, v in per.items():
        groups.setdefault(v, []).append(preset)
    return [LinearRow(label, ', '.join(ps), fault, *v) for v, ps in groups.items()]


FAULTS = (('healthy', None), ('LOE u2, λ = 0.5', (2, 0.5)), ('LIP u2', (2, 0.0)))

#: (label, controller, params, faults): the designs of the report's linear analysis.
DESIGNS = (
    ('LQR (44)', 'lqr', LqrParams(), FAULTS),
    ('LQR (44) volts', 'lqr', LqrParams(output='volts'), FAULTS),
    ('LQR re-designed', 'lqr', LqrParams(gain='plant'), FAULTS),
    ('LQI', 'lqi', LqiParams(), FAULTS),
    ('AFSMC', 'afsmc', AfsmcParams(), FAULTS),
    ('AFSMC s=e+k de', 'afsmc', AfsmcParams(surface='e_plus_k_de'), FAULTS[:1]),
    ('AFSMC after', 'afsmc', AfsmcParams(update='after_output'), FAULTS[:1]),
    ('AFSMC s=e+k de, after', 'afsmc',
     AfsmcParams(surface='e_plus_k_de', update='after_output'), FAULTS[:1]),
)


def linear_rows() -> List[LinearRow]:
    """Every line of the table, design models first."""
    lq = LqrParams()
    a, b = design_model(lq)
    rows = [LinearRow('LQR design model (Quanser, volts)', '-', 'healthy', '1 / 1 / 1', '0',
                      fmt_poles(linear.continuous_poles(a, b, design_gain(lq))), math.nan)]
    ap = AfsmcParams()
    k = np.array(ap.k)
    surf = fmt_poles(-k) if ap.surface == 'de_plus_k_e' else fmt_poles(-1.0 / k)
    rows.append(LinearRow('AFSMC design (23), (28)', '-', 'healthy', '-', '0',
                          f'surface {surf}; reaching {fmt_poles(-k / ap.gamma ** 2)}', math.nan))
    for label, name, params, faults in DESIGNS:
        for fault, spec in faults:
            rows += _row(label, name, params, linear.effectiveness(spec), fault)
    return rows


def markdown(rows: List[LinearRow]) -> str:
    """Format the rows as a Markdown table."""
    lines = header(['controller', 'preset', 'fault', 'loop gain roll / pitch / yaw (× design)',
                    'yaw/pitch coupling', 'continuous poles (1/s)', 'max abs(z), 1 ms'])
    for r in rows:
        z = '-' if math.isnan(r.max_z) else f'{r.max_z:.4f}'
        if r.max_z >= 1.0:
            z = f'**{z}** (unstable)'
        lines.append(row([r.controller, r.presets, r.fault, r.gains, r.coupling, r.poles, z]))
    return '\n'.join(lines)


def proof_rows(params: Optional[AfsmcParams] = None) -> List[Dict[str, Any]]:
    """Check the assumptions of the stability proof (37)-(42) on G of (22), per preset.

    For each preset and fault: the asymmetry ||G - G^T|| / ||G|| (the completions of
    squares in (38) need G symmetric), the eigenvalues of the symmetric part (the proof
    needs G >= 0) and whether G <= beta I holds with beta = k0 / gamma^2 - tau / 2, the
    beta that the choice tau = 2 (k0 / gamma^2 - beta) of the proof gives for the tau of
    ``params``.

    Returns
    -------
    list of dict
        Keys ``preset``, ``fault``, ``asymmetry``, ``eig_min``, ``eig_max``, ``beta``, ``holds``.

    """
    p = params if params is not None else AfsmcParams()
    k0 = min(p.k) / p.gamma ** 2
    beta = k0 - p.tau / 2.0
    out = []
    for preset, pp in PLANT_PRESETS.items():
        for fault, spec in FAULTS:
            g = linear.input_gains(pp, linear.effectiveness(spec), np.diag(p.c))
            ev = np.linalg.eigvalsh((g + g.T) / 2.0)
            out.append({'preset': preset, 'fault': fault,
                        'asymmetry': float(np.linalg.norm(g - g.T) / np.linalg.norm(g)),
                        'eig_min': float(ev[0]), 'eig_max': float(ev[-1]), 'beta': beta,
                        'holds': bool(ev[0] >= 0.0 and ev[-1] <= beta)})
    return out


def proof_markdown(rows: List[Dict[str, Any]]) -> str:
    """Format :func:`proof_rows` as a Markdown table."""
    lines = header(['preset', 'fault', 'asymmetry of G', 'eigenvalues of (G + Gᵀ)/2',
                    f'G ≤ βI, β = {rows[0]["beta"]:g}'])
    for r in rows:
        lines.append(row([r['preset'], r['fault'], f'{r["asymmetry"]:.3f}',
                          f'{r["eig_min"]:.3g} … {r["eig_max"]:.3g}',
                          'yes' if r['holds'] else '**no**']))
    return '\n'.join(lines)


# The margins of the loop on the bench -------------------------------------------------

#: The motor lags of the margin tables (s): the default 4.8 ms and the sweep.
MARGIN_TAUS: Tuple[float, ...] = (0.0, 0.0048, 0.01, 0.02, 0.03, 0.05)


def margin_designs() -> List[Tuple[str, str, Any]]:
    """Return (label, controller, params) of the margin tables: as printed, and on the bench.

    The bench's designs are those of the hardware settings file
    (:func:`hover_afsmc.analysis.rigs.settings_path`).
    """
    bench = HARDWARE.scenario('normal')
    return [('AFSMC (46)', 'afsmc', AfsmcParams()),
            ('AFSMC, bench settings', 'afsmc', bench.afsmc),
            ('LQR (44), force', 'lqr', LqrParams()),
            ('LQR (44), volts', 'lqr', LqrParams(output='volts')),
            ('LQI', 'lqi', LqiParams()),
            ('LQI, bench settings', 'lqi', bench.lqi)]


#: Margins computed, by the arguments of :func:`loop_margins` (:func:`seed_margins`).
_MEMO: Dict[Tuple[Any, ...], Tuple[float, List[linear.Margins]]] = {}


def loop_margins(name: str, params: Any, parts: linear.LoopParts, dt: float = DT,
                 preset: str = 'paper', fault: Optional[Tuple[int, float]] = None
                 ) -> Tuple[float, List[linear.Margins]]:
    """Return (max |z| of the closed loop, margins of roll, pitch, yaw) of one design.

    ``fault``: (actuator, effectiveness) of the plant (:func:`~hover_afsmc.core.linear.
    effectiveness`); healthy if None.  Memoized (the arguments are values), and the memo
    can be kept between reports (:func:`all_margins`, :func:`seed_margins`).
    """
    key = (name, params, parts, dt, preset, fault)
    if key not in _MEMO:
        ctrl: Any = make_controller(name, PLANT_PRESETS[preset], dt, params)
        eff = linear.effectiveness(fault)
        _, max_z = linear.rig_loop_poles(ctrl, parts, eff)
        _MEMO[key] = (max_z, linear.axis_margins(ctrl, parts, eff))
    return _MEMO[key]


def seed_margins(memo: Dict[Tuple[Any, ...], Tuple[float, List[linear.Margins]]]) -> None:
    """Add margins computed before (:func:`all_margins`) to the memo of :func:`loop_margins`."""
    _MEMO.update(memo)


def all_margins() -> Dict[Tuple[Any, ...], Tuple[float, List[linear.Margins]]]:
    """Compute every margin of the report's tables; return the memo (to keep it)."""
    lag_margin_markdown(False)
    lag_margin_markdown(True)
    rate_margin_markdown()
    for tau in (0.0048,) + rigs.TAUS:
        cutoff_margins(20.0, tau)
    for cutoff in rigs.CUTOFFS:
        cutoff_margins(cutoff)
    return dict(_MEMO)


def _pm(m: linear.Margins) -> str:
    return '-' if math.isnan(m.phase_margin) else f'{m.phase_margin:.0f}'


#: The smallest phase margin (deg) at which a sweep point's verdict is scored as it is.
MIN_MARGIN = 10.0


def margin_flag(max_z: float, margins: Sequence[linear.Margins]) -> Optional[str]:
    """Return why a loop is near instability, or None: the rule every sweep point is held to.

    Parameters
    ----------
    max_z : float
        The largest abs(z) of the closed loop's poles (1 kHz, z-plane).
    margins : sequence of Margins, shape (3,)
        The loop's margins of roll, pitch and yaw (:func:`hover_afsmc.core.linear.
        axis_margins`).

    Returns
    -------
    str or None
        ``unstable, abs(z) ...`` if a pole lies on or outside the unit circle; ``PM x°`` if
        the smallest phase margin (deg) is under :data:`MIN_MARGIN`; None otherwise (an axis
        without a crossover has no margin to be short of).
    """
    if not max_z < 1.0:
        return f'unstable, abs(z) {max_z:.4f}'
    pm = min((m.phase_margin for m in margins if not math.isnan(m.phase_margin)),
             default=math.nan)
    # One decimal near the threshold, so that a flagged 9.6° never reads as 10°.
    return f'PM {pm:.1f}°' if pm < MIN_MARGIN else None


def point_margins(cutoff: float, tau: float, label: str
                  ) -> Tuple[float, List[linear.Margins]]:
    """Return (max abs(z), margins) of design ``label`` on the bench at one sweep point.

    The linear loop with Quanser's rate filter at ``cutoff`` (Hz) and the motor lag ``tau``
    (s), the design of :func:`margin_designs` named ``label``.
    """
    parts = linear.LoopParts.of_rig(RigParams(rig='hardware', rate_cutoff=cutoff,
                                              motor_tau=tau), DT)
    name, params = next((n, p) for lab, n, p in margin_designs() if lab == label)
    return loop_margins(name, params, parts)


def margin_cell(max_z: float, ms: List[linear.Margins]) -> str:
    """Format roll / yaw phase margins (deg), bold when unstable, ⚠ when under the minimum."""
    text = f'{_pm(ms[0])} / {_pm(ms[2])}'
    if not max_z < 1.0:
        return f'**{text}** (abs(z) {max_z:.4f})'
    return f'{text} ⚠' if margin_flag(max_z, ms) else text


def lag_margin_markdown(rate_filter: bool, taus: Sequence[float] = MARGIN_TAUS) -> str:
    """Phase margins roll / yaw (deg) of each design against the motor lag, at 1 kHz.

    ``rate_filter``: with Quanser's second-order 20 Hz filter on the encoder angles (the
    hardware rig's default), or with the exact rates (the lag alone).
    """
    head = ['design'] + [f'τ = {t * 1e3:g} ms' for t in taus]
    lines = header(head)
    for label, name, params in margin_designs():
        cells = []
        for t in taus:
            parts = linear.LoopParts.of_rig(RigParams(rig='hardware', motor_tau=t), DT,
                                            rate_filter)
            cells.append(margin_cell(*loop_margins(name, params, parts)))
        lines.append(row([label] + cells))
    return '\n'.join(lines)


def rate_margin_markdown() -> str:
    """Max abs(z) and the yaw phase margin at 1 kHz and 500 Hz, with and without the delay.

    On the ideal rig (the controller's timing alone) and on the hardware rig's default
    stages (4.8 ms lag, Quanser's filter).
    """
    cols = [(rig, dt, delay) for rig in ('ideal', 'hardware') for dt in (1e-3, 2e-3)
            for delay in (False, True)]
    head = ['design'] + [f'{rig}, {1 / dt:g} Hz{", delay" if delay else ""}'
                         for rig, dt, delay in cols]
    lines = header(head)
    for label, name, params in margin_designs():
        cells = []
        for rig, dt, delay in cols:
            parts = linear.LoopParts.of_rig(RigParams(rig=rig, compute_delay=delay), dt)
            max_z, ms = loop_margins(name, params, parts, dt)
            z = f'{max_z:.4f}'
            cells.append((f'**{z}**' if max_z >= 1.0 else z) + f', PM {_pm(ms[2])}°')
        lines.append(row([label] + cells))
    return '\n'.join(lines)


def cutoff_margins(cutoff: float, tau: float = 0.0048) -> Dict[str, str]:
    """Return {design label: roll / yaw phase margins} with the rate filter at ``cutoff`` (Hz)."""
    return {label: margin_cell(*point_margins(cutoff, tau, label))
            for label, _, _ in margin_designs()}
