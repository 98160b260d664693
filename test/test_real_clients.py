"""The real clients, as a user types them: ros2 run, launch, service, param, topic; Foxglove.

The package is built with colcon into a temporary workspace and every command runs in a
bash that sourced its ``install/setup.bash``.  The ``ros2 run``, ``ros2 launch`` and
``ros2 service call`` lines are read out of the README, so the README cannot drift from
what works.  Foxglove's own decoders (``@mcap/core``, ``@foxglove/rosmsg``,
``@foxglove/rosmsg2-serialization`` on Node.js) open every kind of bag the package writes.
"""

import concurrent.futures
import json
import os
import pathlib
import re
import shlex
import subprocess
import time

import pytest
import yaml

from hover_afsmc.recording.bag import bag_topics, check_mcap, recover
from hover_afsmc.ros.parameters import descriptor
from hover_afsmc.testing.clients import assert_foxglove_reads_all as _assert_foxglove_reads_all
from hover_afsmc.testing.clients import FOXGLOVE, free_port, readme_commands
from hover_afsmc.testing.clients import require_live_client, require_ros2
from hover_afsmc.testing.probe import fresh_domain
from hover_afsmc.testing.workspace import build_workspace, ctrl_c, group_alive, kill_group
from hover_afsmc.testing.workspace import Shell, wait_for_text

pytestmark = pytest.mark.clients

TYPE_NAMES = {bool: 'boolean', int: 'integer', float: 'double', str: 'string'}
CLEAN = re.compile(r'Traceback|\[FATAL\]|Exception in')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    require_ros2()
    yield build_workspace(tmp_path_factory.mktemp('ws'))
    for shell in Shell.made:
        shell.stop_daemon()


def _shell(workspace, tmp_path):
    return Shell(workspace, tmp_path / 'cwd', fresh_domain())


def _bags(root):
    return sorted(p.parent for p in root.glob('**/metadata.yaml'))


def test_launch_show_args(workspace, tmp_path):
    r = _shell(workspace, tmp_path).run('ros2 launch hover_afsmc hover.launch.py --show-args')
    assert r.returncode == 0, r.stderr
    for name in ('controller', 'scenario', 'mode', 'record', 'bag_dir', 'duration',
                 'composed', 'realtime_priority'):
        assert f"'{name}':" in r.stdout, (name, r.stdout)


@pytest.fixture(scope='module')
def launched(workspace, tmp_path_factory):
    """Every ``ros2 launch`` line of the README, run to its end: (shell, results).

    A line that sets no duration runs its scenario's (30 s of plant time for the paper's);
    5 s of it show the same start, recording and end.
    """
    shell = Shell(workspace, tmp_path_factory.mktemp('launch'), fresh_domain())
    commands = readme_commands(['ros2 launch'])
    assert commands, 'the README has no ros2 launch line'
    commands = [c if 'duration:=' in c else c + ' duration:=5' for c in commands]
    return shell, [(c, shell.run(c, timeout=600)) for c in commands]


def test_readme_launch_lines_record_and_end_by_themselves(launched):
    shell, results = launched
    for command, r in results:
        assert r.returncode == 0, (command, r.stdout[-3000:], r.stderr[-3000:])
        assert not CLEAN.search(r.stdout + r.stderr), (command, r.stdout + r.stderr)
        assert 'every plant has finished its run' in r.stdout + r.stderr
    bags = _bags(shell.cwd)
    controllers = {b.name.rsplit('_', 1)[-1] for b in bags}
    assert {'afsmc', 'lqr'} <= controllers, bags
    for bag in bags:
        check_mcap(bag)
        counts = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(bag).items()}
        assert counts['state'] == counts['rotor_command'] == counts['applied_thrust'] > 0


def test_foxglove_decodes_lockstep_bags(launched):
    _assert_foxglove_reads_all(_bags(launched[0].cwd))


# Before the tests of the endless loop (the loop fixture): their load never meets it.
def test_launch_live_serves_the_loop_to_foxglove_and_ends_by_itself(workspace, tmp_path):
    require_live_client()
    shell, port = _shell(workspace, tmp_path), free_port()
    log = tmp_path / 'launch.log'
    proc = shell.start('ros2 launch hover_afsmc hover.launch.py mode:=lockstep duration:=12 '
                       f'live:=true live_port:={port} bag_dir:=bags', log)
    # Foxglove's client watches until the launch has ended, then says what it got.
    watcher = subprocess.Popen(['node', str(FOXGLOVE / 'live.mjs'), 'watch', str(port), '600'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        code = proc.wait(600)
        watcher.terminate()
        out, err = watcher.communicate(timeout=60)
    finally:
        kill_group(proc)
        if watcher.poll() is None:
            watcher.kill()
    text = log.read_text(errors='replace')
    assert code == 0, text[-3000:]
    assert not CLEAN.search(text), text
    assert 'every plant has finished its run' in text
    watched = json.loads(out.strip().splitlines()[-1]) if out.strip() else {'error': err}
    assert watched.get('decode_errors') == 0 and watched['topics'].get('/afsmc/state', 0) > 0, \
        (watched, text[-3000:])


def test_ros2_run_live_view_serves_and_stops_cleanly(workspace, tmp_path):
    shell, port = _shell(workspace, tmp_path), free_port()
    log = tmp_path / 'live.log'
    proc = shell.start(f'ros2 run hover_afsmc live_view --ros-args -p port:={port} '
                       "-p namespaces:='[/afsmc]'", log)
    from hover_afsmc.interfaces import RECORDED_TOPICS
    channels = len(RECORDED_TOPICS)             # every loop topic of the bags, one loop
    assert wait_for_text(log, rf'serving ws://127\.0\.0\.1:{port}: {channels} channels and '
                         '2 services', 60), log.read_text(errors='replace')
    time.sleep(1.0)                  # as a user would: signals are the node's once it spins
    code = ctrl_c(proc)
    text = log.read_text(errors='replace')
    assert code == 0 and not CLEAN.search(text), text


def _started(shell, command, log, needle='controller found; stepping', count=1,
             timeout=90):
    proc = shell.start(command, log)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if log.exists() and log.read_text(errors='replace').count(needle) >= count:
            return proc
        if proc.poll() is not None:
            break
        time.sleep(0.2)
    kill_group(proc)
    pytest.fail(f'{command} did not get going: {log.read_text(errors="replace")[-3000:]}')


@pytest.mark.realtime
def test_ctrl_c_stops_a_realtime_launch_cleanly(workspace, tmp_path):
    shell = _shell(workspace, tmp_path)
    log = tmp_path / 'launch.log'
    proc = _started(shell, 'ros2 launch hover_afsmc hover.launch.py mode:=realtime '
                           'duration:=-1 bag_dir:=bags', log)
    time.sleep(3.0)
    code = ctrl_c(proc, timeout=60)
    text = log.read_text(errors='replace')
    assert code == 0, text[-3000:]
    assert not CLEAN.search(text), text
    assert not group_alive(proc.pid), 'processes left behind'
    assert re.search(r'process has finished cleanly .*mcap_recorder|mcap_recorder.*'
                     r'finished cleanly', text) or 'bag complete' in text, text
    bags = _bags(shell.cwd / 'bags')
    assert len(bags) == 1
    check_mcap(bags[0])
    _assert_foxglove_reads_all(bags)


@pytest.fixture(scope='class')
def loop(workspace, tmp_path_factory):
    """A realtime loop without end, at its shipped SCHED_FIFO priorities.

    At normal scheduling the CLI's processes starve the plant on two cores: it then
    runs on for up to a second with the command it holds, as a stalled rig would,
    and can diverge.  Where the priority is not allowed, the nodes say so and run
    at normal scheduling.
    """
    tmp = tmp_path_factory.mktemp('loop')
    shell = Shell(workspace, tmp, fresh_domain())
    log = tmp / 'launch.log'
    # A parameter file of the user's: what ros2 param get must then show.
    (tmp / 'mine.yaml').write_text('/**/plant_sim:\n  ros__parameters:\n    start_delay: 0.6\n'
                                   '/**:\n  ros__parameters:\n    K_faz: 0.0092\n')
    proc = _started(shell, 'ros2 launch hover_afsmc hover.launch.py mode:=realtime '
                           'duration:=-1 bag_dir:=bags '
                           'params_file:=mine.yaml', log)
    shell.wait_for_nodes(f'/afsmc/{n}' for n in _expected_parameters())
    yield shell, log
    code = ctrl_c(proc, timeout=60)
    assert code == 0, log.read_text(errors='replace')[-3000:]


@pytest.mark.realtime
class TestARunningRealtimeLoop:
    """The real CLI against one realtime loop, which ends when these tests do."""

    def test_param_get_shows_what_the_users_parameter_file_set(self, loop):
        shell, _ = loop
        wanted = (('plant_sim', 'start_delay', '0.6'),
                  ('plant_sim', 'K_faz', '0.0092'),          # a /** section
                  ('afsmc_controller', 'K_faz', '0.0092'),   # its model
                  ('plant_sim', 'dt', '0.001'))
        for node, name, value in wanted:
            # One at a time: side by side, a get of the plant's was once left unanswered.
            r = shell.run_on_node(f'ros2 param get /afsmc/{node} {name}')
            assert r.returncode == 0 and r.stdout.strip().endswith(value), (node, name, r.stdout)

    def test_readme_service_calls_succeed_on_a_running_loop(self, loop):
        shell, log = loop
        commands = readme_commands(['ros2 service call'])
        assert len(commands) >= 3
        for command in commands:
            r = shell.run(command, timeout=120)
            assert r.returncode == 0, (command, r.stdout, r.stderr)
            assert 'successful=False' not in r.stdout and 'success=False' not in r.stdout, \
                (command, r.stdout)
            assert 'successful=True' in r.stdout or 'success=True' in r.stdout, r.stdout

    def test_a_refused_service_call_says_so_in_every_result(self, loop):
        shell, _ = loop
        request = ('{parameters: [{name: actuator, value: {type: 2, integer_value: 9}}, '
                   '{name: mode, value: {type: 4, string_value: none}}]}')
        r = shell.run('ros2 service call /afsmc/plant_sim/inject_fault '
                      f'rcl_interfaces/srv/SetParameters {shlex.quote(request)}')
        assert r.returncode == 0, r.stderr
        reasons = re.findall(r"reason='([^']*)'", r.stdout)
        assert len(reasons) == 2 and all(x.startswith('refused, nothing changed') for x in reasons)
        assert 'actuator: must be 1-4' in reasons[0], reasons

    def test_param_describe_of_every_parameter_of_every_node(self, loop):
        shell, _ = loop
        tables = _expected_parameters()
        got = _side_by_side(shell.run_on_node, [
            f'ros2 param describe /afsmc/{node} ' + ' '.join(p.name for p in table)
            for node, table in tables.items()])
        for (node, table), r in zip(tables.items(), got):
            names = [p.name for p in table]
            assert r.returncode == 0, (node, r.stderr)
            got = _describe(r.stdout)
            assert list(got) == names, (node, list(got))
            for p in table:
                d = got[p.name]
                desc = descriptor(p)
                assert d['Type'] == _type_name(p.default), (node, p.name, d)
                assert d['Description'] == desc.description and desc.description, (node, p.name)
                assert d['read_only'] == p.read_only, (node, p.name)
                if p.range is not None:
                    assert float(d['Min value']) == p.range.low, (node, p.name, d)
                    assert float(d['Max value']) == p.range.high, (node, p.name, d)
                elif isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
                    pytest.fail(f'{node} {p.name}: a number without a range')

    def test_topic_echo_once_of_every_topic(self, loop):
        from hover_afsmc.interfaces import HARDWARE_RIG_TOPICS, LOOP_TOPIC_TYPES
        shell, _ = loop
        # The loop runs the ideal rig: true_state is the hardware rig's alone.
        topics = [t for t in LOOP_TOPIC_TYPES if t != 'clock' and t not in HARDWARE_RIG_TOPICS
                  ] + ['record_progress']
        # The ros2 daemon learns the graph by discovery: wait until it lists every topic, as a
        # user would look before echoing one.
        end = time.monotonic() + 30
        while time.monotonic() < end:
            listed = shell.run('ros2 topic list').stdout.split()
            if all(f'/afsmc/{t}' in listed for t in topics):
                break
            time.sleep(1.0)
        else:
            missing = [t for t in topics if f'/afsmc/{t}' not in listed]
            pytest.fail(f'ros2 topic list lacks {missing}')
        got = _side_by_side(lambda c: shell.run(c, timeout=60),
                            [f'ros2 topic echo --once /afsmc/{topic}' for topic in topics])
        for topic, r in zip(topics, got):
            assert r.returncode == 0, (topic, r.stderr)
            assert r.stdout.strip() and 'Traceback' not in r.stderr, (topic, r.stdout, r.stderr)


def _side_by_side(run, commands):
    """Run the commands side by side, as a user's terminals do; their results in order."""
    with concurrent.futures.ThreadPoolExecutor(len(commands)) as pool:
        return list(pool.map(run, commands))


def _expected_parameters():
    """Node name -> its parameter table, from the nodes' own declarations."""
    from hover_afsmc.core.node_params import NODE_TABLES
    return {n: NODE_TABLES[n] for n in ('plant_sim', 'afsmc_controller',
                                        'reference_generator', 'mcap_recorder')}


def _type_name(default):
    if isinstance(default, list):
        return TYPE_NAMES[type(default[0])] + ' array'
    return TYPE_NAMES[type(default)]


def _describe(text):
    """Parse ``ros2 param describe`` output into {name: {field: value}}."""
    out, current = {}, None
    for line in text.splitlines():
        m = re.match(r'Parameter name: (\S+)', line)
        if m:
            current = out[m.group(1)] = {'read_only': False}
            continue
        m = re.match(r'\s+(Type|Description|Min value|Max value|Additional constraints): '
                     r'(.*)', line)
        if m and current is not None:
            current[m.group(1)] = m.group(2)
        elif current is not None and line.strip() == 'Read only: true':
            current['read_only'] = True
    return out


def _new_value(p, current):
    """A valid value different from ``current`` for parameter ``p``."""
    if isinstance(p.default, bool):
        return not current
    if p.choices:
        return next(c for c in p.choices if c != current)
    if isinstance(p.default, list) and isinstance(p.default[0], str):
        return current + ['x']
    if isinstance(p.default, list):
        low, high = p.range.low, p.range.high
        return [min(high, max(low + (high - low) * 1e-3, v * 1.1 if v else 0.5))
                for v in current]
    if isinstance(p.default, (int, float)):
        low, high = p.range.low, p.range.high
        v = current * 1.5 if current else (low + high) / 2
        v = min(high, max(v, low + (high - low) * 1e-3))
        return int(round(v)) if isinstance(p.default, int) else v
    return current + '_x'


def _literal(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list):
        return '[' + ','.join(_literal(v) for v in value) + ']'
    return repr(value) if isinstance(value, float) else str(value)


def _dump(shell, node):
    """Every parameter of a node as ``ros2 param dump`` prints it (YAML)."""
    r = shell.run_on_node(f'ros2 param dump /afsmc/{node}')
    assert r.returncode == 0, (node, r.stderr)
    return yaml.safe_load(r.stdout)[f'/afsmc/{node}']['ros__parameters']


@pytest.fixture(scope='module')
def idle_nodes(workspace, tmp_path_factory):
    """All four nodes of a loop in one process, the plant waiting (it never steps).

    Arbitrary new values (a literal sliding surface, other gains) can destabilize a
    running loop, and a diverged plant ends it; idle nodes take every value.
    """
    tmp = tmp_path_factory.mktemp('idle')
    shell = Shell(workspace, tmp, fresh_domain())
    log = tmp / 'nodes.log'
    proc = _started(shell, 'ros2 run hover_afsmc hover_loop --controller afsmc --record '
                           '--ros-args -r __ns:=/afsmc -p output:=bags/idle '
                           '-p wait_for_subscribers:=99', log, needle='waiting for a controller')
    shell.wait_for_nodes(f'/afsmc/{n}' for n in _expected_parameters())
    yield shell, log
    code = ctrl_c(proc, timeout=60)
    assert code == 0, log.read_text(errors='replace')[-3000:]


def _set_and_load(shell, log, node, expect, tmp_path):
    """Set the first of ``expect`` with ``ros2 param set``, the rest with ``param load``."""
    first, *rest = expect
    r = shell.run_on_node(f'ros2 param set /afsmc/{node} {first} '
                          f'{shlex.quote(_literal(expect[first]))}')
    assert r.returncode == 0 and 'Set parameter successful' in r.stdout, \
        (node, first, expect[first], r.stdout, r.stderr)
    if rest:
        path = tmp_path / f'{node}.yaml'
        path.write_text(yaml.safe_dump(
            {f'/afsmc/{node}': {'ros__parameters': {n: expect[n] for n in rest}}}))
        r = shell.run_on_node(f'ros2 param load /afsmc/{node} {shlex.quote(str(path))}')
        assert r.returncode == 0, (node, r.stdout, r.stderr)
        for name in rest:
            assert f'Set parameter {name} successful' in r.stdout, (node, name, r.stdout,
                                                                    r.stderr)
    for name in expect:
        # The node says what it took into use (read back from what it runs with).
        assert wait_for_text(log, rf'\[afsmc\.{node}\].*\b{name} = ', 10), (node, name)
    after = _dump(shell, node)
    for name, value in expect.items():
        assert after[name] == pytest.approx(value), (node, name, after[name], value)


def test_param_set_of_every_writable_parameter_takes_effect(idle_nodes, tmp_path):
    """Every writable parameter takes a new value, and the node says it uses it.

    Per node, ``ros2 param set`` sets the first writable parameter and ``ros2 param load``
    the others from a file (one client each, not one per parameter); the nodes are set
    side by side, as four users would.  rclpy's own parameters (use_sim_time, ...) are
    rclpy's; a read-only one is refused (one per node here: describe shows the flag of
    each).
    """
    shell, log = idle_nodes

    def check(node, table):
        before = _dump(shell, node)
        expect = {p.name: _new_value(p, before[p.name]) for p in table if not p.read_only}
        if expect:
            _set_and_load(shell, log, node, expect, tmp_path)
        ro = next(p for p in table if p.read_only)
        r = shell.run_on_node(f'ros2 param set /afsmc/{node} {ro.name} '
                              f'{shlex.quote(_literal(before[ro.name]))}')
        assert 'read-only' in r.stdout + r.stderr, (node, ro.name, r.stdout)

    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        for done in [pool.submit(check, n, t) for n, t in _expected_parameters().items()]:
            done.result()


@pytest.mark.realtime
def test_readme_run_lines_start_and_stop_cleanly(workspace, tmp_path):
    """Each block of ``ros2 run`` lines, started together as in its terminals, closes a loop.

    The tool lines (hover_params) run first and write the file the block's nodes read;
    the nodes of a block (the lines naming one parameter file) start side by side, the
    plant steps, and Ctrl-C stops each, the plant first.
    """
    shell = _shell(workspace, tmp_path)
    commands = readme_commands(['ros2 run hover_afsmc'])
    here = f'cd {shlex.quote(str(shell.workspace))} && '
    tools = [c for c in commands if c.startswith('ros2 run hover_afsmc hover_params')]
    nodes = [c for c in commands if c not in tools]
    assert tools and nodes
    for command in tools:
        r = shell.run(here + command)
        assert r.returncode == 0 and 'wrote' in r.stderr, (command, r.stdout, r.stderr)
    blocks = {}
    for command in nodes:
        words = shlex.split(command)
        blocks.setdefault(words[words.index('--params-file') + 1], []).append(command)
    assert len(blocks) == len(tools), blocks
    for b, block in enumerate(blocks.values()):
        block.sort(key=lambda c: 'plant_sim' not in c)           # the plant first
        logs = [tmp_path / f'block{b}_{i}.log' for i in range(len(block))]
        # From the workspace root, as the README says (relative paths there).
        procs = [shell.start(here + c, log) for c, log in zip(block, logs)]
        assert wait_for_text(logs[0], 'controller found; stepping', 90), \
            '\n'.join(log.read_text(errors='replace') for log in logs)
        for command, proc, log in zip(block, procs, logs):
            code = ctrl_c(proc)
            text = log.read_text(errors='replace')
            assert code == 0, (command, text)
            assert not CLEAN.search(text), (command, text)


@pytest.mark.realtime
def test_foxglove_decodes_a_bag_recovered_after_sigkill(workspace, tmp_path):
    shell = _shell(workspace, tmp_path)
    log = tmp_path / 'rec.log'
    proc = _started(shell, 'ros2 launch hover_afsmc hover.launch.py mode:=realtime '
                           'duration:=-1 bag_dir:=bags', log)
    time.sleep(2.0)
    pids = [int(p) for p in os.listdir('/proc') if p.isdigit()]
    for pid in pids:
        try:
            cmd = open(f'/proc/{pid}/cmdline', 'rb').read()
        except OSError:
            continue
        # Only this launch's recorder (its parameter file is under this test's folder).
        if b'mcap_recorder' in cmd and str(shell.cwd).encode() in cmd:
            os.kill(pid, 9)
    time.sleep(0.5)
    ctrl_c(proc, timeout=60)
    bags = sorted((shell.cwd / 'bags').glob('*_afsmc'))
    assert len(bags) == 1
    out, n = recover(bags[0])
    assert n > 0
    _assert_foxglove_reads_all([out])


def test_launch_runs_yours_beside_the_afsmc_and_records_both(workspace, tmp_path):
    """``ros2 launch hover_afsmc hover.launch.py controller:=afsmc,mine``."""
    pytest.importorskip('hover_mine', reason='examples/hover_mine is not installed')
    shell = _shell(workspace, tmp_path)
    r = shell.run('ros2 launch hover_afsmc hover.launch.py controller:=afsmc,mine '
                  'duration:=1.0 bag_dir:=bags', timeout=300)
    assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-3000:])
    assert not CLEAN.search(r.stdout + r.stderr), r.stdout + r.stderr
    bags = _bags(shell.cwd / 'bags')
    assert [b.name for b in bags] == ['normal_afsmc', 'normal_mine'], bags
    for bag in bags:
        counts = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(bag).items()}
        assert counts['state'] == counts['rotor_command'] == 1000, (bag, counts)
    r = shell.run('ros2 launch hover_afsmc hover.launch.py controller:=pid')
    assert r.returncode != 0 and "unknown controller 'pid'" in r.stdout + r.stderr


def test_launch_stops_the_loop_of_a_controller_that_misbehaves(workspace, tmp_path):
    """A registered controller raises in lockstep: its loop stops, the bag is finished."""
    shell = _shell(workspace, tmp_path)
    (shell.cwd / 'bad.yaml').write_text('/**/bad_controller:\n  ros__parameters:\n'
                                        '    what: raise\n    at_step: 300\n')
    misbehaving = pathlib.Path(__file__).with_name('misbehaving')
    r = shell.run(f'export PYTHONPATH={shlex.quote(str(misbehaving))}:$PYTHONPATH && '
                  'ros2 launch hover_afsmc hover.launch.py controller:=bad duration:=2.0 '
                  'bag_dir:=bags params_file:=bad.yaml', timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode != 0, text[-3000:]
    assert "step 300: controller 'bad' raised RuntimeError: the gain table is empty" in text
    assert 'the controller of loop /bad exited with code 1; stopping that loop' in text
    assert 'loop(s) /bad (its controller exited with code 1) did not complete' in text
    (bag,) = _bags(shell.cwd / 'bags')
    counts = {t.rsplit('/', 1)[-1]: n for t, (_, n) in bag_topics(bag).items()}
    assert counts['rotor_command'] == 300, counts


def test_the_generic_controller_runs_yours_with_described_parameters(workspace, tmp_path):
    """``ros2 run hover_afsmc controller -p controller:=mine``; ``ros2 param describe``."""
    pytest.importorskip('hover_mine', reason='examples/hover_mine is not installed')
    from hover_afsmc.core.node_params import NODE_TABLES
    shell = _shell(workspace, tmp_path)
    log = tmp_path / 'mine.log'
    proc = _started(shell, 'ros2 run hover_afsmc controller --ros-args -r __ns:=/mine '
                           '-p controller:=mine', log, needle='mine on plant set paper')
    try:
        shell.wait_for_nodes(['/mine/mine_controller'])
        table = {p.name: p for p in NODE_TABLES['mine_controller']}
        r = shell.run_on_node('ros2 param describe /mine/mine_controller kp controller')
        assert r.returncode == 0, r.stderr
        got = _describe(r.stdout)
        assert got['kp']['Description'] == descriptor(table['kp']).description
        assert 'N/rad' in got['kp']['Description']
        assert (float(got['kp']['Min value']), float(got['kp']['Max value'])) == (0.0, 1000.0)
        assert got['controller']['read_only']
        r = shell.run_on_node('ros2 param set /mine/mine_controller kd "[1.0, -2.0, 1.0]"')
        assert 'kd[1] must be >= 0' in r.stdout + r.stderr, r.stdout + r.stderr
    finally:
        code = ctrl_c(proc)
    assert code == 0, log.read_text(errors='replace')
    assert not CLEAN.search(log.read_text(errors='replace'))
