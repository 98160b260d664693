"""Run the paper's scenarios with both controllers on the offline simulator."""

from hover_afsmc.core.metrics import run_metrics
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import simulate

PAPER_SCENARIOS = ('normal', 'loe_u2', 'lip_u2', 'loe_u1')
CONTROLLER_NAMES = ('afsmc', 'lqr')


def paper_runs(scenarios=PAPER_SCENARIOS, controllers=CONTROLLER_NAMES, progress=None):
    """Simulate every (scenario, controller) and compute metrics against the healthy run.

    Returns
    -------
    rows : list of dict
        :func:`run_metrics` of each run.
    trajectories : dict
        ``(scenario, controller) -> Trajectory``.

    """
    rows, trajs, healthy = [], {}, {}
    for name in scenarios:
        sc = load_scenario(name)
        edges = SquareWave(sc.reference).edges(sc.sim.duration)
        t_fault = sc.fault_time if sc.fault_time is not None else 10.0
        for c in controllers:
            if progress:
                progress(f'simulating {name} / {c}')
            key = (sc.healthy().name, c)
            if key not in healthy:
                healthy[key] = simulate(sc.healthy(), c)
            traj = healthy[key] if not sc.faults else simulate(sc, c)
            trajs[(name, c)] = traj
            rows.append(run_metrics(traj, healthy[key], t_fault, edges))
    return rows, trajs
