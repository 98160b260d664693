"""The robustness map: every fault the model allows, on the batched offline simulator.

A grid point is one run: a controller, an actuator, a fault mode with its value (lambda,
or a stuck force, or "hold the last force"), an onset and optionally a reference
amplitude.  Points that share a controller and an amplitude run as one batch of the
engine (:func:`hover_afsmc.core.engine.run_batch`), and batches are spread over
processes.  The engine streams the metrics while the batch runs, so a large sweep needs
no trajectory storage.
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
import math
from typing import Any, Callable, cast, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.engine import Run, run_batch as run_engine
from hover_afsmc.core.faults import ActuatorFault, FaultMode, SHORT_MODES
from hover_afsmc.core.scenario import Scenario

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
    """Run grid points that share a controller and an amplitude, as one batch of the engine.

    The healthy run rides in the same batch as the twin of every point.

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
    runs = [Run(sc, ctrl, traced=False)]
    runs += [Run(replace(sc, faults=(p.fault(),)), ctrl, healthy=0, traced=record)
             for p in points]
    res = run_engine(runs, stride=1 if record else 0, single=False)
    m = {k: v[1:] for k, v in res.metrics.items()}
    div = res.diverged_at[1:]
    bounded = div < 0
    out = {'dev_rms': m['dev_rms'].max(axis=1), 'dev_peak': m['dev_peak'].max(axis=1),
           'peak_error': m['peak_post'].max(axis=1), 'recovery': m['recovery_time'],
           'bounded': bounded, 'diverged_at': np.where(bounded, math.nan, div * res.dt)}
    if record:
        out.update({k: res.traces[k] for k in ('x', 'u', 'f')})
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
            try:
                for task, out in zip(tasks, pool.map(_job, payload)):
                    collect(task, out)
            except BaseException:
                pool.shutdown(cancel_futures=True)    # what is left would not be used
                raise
    return cast(List[Dict[str, Any]], results)     # every point is in one task
