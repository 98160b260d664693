"""The one batched closed-loop engine: B runs side by side, metrics streamed, traces kept.

A batch is a list of :class:`Run` (a scenario, a controller and its design, an initial
state, optionally the batch row of its healthy twin).  The engine builds the plant side
(:class:`~hover_afsmc.core.stepper.LoopStepper` over a stacked plant when the runs' plants
differ), one controller object per (controller, design, model, output stage) driving its
rows (:class:`ControllerStack`), the faults and references of each row, and runs the loop
of (11)-(19) step by step.  While it runs it streams the metrics of
:class:`~hover_afsmc.core.metrics.MetricStream` and keeps the trajectories of the traced
rows every ``stride`` steps.

The offline simulator (one run, the node's own scalar path, so the lockstep graph equals
it to the bit), ``simulate_many``, the fault sweep, the interpretation matrix, the rig's
sensitivity and perturbation runs and the campaign are specifications over
:func:`run_batch`.
"""

from dataclasses import dataclass, field, replace
from typing import Any, Dict, List, Optional, Sequence, Tuple, TYPE_CHECKING, Union

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers import Controller, LoopController, make_loop_controller
from hover_afsmc.core.controllers import VoltOutput
from hover_afsmc.core import fused as fusion
from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.metrics import MetricStream
from hover_afsmc.core.plant import HoverPlant, StackedPlantParams
from hover_afsmc.core.reference import reference_table as limited_table, SquareWave
from hover_afsmc.core.rig import CONTROLLER_RIG_FIELDS, RigParams
from hover_afsmc.core.stepper import LoopStepper

if TYPE_CHECKING:     # for the annotations only: scenario imports the configuration
    from hover_afsmc.core.scenario import Scenario

#: Arrays of floats (shapes in the docstrings).
_Floats = npt.NDArray[np.float64]

#: The traced signals: the true state, the command, the applied forces, the reference,
#: what the sensors gave (hardware rig only) and the worst axis's deviation from the twin.
TRACE_SIGNALS: Tuple[Tuple[str, int], ...] = (
    ('x', 6), ('u', 4), ('f', 4), ('ref', 3), ('y', 6), ('dev', 1))


class ControllerStack:
    """Several controllers side by side on one batch: controller j drives rows slices[j].

    Parameters
    ----------
    controllers : sequence of (Controller, int)
        Each controller with the number of batch rows it drives, in row order; each is
        reset to its own batch shape.

    """

    def __init__(self, controllers: Sequence[Tuple[LoopController, int]]) -> None:
        self.slices: List[slice] = []
        self.controllers: List[LoopController] = []
        start = 0
        for ctrl, n in _stacked(controllers):
            ctrl.reset((n,))
            self.controllers.append(ctrl)
            self.slices.append(slice(start, start + n))
            start += n
        self.size: int = start

    def compute(self, x: _Floats, y_d: _Floats, dy_d: _Floats) -> _Floats:
        """Rotor forces (B, 4) from states (B, 6) and references (B, 3) or (3,)."""
        if len(self.controllers) == 1:
            return self.controllers[0].compute(x, y_d, dy_d)
        out = np.empty(x.shape[:-1] + (4,))
        per_row = np.ndim(y_d) == 2
        for sl, ctrl in zip(self.slices, self.controllers):
            out[sl] = ctrl.compute(x[sl], y_d[sl] if per_row else y_d, dy_d[sl]
                                   if np.ndim(dy_d) == 2 else dy_d)
        return out


def _stacked(controllers: Sequence[Tuple[LoopController, int]]
             ) -> List[Tuple[LoopController, int]]:
    """Merge neighbours of one built-in class (and output stage) by :meth:`Controller.stack`.

    One controller object per period instead of one per design and model: the cost of a
    period is Python's per call, not the rows'.  Registered controllers run as they are.
    """
    def kind(ctrl: LoopController) -> Any:
        inner = ctrl.controller if isinstance(ctrl, VoltOutput) else ctrl
        if not isinstance(inner, Controller):
            return None                # contained: a user's controller is not stacked
        rig = (tuple(getattr(ctrl.rig, f) for f in CONTROLLER_RIG_FIELDS)
               if isinstance(ctrl, VoltOutput) else None)
        return type(inner), rig

    runs: List[List[Tuple[LoopController, int]]] = []
    for ctrl, n in controllers:
        if runs and kind(ctrl) is not None and kind(ctrl) == kind(runs[-1][-1][0]):
            runs[-1].append((ctrl, n))
        else:
            runs.append([(ctrl, n)])
    out: List[Tuple[LoopController, int]] = []
    for run in runs:
        merged: Any = None
        if len(run) > 1:
            first = run[0][0]
            inner: List[Any] = [c.controller if isinstance(c, VoltOutput) else c
                                for c, _ in run]
            merged = type(inner[0]).stack(inner, [n for _, n in run])
            if merged is not None and isinstance(first, VoltOutput):
                merged = VoltOutput(merged, first.rig)
        out += [(merged, sum(n for _, n in run))] if merged is not None else run
    return out


def reference_table(scenario: 'Scenario', steps: Optional[int] = None) -> _Floats:
    """Return y_d of every step of a scenario, shape (N, 3) (rad): the one offline source.

    The square wave, rate-limited on the hardware rig
    (:func:`hover_afsmc.core.reference.reference_table`, as the reference generator).
    """
    n = scenario.sim.steps if steps is None else steps
    return limited_table(scenario.reference, n, scenario.sim.dt,
                         scenario.rig.reference_rate_limit)


def reference_edges(scenario: 'Scenario') -> List[float]:
    """Return the reference step times of a scenario over its run (s)."""
    return SquareWave(scenario.reference).edges(scenario.sim.duration)


@dataclass(frozen=True)
class Run:
    """One run of a batch.

    Attributes
    ----------
    scenario : Scenario
        Plant, rig, faults, reference and timing; the runs of one batch share the timing
        and the rig's stages (each row keeps its own noise seed).
    controller : str
        A registered controller's name.
    design : dataclass or None
        The controller's parameters; None takes the scenario's.
    x0 : tuple of 6 floats or None
        Initial state (rad, rad/s); None is rest.
    inverse : str
        How the controller computes the inverse of (19) (``allocation.INVERSES``).
    healthy : int or None
        The index, in the batch, of the run this one's deviation and recovery are
        measured against (the same controller without the fault).
    onset : float or None
        Start of the metrics' ``post`` window (s); None: the first fault's onset, 0
        without a fault.
    traced : bool
        Keep this run's trajectory every ``stride`` steps.

    """

    scenario: 'Scenario'
    controller: str
    design: Any = None
    x0: Optional[Tuple[float, ...]] = None
    inverse: str = 'right_inverse'
    healthy: Optional[int] = None
    onset: Optional[float] = None
    traced: bool = True

    def params(self) -> Any:
        """Return the controller's design: this run's, or the scenario's."""
        return (self.design if self.design is not None
                else self.scenario.controller_params(self.controller))

    def window_start(self) -> float:
        """Return the start of the ``post`` window (s)."""
        if self.onset is not None:
            return float(self.onset)
        faults = self.scenario.faults
        return min(f.at for f in faults) if faults else 0.0


@dataclass
class BatchResult:
    """What a batch gives back, one entry per run in the order given.

    Attributes
    ----------
    dt : float
        s.
    steps : int
        Steps run (a single run stops at its divergence).
    diverged_at : ndarray of int, shape (B,)
        The first step whose new state was out of bounds, -1 if none.
    metrics : dict of ndarray
        :meth:`MetricStream.result`: (B,) or (B, 3); NaN where a run (or, for the
        deviation, its twin) diverged.  Empty when not streamed.
    traces : dict of ndarray
        Per :data:`TRACE_SIGNALS` name, shape (T, M, width) for the M traced runs and T
        kept steps (every ``stride``); NaN after a run's divergence; ``y`` only on the
        hardware rig, ``dev`` NaN for a run without a twin.
    traced : list of int
        The run index of each traced column.
    stride : int
        Steps between kept points (0: nothing kept).

    """

    dt: float
    steps: int
    diverged_at: npt.NDArray[np.int64]
    metrics: Dict[str, npt.NDArray[Any]] = field(default_factory=dict)
    traces: Dict[str, _Floats] = field(default_factory=dict)
    traced: List[int] = field(default_factory=list)
    stride: int = 0

    def trace(self, run: int, signal: str) -> _Floats:
        """Return one traced run's signal, shape (T_run, width), ending at its divergence."""
        col = self.traced.index(run)
        data = self.traces[signal][:, col]
        div = int(self.diverged_at[run])
        if div >= 0 and self.stride:
            data = data[:div // self.stride + 1]
        return data


def controller_key(run: Run) -> Tuple[Any, ...]:
    """Return what decides a controller object: runs with equal keys share one."""
    rm = run.scenario.rig_model(run.controller)
    return (run.controller, run.params(), run.scenario.model(run.controller),
            tuple(getattr(rm, f) for f in CONTROLLER_RIG_FIELDS), run.inverse)


def check_batch(runs: Sequence[Run]) -> RigParams:
    """Return the batch's rig; raise ValueError if the runs differ in timing or stages."""
    first = runs[0].scenario
    rig = replace(first.rig, noise_seed=0)
    for r in runs:
        sc = r.scenario
        if sc.sim != first.sim or replace(sc.rig, noise_seed=0) != rig:
            raise ValueError(f'one batch: {sc.name} differs from {first.name} in timing or '
                             'rig; run them in separate batches')
    return first.rig


def run_loop(plant: HoverPlant, controller: Union[LoopController, ControllerStack],
             faults: FaultModel, ref_table: _Floats, x0: npt.ArrayLike, dt: float,
             observer: Any = None, single: bool = True,
             rig: Optional[RigParams] = None, seeds: Optional[Sequence[int]] = None
             ) -> Tuple[_Floats, int, npt.NDArray[np.int64]]:
    """Run the closed loop for ``len(ref_table)`` steps.

    Step k: the sensors read x_k, the controller computes u_k from what they gave and
    y_d(k), and the plant side applies u_k (limits, faults (18), RK4).

    Parameters
    ----------
    plant : HoverPlant
    controller : Controller or ControllerStack
        Already reset for the batch shape of ``x0``; on the hardware rig, behind its
        output stage (:func:`~hover_afsmc.core.controllers.make_loop_controller`).
    faults : FaultModel
    ref_table : ndarray, shape (N, 3) or (N, B, 3)
        y_d per step (rad), shared or per batch member; the rates are zero (square waves).
    x0 : ndarray, shape (6,) or (B, 6)
    dt : float
    observer : callable, optional
        ``observer(k, x, u, f, y)`` after each step's forces are known: the true state,
        the command, the applied forces, what the sensors gave.
    single : bool
        One run (the node's scalar path): stop at divergence.  Batch: diverged members
        are frozen at rest and reported; the others go on.
    rig : RigParams, optional
        The stages between the controller and the plant (default: the ideal rig).
    seeds : sequence of int, optional
        A batch's sensor noise seed per row.

    Returns
    -------
    x : ndarray
        Final state.
    steps : int
        Steps completed (single) or N (batch).
    diverged_at : ndarray of int, shape (B,) or ()
        First step whose new state was out of bounds, -1 if none.

    """
    x0 = np.asarray(x0, dtype=float)
    batch = () if single else x0.shape[:-1]
    loop = LoopStepper(plant, faults, dt, x0, batch, rig=rig, seeds=seeds)
    zero3 = np.zeros(np.shape(ref_table)[1:])
    n = len(ref_table)
    ideal = loop.sensors is None
    for k in range(n):
        x = loop.state_array() if single else loop.x
        y = x if ideal else loop.measure()
        y = np.asarray(y, dtype=float) if single else y
        u = controller.compute(y, ref_table[k], zero3)
        f = loop.step(u)
        if observer is not None:
            observer(k, x, u, f, y)
        if loop.diverged:
            loop.diverged_at[()] = k
            return np.array(loop.x_bad), k + 1, loop.diverged_at
    return loop.state_array(), n, loop.diverged_at


class _Traces:
    """The traced rows' signals every ``stride`` steps (the engine's observer part)."""

    def __init__(self, n: int, rows: npt.NDArray[np.int64], stride: int, hardware: bool,
                 dev_col: npt.NDArray[np.int64]) -> None:
        self.stride = stride
        self.rows = rows
        self.kept = (n + stride - 1) // stride
        m = len(rows)
        # Every kept step of every signal is written (NaN after a divergence, by
        # blank_after), but the deviation of a row without a twin: only it starts as NaN.
        self.data: Dict[str, _Floats] = {
            name: np.empty((self.kept, m, width))
            for name, width in TRACE_SIGNALS if name != 'y' or hardware}
        self.data['dev'][:] = np.nan
        self.dev_col = dev_col            # per traced row: its column in the deviation, -1
        self._has_dev = dev_col >= 0
        self._all = m == 0 or bool(np.array_equal(rows, np.arange(len(rows))))

    def take(self, k: int, x: _Floats, u: _Floats, f: _Floats, ref: _Floats, y: _Floats,
             dev_mag: Optional[_Floats]) -> None:
        """Keep step k's values of the traced rows (every ``stride`` steps)."""
        if k % self.stride:
            return
        j = k // self.stride
        d = self.data
        if self._all:
            d['x'][j], d['u'][j], d['f'][j] = x, u, f
            d['ref'][j] = ref
            if 'y' in d:
                d['y'][j] = y
        else:
            rows = self.rows
            d['x'][j], d['u'][j], d['f'][j] = x[rows], u[rows], f[rows]
            d['ref'][j] = ref[rows] if ref.ndim == 2 else ref
            if 'y' in d:
                d['y'][j] = y[rows]
        if dev_mag is not None and self._has_dev.any():
            d['dev'][j, self._has_dev, 0] = dev_mag[self.dev_col[self._has_dev]]

    def take_block(self, k0: int, x: _Floats, u: _Floats, f: _Floats, ref: _Floats,
                   y: _Floats, dev_mag: Optional[_Floats]) -> None:
        """Keep the traced rows of steps k0 .. k0 + C - 1, every ``stride`` steps.

        x, u, f, y (B, C, width) by row; ref (C, 3) or (C, B, 3); dev_mag (F, C).
        """
        first = -k0 % self.stride
        pick = np.arange(first, x.shape[1], self.stride)
        start = (k0 + first) // self.stride
        at = slice(start, start + len(pick))
        rows, d = self.rows, self.data
        for name, data in (('x', x), ('u', u), ('f', f), ('y', y)):
            if name in d:
                d[name][at] = data[rows][:, pick].transpose(1, 0, 2)
        d['ref'][at] = ref[pick][:, rows] if ref.ndim == 3 else ref[pick][:, None]
        if dev_mag is not None and self._has_dev.any():
            d['dev'][at, self._has_dev, 0] = dev_mag[self.dev_col[self._has_dev]][:, pick].T

    def blank_after(self, diverged_at: npt.NDArray[np.int64]) -> None:
        """Set the points after each traced row's divergence to NaN (it is frozen there)."""
        for col, row in enumerate(self.rows):
            div = int(diverged_at[row])
            if div >= 0:
                for arr in self.data.values():
                    arr[div // self.stride + 1:, col] = np.nan


def run_batch(runs: Sequence[Run], metrics: bool = True, stride: int = 0,
              single: Optional[bool] = None, fused: Optional[bool] = None) -> BatchResult:
    """Run B runs side by side; stream their metrics and keep the traced rows' trajectories.

    Parameters
    ----------
    runs : sequence of Run
        They share the timing and the rig's stages (:func:`check_batch`).
    metrics : bool
        Stream :class:`~hover_afsmc.core.metrics.MetricStream` (``result.metrics``).
    stride : int
        Keep the traced runs' trajectories every ``stride`` steps (0: none, 1: all).
    single : bool, optional
        Run one run on the scalar path of a node (it stops at its divergence): the
        default for a batch of one.
    fused : bool, optional
        False: step the batch in Python (the NumPy path of every stage).  By default a
        batch runs in the compiled loop of :mod:`hover_afsmc.core.fused` where it can (the
        kernels on, built-in controllers only), and step by step elsewhere.

    Returns
    -------
    BatchResult

    """
    if not runs:
        raise ValueError('run_batch: no runs')
    rig = check_batch(runs)
    sc0 = runs[0].scenario
    dt, n = sc0.sim.dt, sc0.sim.steps
    single = len(runs) == 1 if single is None else single
    if single and len(runs) != 1:
        raise ValueError('run_batch: the scalar path takes one run')
    # Rows are grouped by controller object; ``order[row]`` is the run of that row.
    groups: Dict[Tuple[Any, ...], List[int]] = {}
    for i, r in enumerate(runs):
        groups.setdefault(controller_key(r), []).append(i)
    # The groups of one controller and output stage side by side, to be stacked.
    kinds: Dict[Tuple[Any, ...], List[Tuple[Any, ...]]] = {}
    for key in groups:
        kinds.setdefault((key[0], key[3]), []).append(key)
    groups = {key: groups[key] for keys in kinds.values() for key in keys}
    order = np.array([i for idx in groups.values() for i in idx], dtype=np.int64)
    row_of = np.empty(len(runs), dtype=np.int64)
    row_of[order] = np.arange(len(runs))
    ctrls = []
    for (name, design, model, _, how), idx in groups.items():
        first = runs[idx[0]].scenario
        ctrls.append((make_loop_controller(name, model, first.rig_model(name), dt, design,
                                           how), len(idx)))
    b = len(order)
    faults = FaultModel(() if single else (b,))
    tables: Dict[Any, _Floats] = {}
    edges: Dict[Any, List[float]] = {}
    ref_keys: List[Any] = []
    for row, i in enumerate(order):
        sc = runs[i].scenario
        if sc.reference not in tables:
            tables[sc.reference] = reference_table(sc, n)
            edges[sc.reference] = reference_edges(sc)
        ref_keys.append(sc.reference)
        for fault in sc.faults:
            faults.schedule(fault, () if single else (row,))
    if len(tables) == 1:
        ref = next(iter(tables.values()))
    else:
        ref = np.stack([tables[key] for key in ref_keys], axis=1)
    plants = [runs[i].scenario.plant for i in order]
    plant = HoverPlant(plants[0] if all(p == plants[0] for p in plants)
                       else StackedPlantParams(plants))
    start = np.zeros((b, 6))
    for row, i in enumerate(order):
        if runs[i].x0 is not None:
            start[row] = np.asarray(runs[i].x0, dtype=float)

    healthy_row = np.array([row_of[runs[i].healthy] if runs[i].healthy is not None else -1
                            for i in order], dtype=np.int64)
    stream = None
    if metrics:
        stream = MetricStream(dt, n, ref, [edges[key] for key in ref_keys],
                              np.array([runs[i].window_start() for i in order]),
                              healthy_row)
    traced_runs = [i for i in range(len(runs)) if runs[i].traced] if stride > 0 else []
    traces = None
    if traced_runs:
        faulty = np.nonzero(healthy_row >= 0)[0]
        dev_of = np.full(b, -1, dtype=np.int64)
        dev_of[faulty] = np.arange(len(faulty))
        rows = row_of[np.array(traced_runs, dtype=np.int64)]
        traces = _Traces(n, rows, stride, rig.hardware, dev_of[rows])

    def observe(k: int, x: _Floats, u: _Floats, f: _Floats, y: _Floats) -> None:
        mag = None
        if stream is not None:
            if single:
                x, u, f, y = x[None], u[None], f[None], np.asarray(y)[None]
            mag = stream.update(k, x, u)
        # One run's (width,) rows broadcast into its column of the traces.
        if traces is not None:
            traces.take(k, x, u, f, ref[k], y, mag)

    x0 = start[0] if single else start
    if not single and fused is not False and fusion.supported(ctrls):
        def observe_block(k0: int, x: _Floats, u: _Floats, f: _Floats, y: _Floats) -> None:
            mag = stream.update_block(k0, x, u) if stream is not None else None
            if traces is not None:
                traces.take_block(k0, x, u, f, ref[k0:k0 + x.shape[1]], y, mag)

        for ctrl, count in ctrls:
            ctrl.reset((count,))
        loop = LoopStepper(plant, faults, dt, x0, (b,), rig=rig,
                           seeds=[runs[i].scenario.rig.noise_seed for i in order])
        div = fusion.run_fused(loop, ctrls, ref, observe_block)
        steps = n
    else:
        _, steps, div = run_loop(plant, ControllerStack(ctrls) if not single else
                                 _single(ctrls[0][0]), faults, ref, x0, dt, observe,
                                 single=single, rig=rig,
                                 seeds=[runs[i].scenario.rig.noise_seed for i in order])
    div_rows = np.atleast_1d(div).astype(np.int64)
    result = BatchResult(dt, steps, div_rows[row_of], stride=stride)
    if stream is not None:
        result.metrics = {k: v[row_of] for k, v in stream.result(div_rows, steps).items()}
    if traces is not None:
        traces.blank_after(div_rows)
        result.traces = traces.data       # column c is run traced_runs[c]: no copy
        result.traced = traced_runs
    return result


def _single(ctrl: LoopController) -> LoopController:
    """Return one run's controller, reset for the scalar path."""
    ctrl.reset(())
    return ctrl
