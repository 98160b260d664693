"""The engine's speed side by side: compiled kernels, the NumPy path, and older code.

Each figure is timed in a child process of its own (the kernels are chosen at import),
the variants interleaved round by round so that the machine's drift hits them alike, and
the best of ``--rounds`` is printed (process CPU time).  ``--baseline REV`` adds older code
(a git revision, checked out for the run in a temporary worktree, or a directory that
holds a checkout), run with the same interpreter.

- ``single``: one 30 s offline run of each controller (loe_u2), microseconds per step and
  times real time;
- ``batch``: a campaign batch of 100 samples of 2 s AFSMC runs with parameter mismatch,
  runs per second per core;
- ``shipped``: the shipped campaign ``parameter_mismatch``'s first 10 samples (30 s runs,
  both controllers, each faulty run with its healthy twin), runs per second per core;
- ``rig``: one of the report's rig sweep batches (three designs of three controllers on
  the claims' five scenarios, two plants, the runs shortened to 5 s), runs per second;
- the kernels' load (or first compile) time in a fresh process.
"""

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]

CAMPAIGN = '''
name: bench
scenario: normal
controllers: [afsmc]
samples: 100
seed: 1
duration: 2.0
traces: 0
vary:
  mismatch.J_phi: {dist: uniform, low: -0.2, high: 0.2}
  mismatch.J_theta: {dist: uniform, low: -0.2, high: 0.2}
  mismatch.K_p: {dist: uniform, low: -0.2, high: 0.2}
'''

CHILD = r'''
import json, sys, time
try:
    from hover_afsmc.core.runconfig import load_scenario
except ImportError:             # older code: it lived in scenario
    from hover_afsmc.core.scenario import load_scenario
from hover_afsmc.core.simulator import simulate
what, arg = sys.argv[1], sys.argv[2]
out = {}
t0 = time.perf_counter()
try:
    from hover_afsmc.core import kernels
    out['path'] = kernels.path()
except ImportError:
    kernels = None
    out['path'] = 'baseline'
if what == 'single':
    sc = load_scenario('loe_u2')
    simulate(sc, arg)           # the first run: loads (or compiles) the kernels
    out['first'] = time.perf_counter() - t0
    t = time.process_time()
    simulate(sc, arg)
    el = time.process_time() - t
    out['us_per_step'] = el / sc.sim.steps * 1e6
    out['x_real_time'] = sc.sim.duration / el
elif what == 'rig':
    from dataclasses import replace
    from hover_afsmc.analysis import rigs
    case = replace(rigs.TAU_CASES[2], duration=float(arg))
    rigs.run_case(replace(case, duration=0.1), rigs.SWEEP_DESIGNS, rigs.PLANTS)
    t = time.process_time()
    res = rigs.run_case(case, rigs.SWEEP_DESIGNS, rigs.PLANTS)
    out['runs_per_s'] = res.runs / (time.process_time() - t)
else:
    try:
        from hover_afsmc.campaign.reader import read_campaign
        from hover_afsmc.campaign.runner import run_batch
    except ImportError:
        from hover_afsmc.core.campaign import read_campaign, run_batch
    if what == 'shipped':           # the shipped campaign's own runs: arg samples
        camp = read_campaign('parameter_mismatch')
        run_batch(camp, range(1))
        t = time.process_time()
        rows = run_batch(camp, range(int(arg)))
    else:
        camp = read_campaign(arg)
        run_batch(camp, range(5))
        t = time.process_time()
        rows = run_batch(camp, range(100))
    out['runs_per_s'] = len(rows) / (time.process_time() - t)
if kernels is not None:
    out['load'] = sum(kernels.compile_seconds().values())
print(json.dumps(out))
'''


def _child(tree, env_path, what, arg):
    env = dict(os.environ, PYTHONPATH=str(tree))
    if env_path:
        env['HOVER_AFSMC_KERNELS'] = env_path
    r = subprocess.run([sys.executable, '-c', CHILD, what, arg], capture_output=True,
                       text=True, env=env, cwd=tree, timeout=1200)
    if r.returncode != 0:
        raise SystemExit(f'bench_engine: {what} {arg} in {tree}: {r.stderr.strip()[-400:]}')
    return json.loads(r.stdout.strip().splitlines()[-1])


def main():
    """Time the variants, interleaved, and print the tables."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--rounds', type=int, default=3)
    p.add_argument('--baseline', default=None,
                   help='older code to time beside this one: a git revision or a checkout')
    args = p.parse_args()
    variants = [('kernels', ROOT, 'numba'), ('numpy', ROOT, 'numpy')]
    worktree = None
    if args.baseline is not None:
        tree = pathlib.Path(args.baseline)
        if not tree.is_dir():
            worktree = pathlib.Path(tempfile.mkdtemp()) / 'baseline'
            subprocess.run(['git', 'worktree', 'add', '--detach', '-q', str(worktree),
                            args.baseline], cwd=ROOT, check=True)
            tree = worktree
        variants.append((f'baseline {args.baseline}', tree.resolve(), None))
    try:
        _run(args, variants)
    finally:
        if worktree is not None:
            subprocess.run(['git', 'worktree', 'remove', '--force', str(worktree)], cwd=ROOT,
                           check=False)


def _run(args, variants):
    """Time every variant, interleaved round by round, and print the tables."""
    camp = pathlib.Path(tempfile.mkdtemp()) / 'bench.yaml'
    camp.write_text(CAMPAIGN)
    best = {}
    for _ in range(args.rounds):
        for name, tree, env in variants:
            for ctrl in ('afsmc', 'lqr'):
                r = _child(tree, env, 'single', ctrl)
                key = (name, ctrl)
                if key not in best or r['us_per_step'] < best[key]['us_per_step']:
                    best[key] = r
            for what, arg in (('batch', str(camp)), ('rig', '5.0'), ('shipped', '10')):
                r = _child(tree, env, what, arg)
                key = (name, what)
                if key not in best or r['runs_per_s'] > best[key]['runs_per_s']:
                    best[key] = r
    print(f'# engine, best of {args.rounds} interleaved rounds (process CPU time), '
          f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores')
    print(f'{"variant":22s} {"afsmc us/step":>13s} {"x real":>7s} {"lqr us/step":>12s} '
          f'{"x real":>7s} {"batch runs/s":>13s} {"rig runs/s":>11s} {"shipped runs/s":>15s} '
          f'{"load (s)":>9s}')
    for name, _, _ in variants:
        a, q, b = best[(name, 'afsmc')], best[(name, 'lqr')], best[(name, 'batch')]
        load = a.get('load')
        print(f'{name:22s} {a["us_per_step"]:13.1f} {a["x_real_time"]:7.1f} '
              f'{q["us_per_step"]:12.1f} {q["x_real_time"]:7.1f} {b["runs_per_s"]:13.1f} '
              f'{best[(name, "rig")]["runs_per_s"]:11.1f} '
              f'{best[(name, "shipped")]["runs_per_s"]:15.2f} '
              f'{"-" if load is None else f"{load:.2f}":>9s}')
    for what in ('batch', 'rig', 'shipped'):
        ref = best[(variants[-1][0], what)]['runs_per_s']
        print(f'{what} speed-up against {variants[-1][0]}: '
              + ', '.join(f'{name} {best[(name, what)]["runs_per_s"] / ref:.2f}x'
                          for name, _, _ in variants))


if __name__ == '__main__':
    main()
