r"""``hover_fault``: inject or clear actuator faults on a running plant, without ros2cli.

Does what ``ros2 service call <ns>/plant_sim/inject_fault rcl_interfaces/srv/SetParameters
...`` does, through rclpy::

    hover_fault --ns /afsmc inject --actuator 2 --mode loss_of_effectiveness \\
        --effectiveness 0.5
    hover_fault --ns /afsmc inject --actuator 2 --mode lock_in_place --stuck-at 0.3 \\
        --after 2
    hover_fault --ns /afsmc clear
    hover_fault --ns /afsmc status

``status`` prints the plant's latched ``fault_status``: each actuator, the watchdog, the
plant's time and the loop's configuration.  Exit code 0 if the plant accepted (or
answered), 1 if it refused (its reason is printed), 2 on bad arguments or no answer.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from hover_afsmc.cli import OneLineParser
from hover_afsmc.ros.qos import STATUS_QOS


def build_parser():
    """Command-line parser of ``hover_fault``."""
    p = OneLineParser(prog='hover_fault', description=__doc__.split('\n')[0])
    p.add_argument('--ns', default='/afsmc', help='namespace of the loop (default /afsmc)')
    p.add_argument('--timeout', type=float, default=10.0, help='s to wait for the service')
    sub = p.add_subparsers(dest='command', required=True)
    inj = sub.add_parser('inject', help='call plant_sim/inject_fault')
    inj.add_argument('--actuator', type=int, required=True, help='1-4 (u1..u4)')
    inj.add_argument('--mode', required=True,
                     help='loss_of_effectiveness, lock_in_place or none')
    inj.add_argument('--effectiveness', type=float, help='lambda, 0 < lambda < 1')
    inj.add_argument('--stuck-at', type=float, help='N; default: hold the applied force')
    when = inj.add_mutually_exclusive_group()
    when.add_argument('--at', type=float, help='onset, plant time (s); default: now')
    when.add_argument('--after', type=float, help='onset, s from now')
    sub.add_parser('clear', help='call plant_sim/clear_faults')
    sub.add_parser('status', help="print the plant's fault_status (latched)")
    return p


def status_lines(msg) -> list:
    """Return the lines ``status`` prints of a fault_status message: one per status."""
    levels = {0: 'ok', 1: 'warn', 2: 'error', 3: 'stale'}
    out = []
    for st in msg.status:
        level = levels.get(int.from_bytes(bytes(st.level), 'little')
                           if isinstance(st.level, (bytes, bytearray)) else int(st.level), '?')
        out.append(f'{st.name}: [{level}] {st.message}')
    return out


def _print_status(node, ns, timeout):
    """Print the newest fault_status (latched: it comes at once); return the exit code."""
    got = []
    node.create_subscription(DiagnosticArray, f'{ns}/fault_status', got.append, STATUS_QOS)
    end = time.monotonic() + timeout
    while not got and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not got:
        sys.stderr.write(f'hover_fault: no {ns}/fault_status within {timeout:g} s (is the '
                         'plant running?)\n')
        return 2
    print('\n'.join(status_lines(got[-1])))
    return 0


def main(argv=None):
    """Call the service and print the plant's answer."""
    args = build_parser().parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('hover_fault_client')
    try:
        ns = '/' + args.ns.strip('/')
        if args.command == 'status':
            return _print_status(node, ns, args.timeout)
        if args.command == 'clear':
            srv, name, req = Trigger, f'{ns}/plant_sim/clear_faults', Trigger.Request()
        else:
            fields = {'actuator': args.actuator, 'mode': args.mode,
                      'effectiveness': args.effectiveness, 'stuck_at': args.stuck_at,
                      'at': args.at, 'after': args.after}
            req = SetParameters.Request(parameters=[
                Parameter(k, value=v).to_parameter_msg() for k, v in fields.items()
                if v is not None])
            srv, name = SetParameters, f'{ns}/plant_sim/inject_fault'
        client = node.create_client(srv, name)
        if not client.wait_for_service(timeout_sec=args.timeout):
            sys.stderr.write(f'hover_fault: no service {name} within {args.timeout:g} s\n')
            return 2
        future = client.call_async(req)
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
        if not future.done():
            sys.stderr.write(f'hover_fault: {name} did not answer\n')
            return 2
        resp = future.result()
        if args.command == 'clear':
            print(resp.message)
            return 0 if resp.success else 1
        ok = all(r.successful for r in resp.results)
        reasons = sorted({r.reason for r in resp.results})
        print('\n'.join(reasons))
        return 0 if ok else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
