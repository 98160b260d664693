"""Shared helpers of the graph benchmarks: run a planned graph, read CPU, logs and bags."""

import json
import os
import pathlib
import re
import tempfile
import time

import numpy as np

from hover_afsmc.graph.plan import plan_graph
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_topics, mcap_path
from hover_afsmc.recording.cdr import read_clock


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
    ``tail``: s from the plants' last step to their exit (within the 20 ms of polling);
    ``timing``: :func:`state_timing` of each realtime bag.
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
    bags, timing = {}, {}
    if record:
        for d in sorted((tmp / 'bags').iterdir()):
            if (d / 'metadata.yaml').exists():
                bags[d.name] = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(d).items()}
                bags[d.name]['_bytes'] = sum(f.stat().st_size for f in d.glob('*.mcap'))
                if mode == 'realtime':
                    timing[d.name] = state_timing(d)
    span = stepping if stepping == stepping else whole
    tail = t_exit - t_complete if t_complete is not None else float('nan')
    return {'stepping': stepping, 'whole': whole, 'wall': span, 'tail': tail,
            'cpu': {k: (cpu1[k] - cpu0[k]) / span for k in cpu0},
            'stats': stats, 'bags': bags, 'timing': timing, 'compute': compute, 'dir': tmp}


def _caught_up(stats):
    """Return the steps that the overruns caught up, as the decoded loop_stats name them."""
    steps = set()
    for msg in stats:
        for kv in msg.status[0].values:
            if kv.key == 'overrun_at':
                for item in kv.value.split():
                    first, n = (int(v) for v in item.split('+'))
                    steps.update(range(first, first + n))
    return steps


def state_timing(bag_dir, gap_ms=20.0):
    """How a realtime bag's states kept time: each stamp against its DDS publish time.

    Returns dict: ``drift_ms`` (publish time minus stamp of the timed states, sorted: the
    ones an overrun caught up, named in loop_stats, are published late by design),
    ``caught_up_drift_max_ms`` (theirs), ``gaps`` (publish-time gaps of ``gap_ms`` or
    more between consecutive states) and ``gap_max_ms``, ``stamp_rate_hz`` (steps per
    second of publish time, first to last state) and ``missing`` (steps without a state).
    The bag is read once: the states, the plant's status (the time origin), loop_stats.
    """
    from mcap.reader import make_reader
    from hover_afsmc.analysis.bags import decode, origin_of
    stamps, published = [], []
    status, stats = [], []
    topics = [t for t in bag_topics(bag_dir)
              if t.endswith(('/state', '/fault_status', '/loop_stats'))]
    first_status = next((t for t in topics if t.endswith('/fault_status')), None)
    with open(mcap_path(bag_dir), 'rb') as fh:
        for schema, channel, message in make_reader(fh).iter_messages(topics=topics,
                                                                      log_time_order=False):
            if channel.topic.endswith('/state'):
                stamps.append(read_clock(message.data))       # its header's stamp
                published.append(message.publish_time)
            elif channel.topic == first_status:
                status.append((message.log_time, message.data, schema.name))
            elif channel.topic.endswith('/loop_stats'):
                stats.append((message.data, schema.name))
    if len(stamps) < 2:
        return {}
    # The origin is the first status in log time that carries one, as analysis.bags reads it.
    origin = origin_of(decode(raw, name) for _, raw, name in sorted(status))
    order = np.argsort(stamps)
    st, pub = np.array(stamps)[order], np.array(published)[order]
    gaps = np.diff(pub) / 1e6
    ks = np.round((st - origin) / 1e6).astype(np.int64)     # dt 1 ms
    caught = np.isin(ks, sorted(_caught_up(decode(raw, name) for raw, name in stats)))
    drift = (pub - st) / 1e6
    return {'drift_ms': np.sort(drift[~caught]),
            'caught_up_drift_max_ms': float(drift[caught].max()) if caught.any() else 0.0,
            'gaps': int((gaps >= gap_ms).sum()), 'gap_max_ms': float(gaps.max()),
            'stamp_rate_hz': float((ks[-1] - ks[0]) / ((pub[-1] - pub[0]) * 1e-9)),
            'missing': int(ks[-1] - ks[0] + 1 - len(st))}
