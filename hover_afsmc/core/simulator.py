"""The offline closed-loop simulator: one run, or a batch of runs at once.

Step k (t_k = k dt): the sensors read x_k (the state itself on the ideal rig), the
controller computes the command u_k from that and the reference of step k, and the
plant side (:class:`~hover_afsmc.core.stepper.LoopStepper`: actuators, input limit,
faults, RK4) moves on to x_(k+1).  The node graph performs exactly the same sequence.
"""

from dataclasses import dataclass, replace
import enum
from typing import Any, Callable, cast, Dict, List, Optional, Sequence, Tuple, TYPE_CHECKING
from typing import Union

import numpy as np
import numpy.typing as npt

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.controllers import LoopController, make_loop_controller
from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.plant import HoverPlant, StackedPlantParams
from hover_afsmc.core.rig import RigParams
from hover_afsmc.core.stepper import LoopStepper

if TYPE_CHECKING:     # for the annotations only
    from hover_afsmc.core.scenario import Scenario

#: Arrays of floats (shapes in the docstrings).
_Floats = npt.NDArray[np.float64]

#: ``observer(k, x, u, f, y)`` of :func:`run_loop`.
Observer = Callable[[int, _Floats, _Floats, _Floats, _Floats], None]

CSV_COLUMNS: Tuple[str, ...] = (
    't', 'phi', 'dphi', 'theta', 'dtheta', 'psi', 'dpsi', 'ref_phi', 'ref_theta', 'ref_psi',
    'u1', 'u2', 'u3', 'u4', 'f1', 'f2', 'f3', 'f4')


class ExitReason(enum.Enum):
    """Why a run stopped."""

    COMPLETED = 'completed'
    DIVERGED = 'diverged'


@dataclass
class Trajectory:
    """A recorded run; row k is step k.

    Attributes
    ----------
    t : ndarray (N,), s
    x : ndarray (N, 6), the true state at t_k (rad, rad/s)
    ref : ndarray (N, 3), y_d at t_k (rad)
    u : ndarray (N, 4), the command of step k: rotor forces (N), motor volts (V) on the
        hardware rig
    f : ndarray (N, 4), applied forces over step k (N)
    exit_reason : ExitReason
    controller, scenario : str
    y : ndarray (N, 6) or None, what the sensors gave the controller (the hardware rig)

    """

    t: npt.NDArray[np.floating[Any]]
    x: npt.NDArray[np.float64]
    ref: npt.NDArray[np.float64]
    u: npt.NDArray[np.float64]
    f: npt.NDArray[np.float64]
    exit_reason: ExitReason
    controller: str
    scenario: str
    y: Optional[npt.NDArray[np.float64]] = None

    def to_csv(self, path: StrPath) -> None:
        """Write the CSV of :data:`CSV_COLUMNS` at full precision (repr round-trips)."""
        data = np.column_stack([self.t, self.x, self.ref, self.u, self.f])
        with open(path, 'w') as fh:
            fh.write(','.join(CSV_COLUMNS) + '\n')
            for row in data.tolist():
                fh.write(','.join(map(repr, row)) + '\n')

    @classmethod
    def from_csv(cls, path: StrPath, controller: str = '', scenario: str = '') -> 'Trajectory':
        """Read a CSV written by :meth:`to_csv`."""
        with open(path) as fh:
            header = fh.readline().strip().split(',')
        if tuple(header) != CSV_COLUMNS:
            raise ValueError(f'{path}: not a simulate CSV (header {header[:4]}...)')
        data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
        return cls(data[:, 0], data[:, 1:7], data[:, 7:10], data[:, 10:14], data[:, 14:18],
                   ExitReason.COMPLETED, controller, scenario)


def run_loop(plant: HoverPlant, controller: Union[LoopController, 'ControllerStack'],
             faults: FaultModel, ref_table: _Floats, x0: npt.ArrayLike, dt: float,
             observer: Optional[Observer] = None, single: bool = True,
             rig: Optional[RigParams] = None, seeds: Optional[Sequence[int]] = None
             ) -> Tuple[_Floats, int, npt.NDArray[np.int64]]:
    """Run the closed loop for ``len(ref_table)`` steps.

    Parameters
    ----------
    plant : HoverPlant
    controller : Controller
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
        One run: stop at divergence.  Batch: diverged members are frozen at rest and
        reported; the others go on.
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
    for k in range(n):
        x = loop.state_array() if single else loop.x
        y = loop.measure()
        y = np.asarray(y, dtype=float) if single else y
        u = controller.compute(y, ref_table[k], zero3)
        f = loop.step(u)
        if observer is not None:
            observer(k, x, u, f, y)
        if loop.diverged:
            loop.diverged_at[()] = k
            return np.array(loop.x_bad), k + 1, loop.diverged_at
    return loop.state_array(), n, loop.diverged_at


def build(scenario: 'Scenario', controller_name: str, batch_shape: Sequence[int] = ()
          ) -> Tuple[HoverPlant, LoopController, FaultModel, _Floats]:
    """Plant, controller (as the loop runs it), fault model and reference table."""
    dt = scenario.sim.dt
    plant = HoverPlant(scenario.plant)
    controller = make_loop_controller(controller_name, scenario.model(controller_name),
                                      scenario.rig_model(controller_name), dt,
                                      scenario.controller_params(controller_name))
    controller.reset(batch_shape)
    faults = FaultModel(batch_shape)
    if not batch_shape:
        for fault in scenario.faults:
            faults.schedule(fault)
    ref_table = scenario.reference_table()
    return plant, controller, faults, ref_table


def simulate(scenario: 'Scenario', controller_name: str, x0: Optional[npt.ArrayLike] = None
             ) -> Trajectory:
    """Simulate one run of ``scenario`` with controller ``controller_name``.

    Returns
    -------
    Trajectory
        ``scenario.sim.steps`` rows, fewer if the state diverged.

    """
    plant, controller, faults, ref_table = build(scenario, controller_name)
    n = len(ref_table)
    xs, us, fs, ys = np.empty((n, 6)), np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 6))

    def record(k: int, x: _Floats, u: _Floats, f: _Floats, y: _Floats) -> None:
        xs[k], us[k], fs[k], ys[k] = x, u, f, y

    x0 = np.zeros(6) if x0 is None else x0
    _, steps, div = run_loop(plant, controller, faults, ref_table, x0, scenario.sim.dt,
                             record, rig=scenario.rig)
    reason = ExitReason.DIVERGED if div >= 0 else ExitReason.COMPLETED
    t = np.arange(steps) * scenario.sim.dt
    return Trajectory(t, xs[:steps], ref_table[:steps], us[:steps], fs[:steps], reason,
                      controller_name, scenario.name,
                      ys[:steps] if scenario.rig.hardware else None)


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
        for ctrl, n in controllers:
            ctrl.reset((n,))
            self.controllers.append(ctrl)
            self.slices.append(slice(start, start + n))
            start += n
        self.size: int = start

    def compute(self, x: _Floats, y_d: _Floats, dy_d: _Floats) -> _Floats:
        """Rotor forces (B, 4) from states (B, 6) and references (B, 3) or (3,)."""
        out = np.empty(x.shape[:-1] + (4,))
        per_row = np.ndim(y_d) == 2
        for sl, ctrl in zip(self.slices, self.controllers):
            out[sl] = ctrl.compute(x[sl], y_d[sl] if per_row else y_d, dy_d[sl]
                                   if np.ndim(dy_d) == 2 else dy_d)
        return out


def simulate_many(runs: Sequence[Tuple[Any, ...]],
                  x0: Optional[Sequence[Optional[npt.ArrayLike]]] = None,
                  inverse: Optional[Sequence[str]] = None) -> List[Trajectory]:
    """Simulate many runs at once on the batched path; they must share the timing.

    Parameters
    ----------
    runs : sequence of (Scenario, str) or (Scenario, str, dataclass)
        A scenario and a controller name, optionally with the design parameters to use
        instead of the scenario's.  Runs with the same controller, design and model of the
        plant (:meth:`Scenario.model`) share one controller object over their rows; plant,
        references and faults are per run.
    x0 : sequence of array_like (6,) or None, optional
        Each run's initial state (rad, rad/s); None, or an entry None, is rest.
    inverse : sequence of str, optional
        How each run's controller computes the inverse of (19) (one of
        ``allocation.INVERSES``); the right inverse by default.

    Returns
    -------
    list of Trajectory
        One per run, in order; a diverged run ends at the step it diverged, as with
        :func:`simulate`.

    Notes
    -----
    The batched plant step performs the same operations as the single one; a batch run
    agrees with :func:`simulate` to rounding (test_fault_sweep.py).

    """
    runs = [(r[0], r[1], r[2] if len(r) > 2 else r[0].controller_params(r[1])) for r in runs]
    first = runs[0][0]
    # One batch shares the timing and the rig's stages; each row has its own noise seed.
    rig = replace(first.rig, noise_seed=0)
    for sc, _, _ in runs:
        if sc.sim != first.sim or replace(sc.rig, noise_seed=0) != rig:
            raise ValueError(f'simulate_many: {sc.name} differs from {first.name} in timing '
                             'or rig; run them in separate batches')
    dt, n = first.sim.dt, first.sim.steps
    inv = list(inverse) if inverse is not None else ['right_inverse'] * len(runs)
    groups: Dict[Tuple[str, Any, Any, Any, str], List[int]] = {}
    for i, (sc, name, design) in enumerate(runs):
        groups.setdefault((name, design, sc.model(name), sc.rig_model(name), inv[i]),
                          []).append(i)
    order = [i for idx in groups.values() for i in idx]
    stack = ControllerStack([(make_loop_controller(name, model, rig, dt, design, how), len(idx))
                             for (name, design, model, rig, how), idx in groups.items()])
    b = len(order)
    tables: Dict[Any, _Floats] = {}
    ref = np.empty((n, b, 3))
    faults = FaultModel((b,))
    for row, i in enumerate(order):
        sc = runs[i][0]
        if sc.reference not in tables:
            tables[sc.reference] = sc.reference_table(n)
        ref[:, row] = tables[sc.reference]
        for fault in sc.faults:
            faults.schedule(fault, (row,))
    plants = [runs[i][0].plant for i in order]
    plant = HoverPlant(first.plant if all(p == first.plant for p in plants)
                       else StackedPlantParams(plants))
    xs, us, fs = np.empty((n, b, 6)), np.empty((n, b, 4)), np.empty((n, b, 4))
    hw = first.rig.hardware
    ys = np.empty((n, b, 6)) if hw else None

    def record(k: int, x: _Floats, u: _Floats, f: _Floats, y: _Floats) -> None:
        xs[k], us[k], fs[k] = x, u, f
        if ys is not None:
            ys[k] = y

    start = np.zeros((b, 6))
    for row, i in enumerate(order):
        if x0 is not None and x0[i] is not None:
            start[row] = np.asarray(x0[i], dtype=float)
    _, _, div = run_loop(plant, stack, faults, ref, start, dt, record,
                         single=False, rig=first.rig,
                         seeds=[runs[i][0].rig.noise_seed for i in order])
    out: List[Optional[Trajectory]] = [None] * len(runs)
    for row, i in enumerate(order):
        sc, name, _ = runs[i]
        steps = n if div[row] < 0 else int(div[row]) + 1
        reason = ExitReason.COMPLETED if div[row] < 0 else ExitReason.DIVERGED
        out[i] = Trajectory(np.arange(steps) * dt, xs[:steps, row], ref[:steps, row],
                            us[:steps, row], fs[:steps, row], reason, name, sc.name,
                            ys[:steps, row] if ys is not None else None)
    return cast(List[Trajectory], out)      # every run has its row in ``order``
