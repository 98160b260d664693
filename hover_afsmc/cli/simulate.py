"""``simulate``: one offline run of a scenario, or of a campaign's sample, written as CSV."""

import sys
import time

from hover_afsmc.campaign.reader import read_campaign
from hover_afsmc.campaign.sampling import sample
from hover_afsmc.cli import controller_arg, OneLineParser
from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.controllers import ControllerFault
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.scenario import list_scenarios
from hover_afsmc.core.simulator import ExitReason, simulate


def build_parser():
    """Command-line parser of ``simulate``."""
    p = OneLineParser(prog='simulate', description='Run a scenario on the offline '
                                                   'simulator and write the trajectory as CSV.')
    p.add_argument('--scenario', help='scenario name (see --list-scenarios) or YAML file')
    p.add_argument('--controller', type=controller_arg,
                   help='controller: a name of the registry (afsmc, lqr, lqi or one a '
                        'package of yours registers)')
    p.add_argument('--out', help='CSV file to write')
    p.add_argument('--params-file', help='ROS parameter file with the defaults '
                                         '(default: config/hover.yaml)')
    p.add_argument('--list-scenarios', action='store_true', help='list scenarios and exit')
    p.add_argument('--campaign', help='a campaign file: run its sample --sample instead of '
                                      'a scenario')
    p.add_argument('--sample', type=int, help='the index of the campaign sample to replay')
    p.add_argument('--healthy', action='store_true', help="with --campaign: the sample's "
                                                          'healthy twin (without its fault)')
    return p


def main(argv=None):
    """Entry point; exit 0 on success, 2 on bad arguments, 3 if the run diverged.

    1 if the controller misbehaved (raised, returned non-finite forces or a wrong shape).
    """
    args = build_parser().parse_args(argv)
    try:
        if args.list_scenarios:
            for name in list_scenarios():
                sc = load_scenario(name, args.params_file)
                print(f'{name:10s} {sc.description}')
            return 0
        source = ('campaign', 'sample') if args.campaign or args.sample is not None \
            else ('scenario',)
        missing = [f'--{k}' for k in source + ('controller', 'out') if getattr(args, k) is None]
        if missing:
            sys.stderr.write(f'simulate: error: missing {", ".join(missing)}\n')
            return 2
        if args.campaign and (args.scenario or args.params_file):
            sys.stderr.write('simulate: error: --campaign replays a sample of its own base '
                             'scenario: give no --scenario or --params-file\n')
            return 2
        if args.campaign:
            scenario = _campaign_sample(args.campaign, args.sample)
            scenario = scenario.healthy() if args.healthy else scenario
        else:
            scenario = load_scenario(args.scenario, args.params_file)
        try:
            open(args.out, 'a').close()
        except OSError as exc:
            sys.stderr.write(f'simulate: error: cannot write {args.out}: {exc.strerror}\n')
            return 2
        t0 = time.perf_counter()
        traj = simulate(scenario, args.controller)
        wall = time.perf_counter() - t0
        traj.to_csv(args.out)
    except ConfigError as exc:
        sys.stderr.write(f'simulate: error: {exc}\n')
        return 2
    except ControllerFault as exc:
        sys.stderr.write(f'simulate: error: {scenario.name}: {exc}; nothing written\n')
        return 1
    print(f'{scenario.name} / {args.controller}: {len(traj.t)} steps, '
          f'{traj.exit_reason.value}, {scenario.sim.duration / wall:.1f}x real time '
          f'-> {args.out}')
    return 3 if traj.exit_reason is ExitReason.DIVERGED else 0


def _campaign_sample(path, index):
    """Return the scenario of sample ``index`` of a campaign file (ConfigError if none)."""
    camp = read_campaign(path)
    if not 0 <= index < camp.size:
        raise ConfigError(f'{camp.path}: --sample {index}: the campaign has samples 0 .. '
                          f'{camp.size - 1}')
    return sample(camp, index).scenario


if __name__ == '__main__':
    sys.exit(main())
