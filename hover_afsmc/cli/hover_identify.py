"""``hover_identify``: the bench's unpublished stages fitted to a lab's own step test.

Reads a step test (a MAT-file as Simulink's To File block writes it, a CSV, or a bag),
fits the motor lag, the thrust map's deadband and curvature about the bias and the yaw
bearing's friction (:mod:`hover_afsmc.analysis.identify`), prints each with its 95 %
confidence interval and writes a ROS parameter file that ``run_experiment --params-file``
and ``simulate --params-file`` accept.  A bad recording is refused in one line and no
file is written.
"""

import os
import sys
import tempfile

from hover_afsmc.analysis.identify import FITTED, identify, IdentifyError, read_step_test
from hover_afsmc.cli import OneLineParser
from hover_afsmc.core.params import ParameterError, PLANT_PRESETS
from hover_afsmc.core.rig import RigParams


def build_parser():
    """Command-line parser of ``hover_identify``."""
    p = OneLineParser(prog='hover_identify', description='Fit the Hover stages Quanser does '
                      'not publish to a step test, and write them as a parameter file.')
    p.add_argument('recording', help='the step test: .mat (To File), .csv (time, V1..V4, '
                                     'roll, pitch, yaw) or a bag directory')
    p.add_argument('--out', required=True, help='parameter file to write (YAML)')
    p.add_argument('--plant', default='quanser', choices=sorted(PLANT_PRESETS),
                   help="the attitude model's constants (default: quanser, the bench's)")
    p.add_argument('--bias', type=float, default=2.0, help='the bias voltage of the test '
                                                           '(V, default 2)')
    return p


def main(argv=None):
    """Entry point; exit 0 on success, 2 on a bad recording or argument."""
    args = build_parser().parse_args(argv)
    try:
        rig = RigParams(rig='hardware', bias_voltage=args.bias)
        test = read_step_test(args.recording)
        fit = identify(test, PLANT_PRESETS[args.plant], rig)
    except (IdentifyError, ParameterError) as exc:
        sys.stderr.write(f'hover_identify: error: {exc}\n')
        return 2
    for name in FITTED:
        lo, hi = fit.intervals[name]
        print(f'{name:18s} {fit.values[name]:.5g}   95 % [{lo:.4g}, {hi:.4g}]')
    print(f'{"curvature":18s} {fit.curvature:.4g} N/V^2 at {args.bias:g} V;  propeller '
          f'inertia from the lag {fit.prop_inertia:.3g} kg m^2')
    text = fit.parameter_file(os.path.basename(str(args.recording)))
    out_dir = os.path.dirname(os.path.abspath(args.out))
    try:
        # Written whole or not at all.
        with tempfile.NamedTemporaryFile('w', dir=out_dir, delete=False, suffix='.tmp') as fh:
            fh.write(text)
        os.replace(fh.name, args.out)
    except OSError as exc:
        sys.stderr.write(f'hover_identify: error: cannot write {args.out}: {exc.strerror}\n')
        return 2
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
