"""The graph by hand: nodes started one by one, recorders joining and leaving, a restart.

Each node is its own process, started as ``ros2 run`` starts it, on a parameter file that
``hover_params`` resolved, in the order a user types them: the plant, the controller and
the reference generator, then a recorder joins the running loop, leaves, and a second one
joins and leaves; then the controller is killed and started again.  The loop is watched
through the plant's latched ``fault_status`` (its step), which no flow control waits for.
"""

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from hover_afsmc.analysis.bags import messages
from hover_afsmc.core.runconfig import parse_override, resolve
from hover_afsmc.graph.plan import NodeSpec
from hover_afsmc.graph.processes import Graph, ros_env
from hover_afsmc.recording.bag import bag_info
from hover_afsmc.ros.diagnostics import loop_config
from hover_afsmc.testing.probe import fresh_domain, plant_step, Probe

pytestmark = pytest.mark.graph

NS = '/afsmc'


def _step(probe):
    """The plant's newest step, from its fault_status (latched, sent once a second)."""
    msgs = probe.take(f'{NS}/fault_status')
    for _, m in reversed(msgs):
        for s in m.status:
            for kv in s.values:
                if kv.key == 'step':
                    return int(kv.value)
    return -1


def _moves(probe, steps=1, timeout=30.0):
    """Wait until the plant's step has moved on by ``steps``; return the new step."""
    end = time.monotonic() + timeout
    start = _step(probe)
    while time.monotonic() < end:
        time.sleep(0.1)
        now = _step(probe)
        if start < 0:
            start = now
        elif now >= start + steps:
            return now
    raise AssertionError(f'the loop did not move on by {steps} steps from step {start}')


@pytest.mark.parametrize('mode', ['lockstep',
                                  pytest.param('realtime', marks=pytest.mark.realtime)])
def test_nodes_by_hand_recorders_join_and_leave_and_a_controller_restarts(tmp_path, mode):
    params = resolve('normal', overrides=[parse_override(f'timing_mode:={mode}'),
                                          parse_override('duration:=-1.0'),
                                          parse_override('status_period:=0.2')]
                     ).write(tmp_path / 'normal.yaml')
    files = [str(params)]

    def spec(exe, **p):
        return NodeSpec(exe, exe, NS, p, files)

    domain = fresh_domain()
    probe = Probe(domain, {f'{NS}/fault_status': DiagnosticArray}, reliable=True)
    graph = Graph([], tmp_path / 'logs', ros_env(domain_id=domain))
    try:
        for exe in ('plant_sim', 'afsmc_controller', 'reference_generator'):
            graph.start(spec(exe))
        _moves(probe, timeout=90)
        bags = []
        for i in range(2):
            out = tmp_path / f'bag{i}'
            rec = spec('mcap_recorder', output=str(out),
                       topics=['state', 'reference', 'rotor_command', 'applied_thrust',
                               'fault_status'] + (['clock'] if mode == 'lockstep' else []),
                       sim_time_topic='clock' if mode == 'lockstep' else '')
            rec.name = f'rec{i}'
            graph.specs.append(rec)
            graph.start(rec)
            # It takes state last, once its other topics' publishers are matched (its log
            # says so; the probe's own graph may lag the loop's readers).
            end = time.monotonic() + 60
            while f'recording {NS}/state ' not in graph.log_text(rec.key):
                assert time.monotonic() < end, graph.log_text(rec.key)
                time.sleep(0.1)
            _moves(probe, 1500)                            # the loop runs on with it
            assert graph.stop_one(rec.key) == 0, graph.log_text(rec.key)
            _moves(probe, 200)                             # and after it left
            bags.append(out)
        # The controller is killed and started again: the loop closes once more.
        ctrl = spec('afsmc_controller')
        graph.signal(f'{NS.strip("/")}/afsmc_controller', 9)
        graph.procs.pop(f'{NS.strip("/")}/afsmc_controller').wait()
        graph.start(ctrl)
        _moves(probe, 200, timeout=60)
        running = {k: c for k, c in graph.poll().items() if '/rec' not in k}
        assert all(c is None for c in running.values()), running
        config = loop_config(probe.take(f'{NS}/fault_status')[-1][1])
        assert config['timing_mode'] == mode
        origin = probe.time_origin(f'{NS}/fault_status')
    finally:
        graph.stop()
        probe.close()
    for i, bag in enumerate(bags):
        steps = [plant_step(m.header.stamp, origin)
                 for _, _, m in messages(bag, [f'{NS}/state'])]
        assert len(steps) > 500, (bag, len(steps))
        assert steps[0] > 0                               # it joined a running loop
        custom = bag_info(bag)['custom_data']
        assert int(custom['first_step']) == steps[0], custom
        assert custom['joined_running_loop'] == 'true'
        log = graph.log_text(f'{NS.strip("/")}/rec{i}')
        assert f'from step {steps[0]}' in log and 'joined a running loop' in log, log


def test_a_users_sim_time_node_in_the_namespace_follows_plant_time(tmp_path):
    """docs/nodes.md's remap: ``-r __ns:=/afsmc -r /clock:=clock -p use_sim_time:=true``."""
    import threading
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    params = resolve('normal', overrides=[parse_override('duration:=-1.0')]
                     ).write(tmp_path / 'normal.yaml')
    domain = fresh_domain()
    graph = Graph([], tmp_path / 'logs', ros_env(domain_id=domain))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = Node('mine', context=ctx, cli_args=['--ros-args', '-r', '__ns:=/afsmc',
                                               '-r', '/clock:=clock'],
                parameter_overrides=[Parameter('use_sim_time', value=True)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05)
                                               for _ in iter(stop.is_set, True)], daemon=True)
    spinner.start()
    try:
        for exe in ('plant_sim', 'afsmc_controller', 'reference_generator'):
            graph.start(NodeSpec(exe, exe, NS, {}, [str(params)]))
        end = time.monotonic() + 90
        while time.monotonic() < end and node.get_clock().now().nanoseconds < 2 * 10 ** 9:
            time.sleep(0.2)
        seen = node.get_clock().now().nanoseconds
        assert seen >= 2 * 10 ** 9, f'my node saw plant time {seen * 1e-9:.3f} s'
        assert seen < (time.time() - 3600) * 1e9                 # plant time, not wall time
    finally:
        stop.set()
        spinner.join(timeout=2)
        graph.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
