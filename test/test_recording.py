"""Recorded runs: bags other tools open, equal to the simulator, replayable, compared."""

import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate
from hover_afsmc.testing.clients import assert_foxglove_reads_all
from hover_afsmc.testing.probe import fresh_domain

pytestmark = pytest.mark.graph

DURATION = 10.5


def _cli(module, *args, timeout=300, domain=None):
    env = None
    if domain is not None:
        from hover_afsmc.graph.processes import ros_env
        env = ros_env(domain_id=domain)
    return subprocess.run([sys.executable, '-m', f'hover_afsmc.cli.{module}', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    out = tmp_path_factory.mktemp('exp')
    r = _cli('run_experiment', '--scenario', 'loe_u2', '--controller', 'both', '--mode',
             'lockstep', '--duration', DURATION, '--out', out, '--domain-id', fresh_domain(),
             '--quiet')
    assert r.returncode == 0, r.stdout + r.stderr
    return {c: out / f'loe_u2_{c}' for c in ('afsmc', 'lqr')}


def test_bag_layout_and_metadata(bags):
    for c, bag in bags.items():
        assert sorted(p.name for p in bag.iterdir()) == sorted(['metadata.yaml',
                                                               f'loe_u2_{c}_0.mcap'])
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
        assert info['relative_file_paths'] == [f'loe_u2_{c}_0.mcap']
        names = {t['topic_metadata']['name'] for t in info['topics_with_message_count']}
        assert {f'/{c}/state', f'/{c}/rotor_command', f'/{c}/applied_thrust',
                f'/{c}/reference', f'/{c}/clock', f'/{c}/fault_status'} <= names
        with open(bag / f'loe_u2_{c}_0.mcap', 'rb') as fh:
            reader = make_reader(fh)
            assert reader.get_header().profile == 'ros2'
            summary = reader.get_summary()
            assert summary.statistics.message_count == info['message_count']
            assert summary.chunk_indexes and all(ci.compression == 'zstd'
                                                 for ci in summary.chunk_indexes)
            for schema in summary.schemas.values():
                assert schema.encoding == 'ros2msg' and schema.name.count('/') == 2
                assert b'MSG: ' in schema.data or schema.name == 'rosgraph_msgs/msg/Clock' \
                    or b'\n' in schema.data
            for ch in summary.channels.values():
                assert ch.message_encoding == 'cdr'
                assert 'reliability: reliable' in ch.metadata['offered_qos_profiles']
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
        ctx = meta['hover_afsmc']
        assert ctx['scenario'] == 'loe_u2' and ctx['controller'] == c
        assert ctx['mode'] == 'lockstep' and ctx['package_version']
        assert 'source_revision' in ctx and '"effectiveness": 0.5' in ctx['scenario_parameters']


def test_foxglove_reads_every_message_of_the_composed_bags(bags):
    assert_foxglove_reads_all(list(bags.values()))


def test_rosbags_and_mcap_ros2_read_every_message(bags):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    for c, bag in bags.items():
        with AnyReader([bag]) as reader:
            counts = {conn.topic: conn.msgcount for conn in reader.connections}
            n = 0
            stamps = set()
            for conn, _, raw in reader.messages():
                msg = reader.deserialize(raw, conn.msgtype)
                n += 1
                if conn.topic == f'/{c}/state':
                    stamps.add((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                                + 500_000) // 1_000_000)
        assert n == sum(counts.values())
        # Every state the plant published is in the bag.
        assert stamps == set(range(int(DURATION * 1000)))
        m = sum(1 for _ in read_ros2_messages(str(next(bag.glob('*.mcap')))))
        assert m == n


@pytest.mark.parametrize('controller', ['afsmc', 'lqr'])
def test_recorded_lockstep_run_equals_the_offline_simulator(bags, controller):
    run = load_run(bags[controller])
    sc = load_scenario('loe_u2')
    off = simulate(replace(sc, sim=replace(sc.sim, duration=DURATION)), controller)
    assert run.missing_steps == 0 and len(run.trajectory.t) == len(off.t)
    assert np.abs(run.trajectory.x - off.x).max() <= 1e-9
    np.testing.assert_array_equal(run.trajectory.u, off.u)
    np.testing.assert_array_equal(run.trajectory.f, off.f)


def test_replay_republishes_every_message_in_order(bags):
    from sensor_msgs.msg import JointState
    from hover_afsmc.recording.bag import read_raw
    from hover_afsmc.testing.probe import Probe
    recorded = [t for _, _, t, _ in read_raw(bags['afsmc'], ['/afsmc/state'])]
    start = recorded[0] + int((DURATION - 1.0) * 1e9)
    expect = [t for t in recorded if t >= start]
    domain = fresh_domain()
    probe = Probe(domain, {'/replay/state': JointState})
    try:
        r = _cli('bag_replay', bags['afsmc'], '--topics', '/afsmc/state', '--remap-ns',
                 '/replay', '--start-offset', DURATION - 1.0, '--wait-for-subscribers', 1,
                 timeout=60, domain=domain)
        assert r.returncode == 0, r.stderr
        probe.wait_for(lambda: probe.count('/replay/state') >= len(expect), 5)
        got = probe.take('/replay/state')
    finally:
        probe.close()
    # Every message, in order, reaches a subscriber ...
    ks = [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 1_000_000 for _, m in got]
    assert len(ks) == len(expect) and ks == sorted(ks)
    # ... and the replayer reports its own timing (how close to the schedule depends on the
    # machine: a figure, not a test).
    m = re.search(r'published (\d+) messages .* p50 ([0-9.]+) ms, p90 ([0-9.]+) ms, max '
                  r'[0-9.]+ ms; span ([0-9.]+) s', r.stderr)
    assert m, r.stderr
    assert int(m.group(1)) == len(expect)


def test_compare_runs_writes_the_table_every_image_and_the_report(bags, tmp_path):
    # The offline parts as a preview (2 s runs): their tables, not the claims' tests.
    r = _cli('compare_runs', *bags.values(), '--out', tmp_path, '--cache-dir',
             tmp_path / 'cache', '--preview', 2.0, '--no-sensitivity', timeout=900)
    assert r.returncode == 0, r.stderr
    for name in ('metrics.md', 'metrics.csv', 'report.md', 'attitude_loe_u2.png',
                 'forces_loe_u2_afsmc.png', 'forces_loe_u2_lqr.png'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert (tmp_path / 'attitude_loe_u2.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    report = (tmp_path / 'report.md').read_text()
    assert 'Fig. 6' in report and '![' in report and 'loe_u2' in r.stdout
    assert 'On the bench: the claims under both rigs' in report
    assert 'hardware, quanser plant (the bench): [' in r.stdout
    assert "hardware, paper plant (the paper's constants on the bench's parts): [" in r.stdout
    assert '## 10. What made this report' in report


def test_compare_runs_reports_the_good_bags_and_names_the_bad_ones(bags, tmp_path):
    """A folder of bags with one bad bag: the report covers the others, one line names it."""
    folder = tmp_path / 'bags'
    folder.mkdir()
    for c, bag in bags.items():
        (folder / bag.name).symlink_to(bag, target_is_directory=True)
    bad = folder / 'loe_u2_broken'
    bad.mkdir()
    (bad / 'loe_u2_broken_0.mcap').write_text('not a bag\n')
    r = _cli('compare_runs', folder, '--out', tmp_path / 'o', '--no-offline')
    assert r.returncode == 0, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 2 and str(bad) in lines[0] and 'left out 1 file' in lines[1], lines
    report = (tmp_path / 'o' / 'report.md').read_text()
    assert 'loe_u2/afsmc' in report and 'Left out' in report and str(bad) in report
    # No readable bag at all: exit 2.
    r = _cli('compare_runs', bad, '--out', tmp_path / 'o2', '--no-offline')
    assert r.returncode == 2 and not (tmp_path / 'o2' / 'report.md').exists()


def test_a_fault_run_without_a_recorded_healthy_run_gets_one_simulated(bags):
    """The Fig. 6 row from loe_u2 bags alone: the healthy twin comes from the offline
    simulator, on the bag's own configuration; without it the row says so."""
    from hover_afsmc.analysis.claims import CLAIM_BY_KEY, judge
    from hover_afsmc.analysis.report import bag_rows, run_scenario
    runs = [load_run(b) for b in bags.values()]
    sc = run_scenario(runs[0])
    assert sc.sim.duration == DURATION and sc.faults and sc.rig.rig == 'ideal'
    rows = {r['controller']: r for r in bag_rows(runs)}
    assert all(not np.isnan(rows[c]['dev_peak_pitch']) for c in ('afsmc', 'lqr'))
    v = judge(CLAIM_BY_KEY['fig6'], rows['afsmc'], rows['lqr'])
    assert '()' not in v.evidence and 'recovery' in v.evidence
    bare = {r['controller']: r for r in bag_rows(runs, offline=False)}
    v = judge(CLAIM_BY_KEY['fig6'], bare['afsmc'], bare['lqr'])
    assert 'no healthy run to compare with' in v.evidence


def _write_foreign(path, profile='', topic='/x'):
    from mcap.writer import Writer
    with open(path, 'wb') as fh:
        w = Writer(fh)
        w.start(profile=profile, library='test')
        sid = w.register_schema('x', 'jsonschema', b'{}')
        cid = w.register_channel(topic, 'json', sid)
        w.add_message(cid, 0, b'{}', 0)
        w.finish()


@pytest.fixture
def bad_files(tmp_path, bags):
    files = {'missing': tmp_path / 'nope.mcap'}
    files['empty'] = tmp_path / 'empty.mcap'
    files['empty'].write_bytes(b'')
    files['not MCAP'] = tmp_path / 'text.mcap'
    files['not MCAP'].write_text('hello, not a bag\n' * 10)
    data = next(bags['lqr'].glob('*.mcap')).read_bytes()
    files['truncated'] = tmp_path / 'cut.mcap'
    files['truncated'].write_bytes(data[:len(data) // 2])
    files['no ros2 profile'] = tmp_path / 'foreign.mcap'
    _write_foreign(files['no ros2 profile'])
    files['no loop topics'] = tmp_path / 'other.mcap'
    _write_foreign(files['no loop topics'], profile='ros2', topic='/chatter')
    return files


EXPECT = {'missing': 'no such file', 'empty': 'empty file', 'not MCAP': 'not an MCAP file',
          'truncated': 'truncated', 'no ros2 profile': 'not ros2',
          'no loop topics': 'not a hover_afsmc loop bag'}


@pytest.mark.parametrize('tool', ['compare_runs', 'bag_replay'])
def test_bad_files_are_refused_with_one_clear_line(bad_files, tmp_path, tool):
    for kind, path in bad_files.items():
        if tool == 'bag_replay' and kind == 'no loop topics':
            continue        # any ros2 bag is replayable
        args = [path, '--out', tmp_path / 'o'] if tool == 'compare_runs' else [path]
        r = _cli(tool, *args, timeout=60)
        assert r.returncode == 2, (kind, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, (kind, r.stderr)
        assert str(path) in lines[0] and EXPECT[kind] in lines[0], (kind, lines[0])
        assert 'Traceback' not in r.stderr


def test_replay_refuses_bad_options_and_an_absent_subscriber(bags):
    for opts, text in ((['--rate', '0'], '--rate'),
                       (['--wait-for-subscribers', '-1'], '--wait-for-subscribers'),
                       (['--wait-timeout', '0'], '--wait-timeout')):
        r = _cli('bag_replay', bags['afsmc'], *opts, timeout=60)
        assert r.returncode == 2 and text in r.stderr and 'Traceback' not in r.stderr, r.stderr
    # Nobody listens on this fresh domain: it says so after the timeout and publishes none.
    r = _cli('bag_replay', bags['afsmc'], '--topics', '/afsmc/state', '--wait-for-subscribers',
             1, '--wait-timeout', 1, timeout=60, domain=fresh_domain())
    assert r.returncode == 2, r.stderr
    assert 'fewer than 1 subscriber(s) on some topic after 1 s' in r.stderr
    assert 'published 0 messages' in r.stderr
