"""A planned graph and a probe started together, for the graph tests; always cleaned up."""

import contextlib

from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.testing.probe import fresh_domain, Probe


@contextlib.contextmanager
def running_graph(tmp_path, topics, controller='afsmc', scenario='normal', mode='lockstep',
                  extra=None, start=True, bag_dir=None, pace=None, reliable=True):
    """Yield (graph, probe): the probe listens before the graph starts.

    ``pace``: a namespace whose lockstep plant the probe paces; ``reliable``: the probe's
    reliability (see :class:`Probe`).
    """
    domain = fresh_domain()
    probe = Probe(domain, topics, reliable=reliable,
                  pace=None if pace is None else (f'{pace}/state', f'{pace}/record_progress'))
    extra = dict(extra or {})
    # 2 s after matching (the default is 0.5 s): the probe must have matched before step 0.
    extra['plant_sim'] = {'start_delay': 2.0, **extra.get('plant_sim', {})}
    # The plant waits for its planned state readers and this probe.
    specs = plan_graph(controller, scenario, mode, extra=extra, bag_dir=bag_dir,
                       run_dir=tmp_path / 'run', observers=1)
    graph = Graph(specs, tmp_path / 'logs', ros_env(domain_id=domain))
    try:
        if start:
            graph.start()
        yield graph, probe
    finally:
        graph.stop()
        probe.close()
