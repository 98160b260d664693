"""``fault_sweep``: where each controller holds, over every fault the model allows.

Runs the batched offline simulator over a grid of actuator x fault mode x value x onset
(x reference amplitude) and writes DIR/sweep.csv, heatmaps, difference maps and
summary.md.  ``--quick`` is a small grid that finishes in seconds.
"""

import os
import pathlib
import sys
import time

from hover_afsmc.cli import controllers_arg, OneLineParser
from hover_afsmc.analysis.sweep import GridError, make_grid, parse_range, run_sweep
from hover_afsmc.analysis.sweep_report import compute, figures, render, write_csv
from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.controllers import ControllerFault
from hover_afsmc.core.runconfig import load_scenario


def build_parser():
    """Command-line parser of ``fault_sweep``."""
    p = OneLineParser(prog='fault_sweep', description=__doc__.split('\n')[0])
    p.add_argument('--controller', type=controllers_arg, default='both',
                   help='a controller, a comma-separated list, or both (afsmc,lqr)')
    p.add_argument('--out', required=True)
    p.add_argument('--scenario', default='normal', help='base scenario (plant, reference)')
    p.add_argument('--actuators', default='1,2,3,4')
    p.add_argument('--modes', default='loe,lip')
    p.add_argument('--effectiveness', default='0.05:0.95:10', help='lambda START:STOP:N')
    p.add_argument('--stuck', default='-2:2:9', help='stuck force START:STOP:N (N)')
    p.add_argument('--stuck-hold', action='store_true', help='also lock at the held force')
    p.add_argument('--onset', default='10', help='onset times S[,S...] (s)')
    p.add_argument('--duration', type=float, help='s per run (default 30; 12 with --quick)')
    p.add_argument('--amplitude', default='2', help='roll/pitch amplitude(s) A[,A...] (deg)')
    p.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    p.add_argument('--quick', action='store_true',
                   help='a small grid: u1, u2; lambda 0.3, 0.7; stuck 0.5 N and hold; 12 s')
    return p


def _floats(text, name):
    try:
        return [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise GridError(f'--{name}: expected numbers separated by commas, got {text!r}') \
            from None


def main(argv=None):
    """Entry point: 0 done, 2 bad arguments (an --out that cannot be made among them).

    1 if a controller misbehaved (raised, returned non-finite forces or a wrong shape):
    one line says which and what it did, and nothing is written.
    """
    args = build_parser().parse_args(argv)
    try:
        if args.quick:
            args.actuators, args.effectiveness, args.stuck = '1,2', '0.3:0.7:2', '0.5'
            args.stuck_hold, args.onset = True, '10'
            args.duration = 12.0 if args.duration is None else args.duration
        if args.duration is None:
            args.duration = 30.0
        base = load_scenario(args.scenario)
        if not args.duration > 0:
            raise GridError('--duration must be > 0')
        try:
            actuators = [int(a) for a in args.actuators.split(',') if a.strip()]
        except ValueError:
            raise GridError(f'--actuators: expected integers 1-4, got {args.actuators!r}') \
                from None
        controllers = list(args.controller)
        points = make_grid(controllers, actuators,
                           [m.strip() for m in args.modes.split(',') if m.strip()],
                           parse_range(args.effectiveness, 'effectiveness'),
                           parse_range(args.stuck, 'stuck'), args.stuck_hold,
                           _floats(args.onset, 'onset'), _floats(args.amplitude, 'amplitude'),
                           args.duration, base.plant.input_limit)
    except (GridError, ConfigError) as exc:
        sys.stderr.write(f'fault_sweep: error: {exc}\n')
        return 2
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        sys.stderr.write(f'fault_sweep: error: --out {out}: {exc.strerror or exc}\n')
        return 2
    t0 = time.monotonic()
    print(f'fault_sweep: {len(points)} runs of {args.duration:g} s, {args.jobs} process(es)',
          flush=True)

    def progress(done, total):
        el = time.monotonic() - t0
        sys.stderr.write(f'  {done}/{total} runs, {el:.0f} s, {done / max(el, 1e-9):.1f} runs/s\n')
        sys.stderr.flush()

    try:
        rows = run_sweep(base, points, args.duration, jobs=args.jobs, progress=progress)
    except ControllerFault as exc:
        sys.stderr.write(f'fault_sweep: error: {base.name}: {exc}; nothing written\n')
        return 1
    write_csv(rows, out / 'sweep.csv')
    images = figures(rows, out)
    opts = (f'controllers {",".join(controllers)}; actuators {args.actuators}; modes '
            f'{args.modes}; lambda {args.effectiveness}; stuck {args.stuck} N'
            f'{" + hold" if args.stuck_hold else ""}; onset {args.onset} s; '
            f'amplitude {args.amplitude} deg; {args.duration:g} s per run')
    text = render(compute(rows), images, opts)
    (out / 'summary.md').write_text(text)
    el = time.monotonic() - t0
    print(text.split('## Images')[0].rstrip())
    print(f'fault_sweep: {len(points)} runs in {el:.1f} s ({len(points) / el:.1f} runs/s); '
          f'wrote {out}/sweep.csv, summary.md and {len(images)} images')
    return 0


if __name__ == '__main__':
    sys.exit(main())
