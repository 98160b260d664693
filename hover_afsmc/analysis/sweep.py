"""The robustness map: every fault the model allows, on the batched offline simulator.

A grid point is one run: a controller, an actuator, a fault mode with its value (lambda,
or a stuck force, or "hold the last force"), an onset and optionally a reference
amplitude.  Points that share a controller and an amplitude run as one batch, vectorized
over runs in NumPy (:func:`hover_afsmc.core.simulator.run_loop` with a batch shape), and
batches are spread over processes.  Metrics are accumulated while the batch runs, so a
large sweep needs no trajectory storage.
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
import math
from typing import Any, Callable, cast, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.faults import ActuatorFault, FaultMode, SHORT_MODES
from hover_afsmc.core.metrics import BAND, recovery_from_last, step_windows
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.scenario import Scenario
from hover_afsmc.core.simulator import build, run_loop, simulate

MODES = SHORT_MODES


class GridError(ValueError):
    """A grid option makes no sense; the message says which and why."""


@dataclass(frozen=True)
class GridPoint:
    """One run of the sweep.  ``value``: lambda (loe), N (lip) or NaN (lip, hold)."""

    controller: str
    actuator: int
    mode: str
    value: float
    onset: float
    amplitude: float

    def fault(self) -> ActuatorFault:
        """Return the :class:`ActuatorFault` of this point."""
        if self.mode == 'loe':
            return ActuatorFault(self.actuator, FaultMode.LOSS_OF_EFFECTIVENESS, self.value,
                                 None, self.onset)
        stuck = None if math.isnan(self.value) else self.value
        return ActuatorFault(self.actuator, FaultMode.LOCK_IN_PLACE, 1.0, stuck, self.onset)


def parse_range(text: str, name: str) -> List[float]:
    """Parse ``START:STOP:N`` into N evenly spaced values (N >= 1)."""
    parts = text.split(':')
    try:
        if len(parts) == 1:
            return [float(parts[0])]
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise GridError(f'--{name}: expected START:STOP:N, got {text!r}') from None
    if n < 1:
        raise GridError(f'--{name}: N must be >= 1, got {n}')
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise GridError(f'--{name}: START and STOP must be finite')
    return list(np.linspace(start, stop, n)) if n > 1 else [start]


def make_grid(controllers: Sequence[str], actuators: Sequence[int], modes: Sequence[str],
              effectiveness: Sequence[float], stuck: Sequence[float], stuck_hold: bool,
              onsets: Sequence[float], amplitudes: Sequence[float], duration: float,
              input_limit: float = 0.0) -> List[GridPoint]:
    """Validate the options and return the list of :class:`GridPoint`.

    Raises
    ------
    GridError
        Unknown actuator or mode, lambda outside (0, 1), a stuck force beyond the input
        limit, an onset outside the run, or an empty grid.

    """
    for a in actuators:
        if a not in (1, 2, 3, 4):
            raise GridError(f'--actuators: unknown actuator {a}; the Hover has u1..u4 (1-4)')
    for m in modes:
        if m not in MODES:
            raise GridError(f'--modes: unknown mode {m!r}; use loe, lip')
    for lam in effectiveness:
        if not 0.0 < lam < 1.0:
            raise GridError(f'--effectiveness: lambda must satisfy 0 < lambda < 1, got {lam:g}')
    for f in stuck:
        if input_limit > 0 and abs(f) > input_limit:
            raise GridError(f'--stuck: {f:g} N lies beyond the input limit '
                            f'+-{input_limit:g} N')
    for t in onsets:
        if not 0.0 <= t < duration:
            raise GridError(f'--onset: {t:g} s lies outside the run [0, {duration:g}) s')
    for amp in amplitudes:
        if not math.isfinite(amp):
            raise GridError('--amplitude: must be finite')
    values: List[Tuple[str, float]] = []
    if 'loe' in modes:
        values += [('loe', v) for v in effectiveness]
    if 'lip' in modes:
        values += [('lip', v) for v in stuck] + ([('lip', math.nan)] if stuck_hold else [])
    points = [GridPoint(c, a, m, float(v), float(t), float(amp))
              for c in controllers for amp in amplitudes for t in onsets for a in actuators
              for m, v in values]
    if not points:
        raise GridError('the grid is empty: give at least one actuator, mode and value')
    return points


def _scenario(base: Scenario, amplitude: float, duration: float) -> Scenario:
    ref = replace(base.reference, amplitude=(amplitude, amplitude, base.reference.amplitude[2]))
    return replace(base, reference=ref, sim=replace(base.sim, duration=duration), faults=())


def scenario_for(base: Scenario, point: GridPoint, duration: float) -> Scenario:
    """Return the single-run scenario of one grid point (for checks against ``simulate``)."""
    sc = _scenario(base, point.amplitude, duration)
    return replace(sc, name=f'sweep_{point.mode}_u{point.actuator}', faults=(point.fault(),))


def run_batch(base: Scenario, points: Sequence[GridPoint], duration: float, record: bool = False
              ) -> Dict[str, npt.NDArray[Any]]:
    """Run grid points that share a controller and an amplitude, as one batch.

    Returns
    -------
    dict of ndarray, one entry per point
        ``dev_rms`` (rad, max over axes, after the onset), ``dev_peak`` (rad),
        ``peak_error`` (rad, |y_d - y| after the onset, max over axes), ``recovery``
        (s, :func:`~hover_afsmc.core.metrics.recovery_time`; inf if never back inside
        the band), ``bounded`` (bool), ``diverged_at`` (s or
        NaN); with ``record`` also ``x``, ``u``, ``f`` trajectories of shape (N, B, .).

    """
    ctrl, amp = points[0].controller, points[0].amplitude
    assert all(p.controller == ctrl and p.amplitude == amp for p in points)
    sc = _scenario(base, amp, duration)
    healthy = simulate(sc, ctrl)
    b = len(points)
    plant, controller, faults, ref = build(sc, ctrl, (b,))
    faults.schedule_arrays(
        np.array([p.actuator for p in points]),
        np.array([MODES[p.mode].code for p in points]),
        np.array([p.value if p.mode == 'loe' else 1.0 for p in points]),
        np.array([p.value if p.mode == 'lip' else math.nan for p in points]),
        np.array([p.onset for p in points]))
    dt = sc.sim.dt
    onset_k = np.array([int(round(p.onset / dt)) for p in points])
    y_h = healthy.x[:, 0::2]
    n = len(ref)
    t = np.arange(n) * dt
    edges = SquareWave(sc.reference).edges(duration)
    # Step windows after each point's onset: left out of the recovery test (metrics).
    windows = np.column_stack([step_windows(t, edges, p.onset) for p in points])
    sq = np.zeros((b, 3))
    peak_dev = np.zeros(b)
    peak_err = np.zeros(b)
    last_out = np.full(b, -1)
    rec = {k: np.empty((n, b, m)) for k, m in (('x', 6), ('u', 4), ('f', 4))} if record else {}

    def observe(k: int, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64],
                f: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> None:
        if record:
            rec['x'][k], rec['u'][k], rec['f'][k] = x, u, f
        active = k >= onset_k
        if not active.any():
            return
        dev = x[:, 0::2] - y_h[k]
        sq[active] += dev[active] ** 2
        mag = np.abs(dev).max(axis=1)
        np.maximum(peak_dev, np.where(active, mag, 0.0), out=peak_dev)
        err = np.abs(ref[k] - x[:, 0::2]).max(axis=1)
        np.maximum(peak_err, np.where(active, err, 0.0), out=peak_err)
        last_out[active & (mag > BAND) & ~windows[k]] = k

    _, _, div = run_loop(plant, controller, faults, ref, np.zeros((b, 6)), dt, observe,
                         single=False, rig=sc.rig)
    counted = np.maximum(n - onset_k, 1)
    bounded = div < 0
    recovery = np.array([recovery_from_last(t, int(last), p.onset, edges)
                         for last, p in zip(last_out, points)])
    out = {'dev_rms': np.sqrt(sq / counted[:, None]).max(axis=1), 'dev_peak': peak_dev,
           'peak_error': peak_err, 'recovery': recovery, 'bounded': bounded,
           'diverged_at': np.where(bounded, math.nan, div * dt)}
    for key in ('dev_rms', 'dev_peak', 'peak_error', 'recovery'):
        out[key] = np.where(bounded, out[key], math.nan)
    out.update(rec)
    return out


def _job(args: Tuple[Scenario, Sequence[GridPoint], float]) -> Dict[str, npt.NDArray[Any]]:
    base, points, duration = args
    return run_batch(base, points, duration)


def run_sweep(base: Scenario, points: Sequence[GridPoint], duration: float, jobs: int = 1,
              batch_size: int = 500, progress: Optional[Callable[[int, int], None]] = None
              ) -> List[Dict[str, Any]]:
    """Run every point; returns a list of dicts (point fields + metrics), grid order."""
    groups: Dict[Tuple[str, float], List[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault((p.controller, p.amplitude), []).append(i)
    tasks: List[List[int]] = []
    for idx in groups.values():
        per = max(1, min(batch_size, math.ceil(len(idx) / max(jobs, 1))))
        for s in range(0, len(idx), per):
            tasks.append(idx[s:s + per])
    results: List[Optional[Dict[str, Any]]] = [None] * len(points)
    done = 0

    def collect(task: List[int], out: Dict[str, npt.NDArray[Any]]) -> None:
        nonlocal done
        for j, i in enumerate(task):
            results[i] = {**points[i].__dict__,
                          **{k: (bool(v[j]) if k == 'bounded' else float(v[j]))
                             for k, v in out.items()}}
        done += len(task)
        if progress:
            progress(done, len(points))

    payload = [(base, [points[i] for i in t], duration) for t in tasks]
    if jobs <= 1 or len(tasks) == 1:
        for task, args in zip(tasks, payload):
            collect(task, _job(args))
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for task, out in zip(tasks, pool.map(_job, payload)):
                collect(task, out)
    return cast(List[Dict[str, Any]], results)     # every point is in one task
