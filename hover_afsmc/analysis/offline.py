"""Run the paper's scenarios with the registered controllers on the offline simulator."""

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from hover_afsmc.core.controllers import PAPER_PAIR
from hover_afsmc.core.metrics import run_metrics
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate, Trajectory

PAPER_SCENARIOS = ('normal', 'loe_u2', 'lip_u2', 'loe_u1')
#: The paper's four scenarios and ``yaw_step``, which makes the yaw claim of Fig. 5 testable.
DEMO_SCENARIOS = PAPER_SCENARIOS + ('yaw_step',)
CONTROLLER_NAMES = PAPER_PAIR


def paper_runs(scenarios: Sequence[str] = PAPER_SCENARIOS,
               controllers: Sequence[str] = CONTROLLER_NAMES,
               progress: Optional[Callable[[str], None]] = None
               ) -> Tuple[List[Dict[str, Any]], Dict[Tuple[str, str], Trajectory]]:
    """Simulate every (scenario, controller) and compute metrics against the healthy run.

    A faulty scenario's healthy run is the same controller's ``normal`` run when the two
    share plant and reference, else its own scenario without faults.

    Returns
    -------
    rows : list of dict
        :func:`run_metrics` of each run.
    trajectories : dict
        ``(scenario, controller) -> Trajectory``.

    """
    rows: List[Dict[str, Any]] = []
    trajs: Dict[Tuple[str, str], Trajectory] = {}
    healthy: Dict[Tuple[str, str], Trajectory] = {}
    normal = load_scenario('normal')
    for name in scenarios:
        sc = load_scenario(name)
        edges = SquareWave(sc.reference).edges(sc.sim.duration)
        twin = normal if (sc.plant == normal.plant and sc.reference == normal.reference
                          and sc.sim == normal.sim) else sc.healthy()
        for c in controllers:
            if progress:
                progress(f'simulating {name} / {c}')
            key = (twin.name, c)
            if key not in healthy:
                healthy[key] = simulate(twin, c)
            traj = healthy[key] if sc is twin else simulate(sc, c)
            trajs[(name, c)] = traj
            rows.append(run_metrics(traj, healthy[key] if sc.faults else None, sc.fault_time,
                                    edges))
    return rows, trajs
