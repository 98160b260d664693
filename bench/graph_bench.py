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


def _stamp(text, pattern):
    """ROS log time (s) of the first line matching ``pattern``, or None."""
    m = re.search(r'\[(\d+\.\d+)\] \[[\w.]+\]: ' + pattern, text)
    return float(m.group(1)) if m else None


def run_graph(controller, scenario, mode, duration, domain, env_extra=None, record=True,
              composed=False, extra=None, extra_specs=(), sample=None):
    """Run one experiment; return dict(stepping, whole, cpu per process, stats, bags).

    ``stepping``: s from the plants' first step to their last ('controller found' to 'run
    complete' in their logs); ``whole``: s from starting the processes to their exit;
    ``cpu``: cores used by each process over the stepping (whole-run CPU minus start-up);
    ``tail``: s from the plants' last step to their exit (within the 20 ms of polling).
    ``extra_specs`` are started before the loop (a viewer); ``sample(graph)`` is called
    every 20 ms while the plants step.
    """
    tmp = pathlib.Path(tempfile.mkdtemp(prefix='hover_bench_'))
    extra = {k: dict(v) for k, v in (extra or {}).items()}
    extra.setdefault('plant_sim', {})['duration'] = duration
    specs = plan_graph(controller, scenario, mode, extra=extra,
                       bag_dir=tmp / 'bags' if record else None, composed=composed)
    specs = list(extra_specs) + specs
    env = ros_env(domain_id=domain)
    env.update(env_extra or {})
    graph = Graph(specs, tmp / 'logs', env)
    plants = [k for k in (s.key for s in specs) if k.endswith('plant_sim')]
    t_begin = time.monotonic()
    with graph:
        while time.monotonic() - t_begin < 120 and not all(
                'controller found' in graph.log_text(p) for p in plants):
            time.sleep(0.02)
        cpu0 = {k: cpu_seconds(p.pid) for k, p in graph.procs.items()}
        cpu1 = dict(cpu0)
        t_complete = None
        while time.monotonic() - t_begin < 20 * duration + 60:
            alive = {k: p for k, p in graph.procs.items() if p.poll() is None}
            for k, p in alive.items():
                try:
                    cpu1[k] = cpu_seconds(p.pid)
                except OSError:
                    pass
            if all('run complete' in graph.log_text(p) for p in plants) or all(
                    graph.procs[p].poll() is not None for p in plants):
                t_complete = time.monotonic()
                break
            if sample is not None:
                sample(graph)
            time.sleep(0.02)
        graph.wait(plants, 60)
        t_exit = time.monotonic()
        whole = t_exit - t_begin
    logs = {s.key: graph.log_text(s.key) for s in specs}
    starts = [_stamp(logs[p], 'controller found') for p in plants]
    ends = [_stamp(logs[p], 'run complete') for p in plants]
    stepping = (max(ends) - min(starts)) if None not in starts + ends else float('nan')
    stats = {}
    for p in plants:
        m = re.search(r'loop statistics: (\{.*\})', logs[p])
        stats[p] = json.loads(m.group(1)) if m else {}
    compute = {}
    for s in specs:
        m = re.search(r'\[(\w+)_controller\] answered \d+ states; core compute p50 '
                      r'([0-9.]+) us, p99 ([0-9.]+) us', logs[s.key])
        if m:
            compute[f'{s.namespace.strip("/")}/{m.group(1)}_controller'] = (
                float(m.group(2)), float(m.group(3)))
    bags = {}
    if record:
        for d in sorted((tmp / 'bags').iterdir()):
            if (d / 'metadata.yaml').exists():
                bags[d.name] = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(d).items()}
                bags[d.name]['_bytes'] = sum(f.stat().st_size for f in d.glob('*.mcap'))
    span = stepping if stepping == stepping else whole
    tail = t_exit - t_complete if t_complete is not None else float('nan')
    return {'stepping': stepping, 'whole': whole, 'wall': span, 'tail': tail,
            'cpu': {k: (cpu1[k] - cpu0[k]) / span for k in cpu0},
            'stats': stats, 'bags': bags, 'compute': compute, 'dir': tmp}
