"""The offline closed-loop simulator: one run, or a batch of runs, as full trajectories.

Step k (t_k = k dt): the sensors read x_k (the state itself on the ideal rig), the
controller computes the command u_k from that and the reference of step k, and the
plant side (:class:`~hover_afsmc.core.stepper.LoopStepper`: actuators, input limit,
faults, RK4) moves on to x_(k+1).  The node graph performs exactly the same sequence.
Both are specifications over the engine (:func:`hover_afsmc.core.engine.run_batch`)
that keep every step.
"""

from dataclasses import dataclass
import enum
from typing import Any, List, Optional, Sequence, Tuple, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from hover_afsmc.core._types import StrPath
from hover_afsmc.core.engine import BatchResult, Run, run_batch

if TYPE_CHECKING:     # for the annotations only
    from hover_afsmc.core.scenario import Scenario

#: Arrays of floats (shapes in the docstrings).
_Floats = npt.NDArray[np.float64]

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


def _trajectory(result: BatchResult, run: Run, index: int) -> Trajectory:
    """Return one traced run of a batch as a Trajectory, ending at its divergence."""
    sc = run.scenario
    hw = sc.rig.hardware
    rows = {name: result.trace(index, name) for name in ('x', 'u', 'f', 'ref')}
    steps = len(rows['x'])
    div = int(result.diverged_at[index])
    reason = ExitReason.COMPLETED if div < 0 else ExitReason.DIVERGED
    return Trajectory(np.arange(steps) * result.dt, rows['x'], rows['ref'], rows['u'],
                      rows['f'], reason, run.controller, sc.name,
                      result.trace(index, 'y') if hw else None)


def simulate(scenario: 'Scenario', controller_name: str, x0: Optional[npt.ArrayLike] = None
             ) -> Trajectory:
    """Simulate one run of ``scenario`` with controller ``controller_name``.

    It runs on the engine's scalar path, the one ``plant_sim`` steps, so the lockstep
    graph reproduces it to the bit.

    Returns
    -------
    Trajectory
        ``scenario.sim.steps`` rows, fewer if the state diverged.

    """
    start = None if x0 is None else tuple(np.asarray(x0, dtype=float).tolist())
    run = Run(scenario, controller_name, x0=start)
    return _trajectory(run_batch([run], metrics=False, stride=1, single=True), run, 0)


def simulate_many(runs: Sequence[Tuple[Any, ...]],
                  x0: Optional[Sequence[Optional[npt.ArrayLike]]] = None,
                  inverse: Optional[Sequence[str]] = None) -> List[Trajectory]:
    """Simulate many runs at once on the batched engine; they must share the timing.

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
    specs = []
    for i, r in enumerate(runs):
        start = None if x0 is None or x0[i] is None else tuple(
            np.asarray(x0[i], dtype=float).tolist())
        specs.append(Run(r[0], r[1], r[2] if len(r) > 2 else None, start,
                         inverse[i] if inverse is not None else 'right_inverse'))
    result = run_batch(specs, metrics=False, stride=1, single=False)
    return [_trajectory(result, spec, i) for i, spec in enumerate(specs)]
