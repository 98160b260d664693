"""A loop bag read back without ROS: steps aligned by stamp, replays and gaps, damaged files."""

import json

import numpy as np
import pytest

from hover_afsmc.analysis.bags import load_run
from hover_afsmc.recording.bag import BagError, BagWriter, mcap_path
from hover_afsmc.recording.cdr import JointStateWriter

N = 300
MS = 1_000_000


def _write(directory, params=None, chunk_size=2048):
    rng = np.random.default_rng(5)
    x, ref = rng.normal(size=(N, 6)), rng.normal(size=(N, 6))
    u, f = rng.normal(size=(N, 4)), rng.normal(size=(N, 4))
    angles = JointStateWriter(['roll', 'pitch', 'yaw'])
    rotors = JointStateWriter(['r', 'f', 'l', 'b'], with_position=False)
    w = BagWriter(directory, chunk_size=chunk_size)
    for t in ('state', 'reference', 'rotor_command', 'applied_thrust'):
        w.add_topic(f'/afsmc/{t}', 'sensor_msgs/msg/JointState')
    for k in range(N):
        log = k * MS + 1000
        w.write('/afsmc/reference', angles.serialize(k * MS, ref[k, 0::2], ref[k, 1::2],
                                                     [0, 0, 0]), log)
        w.write('/afsmc/state', angles.serialize(k * MS + 3, x[k, 0::2], x[k, 1::2],
                                                 [0, 0, 0]), log + 1)
        w.write('/afsmc/rotor_command', rotors.serialize(k * MS, None, [0] * 4, u[k]), log + 2)
        if k != 17:                                  # one step lost
            w.write('/afsmc/applied_thrust', rotors.serialize(k * MS, None, [0] * 4, f[k]),
                    log + 3)
        if k == 40:                                  # a replay of step 12, logged later
            w.write('/afsmc/state', angles.serialize(12 * MS, [9, 9, 9], [9, 9, 9], [0] * 3),
                    log + 4)
    w.add_metadata('hover_afsmc', {'scenario': 'loe_u2', 'controller': 'afsmc',
                                   'scenario_parameters': json.dumps(params or {
                                       'name': 'loe_u2', 'faults': [{'at': 0.1}]})})
    w.finish()
    return x, ref, u, f


def test_a_bag_reads_back_by_step_first_message_first(tmp_path):
    x, ref, u, f = _write(tmp_path / 'b')
    run = load_run(tmp_path / 'b')
    tr, keep = run.trajectory, np.arange(N) != 17
    assert run.missing_steps == 1 and run.fault_time == 0.1 and run.scenario == 'loe_u2'
    np.testing.assert_array_equal(tr.t, np.arange(N)[keep] * 1e-3)
    np.testing.assert_array_equal(tr.x, x[keep])          # the replay of step 12 is not kept
    np.testing.assert_array_equal(tr.ref, ref[keep][:, 0::2])
    np.testing.assert_array_equal(tr.u, u[keep])
    np.testing.assert_array_equal(tr.f, f[keep])


def test_a_damaged_message_index_falls_back_on_the_reader(tmp_path):
    from mcap.reader import make_reader
    _write(tmp_path / 'b')
    want = load_run(tmp_path / 'b').trajectory
    path = mcap_path(tmp_path / 'b')
    with open(path, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    data = bytearray(path.read_bytes())
    ci = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    at = next(iter(ci.message_index_offsets.values())) + 1 + 8 + 2 + 4 + 8
    data[at:at + 8] = (7).to_bytes(8, 'little')      # an offset into another record
    path.write_bytes(bytes(data))
    from hover_afsmc.recording import bag
    topics = {ch.topic for ch in summary.channels.values()}
    with open(path, 'rb') as fh:             # the index is refused, not followed
        assert not bag._read_indexed(fh, topics, {t: ([], []) for t in topics})
    got = load_run(tmp_path / 'b').trajectory
    for a, b in ((got.x, want.x), (got.u, want.u), (got.f, want.f), (got.t, want.t)):
        np.testing.assert_array_equal(a, b)


def test_unreadable_scenario_parameters_are_one_clear_error(tmp_path):
    _write(tmp_path / 'b', params=['not', 'a', 'mapping'])
    with pytest.raises(BagError, match='scenario parameters in its metadata are not readable'):
        load_run(tmp_path / 'b')
