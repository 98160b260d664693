"""``run_experiment``: one scenario through the ROS graph, recorded, one bag per loop.

Starts mcap_recorder, reference_generator, the controller(s) and plant_sim as separate
processes (the plan of :func:`hover_afsmc.graph.plan.plan_graph`), shows progress from
the plants' ``fault_status`` (stamped with plant time), stops everything cleanly when the
plants finish, and leaves ``DIR/<scenario>_<controller>/`` bags.

Exit codes: 0 every loop completed and every bag was finished; 1 a process failed or the
run timed out; 2 bad arguments; 3 a plant diverged; 130 interrupted (bags finished).
"""

import os
import pathlib
import signal
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import SingleThreadedExecutor
import yaml

from hover_afsmc.cli import OneLineParser
from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.rig import RIGS
from hover_afsmc.core.runconfig import parse_override
from hover_afsmc.graph.live import live_spec
from hover_afsmc.graph.plan import bag_name, CONTROLLER_HELP, loops_of, plan_run
from hover_afsmc.graph.plan import TIMING_MODES
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_info


def build_parser():
    """Command-line parser of ``run_experiment``."""
    p = OneLineParser(prog='run_experiment', description=__doc__.split('\n')[0])
    p.add_argument('--scenario', required=True, help='scenario name or YAML file')
    p.add_argument('--controller', default='both', help=CONTROLLER_HELP)
    p.add_argument('--mode', choices=TIMING_MODES, default=None,
                   help="timing mode (default: the parameter files', else lockstep)")
    p.add_argument('--rig', choices=RIGS, default=None,
                   help="ideal (the paper's equations) or hardware (the bench's parts); "
                        "default: the configuration's")
    p.add_argument('--out', required=True, help='directory for the bags and logs')
    p.add_argument('--duration', type=float, help='s of plant time (default: the scenario)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or 0); discovery is '
                        'localhost-only unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise')
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   help='a ROS parameter file of yours, over the package defaults and under '
                        'the scenario (repeatable; later files win)')
    p.add_argument('-p', '--param', action='append', default=[], metavar='[NODE:]NAME:=VALUE',
                   help='set a parameter over the scenario, for one node or for every node '
                        'that has it (repeatable)')
    p.add_argument('--timeout', type=float, help='wall s before giving up (default: '
                                                 '20 x duration + 60)')
    p.add_argument('--quiet', action='store_true', help='no progress line')
    p.add_argument('--live', nargs='?', type=int, const=8765, default=None, metavar='PORT',
                   help='also serve the loops to Foxglove on ws://127.0.0.1:PORT (default '
                        'port 8765)')
    layout = p.add_mutually_exclusive_group()
    layout.add_argument('--composed', dest='composed', action='store_true', default=None,
                        help="each loop's nodes and its recorder in one process (default "
                             'in lockstep: same bags, faster)')
    layout.add_argument('--per-node', dest='composed', action='store_false',
                        help='one process per node (default in realtime)')
    return p


class _Progress:
    """A one-line progress display fed by the plants' fault_status stamps."""

    def __init__(self, loops, domain_id, duration, quiet):
        self.duration = duration
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.times = {c: 0.0 for c in loops}
        self._last = 0.0
        self._node = None
        try:
            self._rclpy = rclpy
            self._ctx = rclpy.Context()
            rclpy.init(args=[], context=self._ctx, domain_id=domain_id)  # not our argv
            self._node = rclpy.create_node('run_experiment_progress', context=self._ctx)
            for c in loops:
                self._node.create_subscription(
                    DiagnosticArray, f'/{c}/fault_status',
                    lambda m, c=c: self._on_status(c, m), 10)
            self._ex = SingleThreadedExecutor(context=self._ctx)
            self._ex.add_node(self._node)
        except Exception:   # noqa: B902 - progress is optional, never fatal
            self._node = None

    def _on_status(self, loop, msg):
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'plant_time':
                    self.times[loop] = max(self.times[loop], float(kv.value))

    def __call__(self):
        """Spin briefly and redraw at most twice a second."""
        if self._node is not None:
            self._ex.spin_once(timeout_sec=0.0)
        now = time.monotonic()
        if self.quiet or now - self._last < (0.5 if self.tty else 5.0):
            return
        self._last = now
        parts = [f'{c} {t:6.2f}/{self.duration:g} s' for c, t in self.times.items()]
        line = '  plant time: ' + ', '.join(parts)
        sys.stderr.write(f'\r{line}   ' if self.tty else f'{line}\n')
        sys.stderr.flush()

    def close(self):
        """End the progress line and the progress node."""
        if not self.quiet and self.tty:
            sys.stderr.write('\n')
        if self._node is not None:
            self._node.destroy_node()
            self._rclpy.try_shutdown(context=self._ctx)


def run(args):
    """Run one experiment; return the exit code."""
    out = pathlib.Path(args.out)
    try:
        loops = loops_of(args.controller)
    except ConfigError as exc:
        sys.stderr.write(f'run_experiment: error: --controller: {exc}\n')
        return 2
    for c in loops:
        bag = out / bag_name(args.scenario, c)
        if bag.exists():
            sys.stderr.write(f'run_experiment: error: {bag} exists; choose another --out '
                             'or remove it\n')
            return 2
    if args.duration is not None and not args.duration > 0:
        sys.stderr.write('run_experiment: error: --duration must be > 0\n')
        return 2
    domain = args.domain_id if args.domain_id is not None else int(
        os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    log_dir = out / 'logs' / pathlib.Path(args.scenario).stem
    try:
        overrides = [parse_override(t) for t in args.param]
        plan = plan_run(args.controller, args.scenario, args.mode, args.params_file,
                        overrides, bag_dir=out, run_dir=log_dir, composed=args.composed,
                        duration=args.duration, rig=args.rig)
    except (ConfigError, OSError) as exc:
        sys.stderr.write(f'run_experiment: error: {exc}\n')
        return 2
    scenario = plan.config.scenario
    duration = plan.config.parameters['plant_sim']['duration']
    if not duration > 0:
        sys.stderr.write('run_experiment: error: the run has no end (duration '
                         f'{duration:g}): give --duration\n')
        return 2
    specs = plan.specs
    mode = plan.config.parameters['plant_sim']['timing_mode']
    if args.live is not None:
        specs.insert(0, live_spec(loops, args.live))
    graph = Graph(specs, log_dir, ros_env(domain_id=domain))
    progress = _Progress(loops, domain, duration, args.quiet)
    timeout = args.timeout or 20 * duration + 60
    plants = [f'{c}/plant_sim' for c in loops]
    interrupted = []
    previous = signal.signal(signal.SIGINT, lambda *a: interrupted.append(True))
    previous_term = signal.signal(signal.SIGTERM, lambda *a: interrupted.append(True))
    code = 0
    t0 = time.monotonic()
    print(f'run_experiment: {scenario.name}, {args.controller}, {mode}, {duration:g} s '
          f'of plant time, domain {domain} -> {out}', flush=True)
    print(f'  parameters: {plan.params_path}', flush=True)
    if mode == 'realtime' and len(loops) > 1 and (os.cpu_count() or 1) <= 2:
        # One realtime loop with its recorder takes over a core (docs/performance.md).
        sys.stderr.write(f'run_experiment: warning: two realtime loops need about 2.8 '
                         f'cores, this machine has {os.cpu_count()}: expect late commands '
                         'and missing states in the bags; run one loop at a time, or '
                         'lockstep\n')
    try:
        graph.start()
        end = time.monotonic() + timeout
        while time.monotonic() < end and not interrupted:
            codes = graph.poll()
            if all(codes[p] is not None for p in plants):
                break
            dead = [k for k, v in codes.items() if v is not None and k not in plants]
            if dead:
                sys.stderr.write(f'\nrun_experiment: {dead[0]} exited early with code '
                                 f'{codes[dead[0]]}; see {graph.log_dir}\n')
                code = 1
                break
            progress()
            time.sleep(0.05)
        else:
            if not interrupted:
                sys.stderr.write(f'\nrun_experiment: timed out after {timeout:g} s\n')
                code = 1
    finally:
        progress.close()
        codes = graph.stop()
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGTERM, previous_term)
    if interrupted:
        sys.stderr.write('run_experiment: interrupted; every process stopped, bags '
                         'finished\n')
        return 130
    plant_codes = {p: codes.get(p) for p in plants}
    if any(v == 3 for v in plant_codes.values()):
        code = 3
    elif code == 0 and any(v != 0 for v in plant_codes.values()):
        code = 1
    bad_rec = {k: v for k, v in codes.items() if k.endswith('mcap_recorder') and v != 0}
    if bad_rec and code == 0:
        code = 1
    wall = time.monotonic() - t0
    for c in loops:
        bag = out / bag_name(args.scenario, c)
        ok = (bag / 'metadata.yaml').exists()
        missing = _missing_states(bag) if ok else None
        print(f'  {c}: plant exit {plant_codes[f"{c}/plant_sim"]}, bag '
              f'{"complete" if ok else "MISSING"}: {bag}'
              + (f' ({missing} state(s) missing: the recorder fell behind)'
                 if missing else ''))
    print(f'run_experiment: {"done" if code == 0 else "FAILED (code %d)" % code} in '
          f'{wall:.1f} s wall ({duration / wall:.2f}x real time incl. start-up)')
    return code


def _missing_states(bag):
    """States the recorder counted as missing (gaps in the stamps), from metadata.yaml."""
    try:
        return int(bag_info(bag)['custom_data'].get('missing_states', 0))
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return None


def main(argv=None):
    """Entry point."""
    return run(build_parser().parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
