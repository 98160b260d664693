"""Shared helpers of the graph benchmarks: run a planned graph, read CPU, logs and bags."""

import json
import os
import pathlib
import re
import tempfile
import time

from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_topics


def cpu_seconds(pid):
    """User + system CPU seconds of a process so far."""
    with open(f'/proc/{pid}/stat') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_graph(controller, scenario, mode, duration, domain, env_extra=None, record=True,
              composed=False):
    """Run one experiment; return dict(wall, cpu per process, plant stats, bag counts)."""
    tmp = pathlib.Path(tempfile.mkdtemp(prefix='hover_bench_'))
    specs = plan_graph(controller, scenario, mode, extra={'plant_sim': {'duration': duration}},
                       bag_dir=tmp / 'bags' if record else None, composed=composed)
    env = ros_env(domain_id=domain)
    env.update(env_extra or {})
    graph = Graph(specs, tmp / 'logs', env)
    plants = [k for k in (s.key for s in specs) if k.endswith('plant_sim')]
    cpu0 = {}
    with graph:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120 and not all(
                'controller found' in graph.log_text(p) for p in plants):
            time.sleep(0.05)
        t_start = time.monotonic()
        cpu0 = {k: cpu_seconds(p.pid) for k, p in graph.procs.items()}
        cpu1 = dict(cpu0)
        while time.monotonic() - t_start < 20 * duration + 60:
            alive = {k: p for k, p in graph.procs.items() if p.poll() is None}
            for k, p in alive.items():
                try:
                    cpu1[k] = cpu_seconds(p.pid)
                except OSError:
                    pass
            if all(graph.procs[p].poll() is not None for p in plants):
                break
            time.sleep(0.1)
        wall = time.monotonic() - t_start
    stats = {}
    for p in plants:
        m = re.search(r'loop statistics: (\{.*\})', graph.log_text(p))
        stats[p] = json.loads(m.group(1)) if m else {}
    compute = {}
    for s in specs:
        m = re.search(r'core compute p50 ([0-9.]+) us, p99 ([0-9.]+) us', graph.log_text(s.key))
        if m:
            compute[s.key] = (float(m.group(1)), float(m.group(2)))
    bags = {}
    if record:
        for d in sorted((tmp / 'bags').iterdir()):
            if (d / 'metadata.yaml').exists():
                bags[d.name] = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(d).items()}
                bags[d.name]['_bytes'] = sum(f.stat().st_size for f in d.glob('*.mcap'))
    return {'wall': wall, 'cpu': {k: (cpu1[k] - cpu0[k]) / wall for k in cpu0},
            'stats': stats, 'bags': bags, 'compute': compute, 'dir': tmp}
