"""``paper_demo``: the paper's experiment through the ROS graph, recorded and compared.

Runs the demo's scenarios with both controllers side by side, in lockstep, one
``run_experiment`` each; then ``compare_runs`` on their bags.  In lockstep the report's
offline parts (which need no bag) are computed meanwhile, at a lower priority than the
graph's nodes, into the report's cache.  Prints the metrics table and the claims'
verdicts, and says where the report is.
"""

import ctypes
import multiprocessing
import os
import pathlib
import signal
import sys
import time
from typing import Any, Optional, Sequence, Tuple

from hover_afsmc.analysis.cache import available_cpus, Cache, default_dir, kill_workers
from hover_afsmc.analysis.offline import DEMO_SCENARIOS
from hover_afsmc.cli import controllers_arg, OneLineParser
from hover_afsmc.cli import compare_runs, run_experiment

#: How much lower the offline parts run than the graph's nodes (a nice increment): they
#: take the CPU the lockstep loops leave while they wait for each other.
NICE = 10
#: s a stopped computation may take to stop its workers before it is killed with them.
STOP_WAIT = 5.0
#: prctl's option: the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1


def _offline_parts(cache_dir: str, jobs: int, controllers: Sequence[str], conn: Any,
                   parent: int) -> None:
    """Compute the report's offline parts into its cache (the target of a process)."""
    os.setpgrp()            # its pool's workers in its group: one signal stops them all
    os.nice(NICE)
    signal.signal(signal.SIGTERM, _stop_workers)
    _stop_with(parent)
    try:
        from hover_afsmc.analysis.report import offline_parts  # heavy: matplotlib
        cache = Cache(pathlib.Path(cache_dir), jobs)
        t0 = time.monotonic()
        offline_parts(cache, controllers=controllers)
        said: Any = (cache.misses, cache.hits, time.monotonic() - t0)
    except Exception as exc:   # noqa: B902 - said in one line; the report computes them
        said = f'{type(exc).__name__}: {exc}'
    try:
        conn.send(said)
    except OSError:         # paper_demo is gone: nobody to tell
        pass
    conn.close()


def _stop_with(parent: int) -> None:
    """Have the kernel send this process SIGTERM when ``parent`` dies (Linux), or stop now."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):    # not Linux: paper_demo's own stop() only
        return
    if os.getppid() != parent:           # it died before the request took
        raise SystemExit(128 + signal.SIGTERM)


def _stop_workers(signum: int, frame: Any) -> None:
    """Stop the pool's workers, then this process (so it frees its semaphores as it exits)."""
    kill_workers()
    raise SystemExit(128 + signum)


class OfflineBeside:
    """The report's offline parts, computed in a process of their own while the graph runs."""

    def __init__(self, controllers: Sequence[str]) -> None:
        ctx = multiprocessing.get_context('spawn')
        self._result, send = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_offline_parts, args=(
            str(default_dir()), available_cpus(), tuple(controllers), send, os.getpid()))
        # Born deaf to the terminal's Ctrl-C (it and its workers are stopped by stop()).
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            self.process.start()
        finally:
            signal.signal(signal.SIGINT, previous)
        send.close()

    def finish(self) -> Tuple[Optional[Tuple[int, int, float]], str]:
        """Wait for them; return ((computed, from the cache, s), '') or (None, why not)."""
        try:
            got = self._result.recv()
        except EOFError:
            self.process.join()
            got = f'its process exited with code {self.process.exitcode}'
        self.process.join()
        return (got, '') if isinstance(got, tuple) else (None, str(got))

    def stop(self) -> None:
        """Stop them if they still run, and whatever is left of their workers' group."""
        self.process.terminate()
        self.process.join(STOP_WAIT)
        if self.process.is_alive():
            self.process.kill()             # it did not stop in time: its group goes too
        self.process.join()
        try:                                # a worker it started as it stopped, if any
            os.killpg(self.process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def main(argv=None):
    """Entry point."""
    p = OneLineParser(prog='paper_demo', description=__doc__.split('\n')[0])
    p.add_argument('--out', default=None, help='output directory (default runs/demo-<time>)')
    p.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    p.add_argument('--duration', type=float, help='s of plant time per run (default 30)')
    p.add_argument('--domain-id', type=int, default=None)
    p.add_argument('--scenarios', default=','.join(DEMO_SCENARIOS))
    p.add_argument('--controllers', type=controllers_arg, default='afsmc,lqr',
                   help='the loops of each run, side by side (comma-separated); any beyond '
                        "afsmc and lqr is judged in the AFSMC's place and as its baseline")
    args = p.parse_args(argv)
    out = pathlib.Path(args.out or f'runs/demo-{time.strftime("%Y%m%d-%H%M%S")}')
    bags = out / 'bags'
    t0 = time.monotonic()
    # Not beside realtime loops: they keep the wall clock, and would pay for it.
    beside = OfflineBeside(args.controllers) if args.mode == 'lockstep' else None
    try:
        return _demo(args, out, bags, beside, t0)
    except KeyboardInterrupt:
        print('paper_demo: interrupted', flush=True)
        return 130
    finally:
        if beside is not None:
            beside.stop()


def _demo(args: Any, out: pathlib.Path, bags: pathlib.Path, beside: Optional[OfflineBeside],
          t0: float) -> int:
    """Run the graph, wait for the offline parts beside it, write the report."""
    code = _run_graph(args, bags)
    if code != 0:
        return code
    if beside is not None:
        print("paper_demo: the report's offline parts, computed beside the graph: "
              'waiting for the last of them', flush=True)
        done, why = beside.finish()
        if done is not None:
            print(f'paper_demo: {done[0]} offline parts computed beside the graph, '
                  f'{done[1]} taken from the cache, in {done[2]:.0f} s', flush=True)
        else:
            print(f'paper_demo: the offline parts beside the graph failed ({why}); '
                  'the report computes them', flush=True)
    code = compare_runs.main([str(bags), '--out', str(out / 'report'),
                              '--title', "The paper's experiment through the ROS graph",
                              '--controllers', ','.join(args.controllers)])
    print(f'paper_demo: {time.monotonic() - t0:.0f} s; bags in {bags}, report in '
          f'{out / "report" / "report.md"}')
    return code


def _run_graph(args: Any, bags: pathlib.Path) -> int:
    """Run each scenario through the graph; return the first failure's exit code (0: none)."""
    scenarios = args.scenarios.split(',')
    for i, scen in enumerate(scenarios):
        print(f'[{i + 1}/{len(scenarios)}] {scen}', flush=True)
        argv = ['--scenario', scen, '--controller', ','.join(args.controllers),
                '--mode', args.mode, '--out', str(bags)]
        if args.duration:
            argv += ['--duration', str(args.duration)]
        if args.domain_id is not None:
            argv += ['--domain-id', str(args.domain_id)]
        code = run_experiment.main(argv)
        if code != 0:
            print(f'paper_demo: {scen} failed (exit {code}); logs in {bags / "logs"}')
            return code
    return 0


if __name__ == '__main__':
    sys.exit(main())
