"""The hand-written CDR of the loop's messages agrees with rclpy's and rosbags' both ways."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from hover_afsmc.recording.cdr import CdrError, ClockWriter, JointStateWriter
from hover_afsmc.core.stepper import StepClock
from hover_afsmc.recording.cdr import read_clock, read_joint_state

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
NAMES = {3: ['roll', 'pitch', 'yaw'], 4: ['rotor_r', 'rotor_f', 'rotor_l', 'rotor_b'],
         1: ['x'], 0: []}


@pytest.mark.parametrize('n', sorted(NAMES))
def test_written_joint_state_reads_back_in_rclpy_and_rosbags(n):
    rng = np.random.default_rng(20261213 + n)
    writer = JointStateWriter(NAMES[n], frame_id='hover' if n == 3 else '')
    for _ in range(50):
        stamp = int(rng.integers(0, 4_000_000_000_000_000))
        pos, vel, eff = rng.normal(size=(3, n)) * 10.0 ** rng.integers(-300, 300, (3, n))
        data = writer.serialize(stamp, pos, vel, eff)
        msg = deserialize_message(data, JointState)
        assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamp
        assert list(msg.name) == NAMES[n]
        assert msg.header.frame_id == ('hover' if n == 3 else '')
        np.testing.assert_array_equal(msg.position, pos)
        np.testing.assert_array_equal(msg.velocity, vel)
        np.testing.assert_array_equal(msg.effort, eff)
        rb = TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
        np.testing.assert_array_equal(rb.effort, eff)
        # Same length as rclpy's own encoding of the same message.
        assert len(data) == len(serialize_message(msg)) or n == 0


def test_rotor_messages_without_position():
    data = JointStateWriter(NAMES[4], with_position=False).serialize(
        10 ** 9, None, [1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0])
    msg = deserialize_message(data, JointState)
    assert list(msg.position) == [] and list(msg.effort) == [5.0, 6.0, 7.0, 8.0]
    rb = TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
    assert rb.position.size == 0 and rb.velocity.tolist() == [1.0, 2.0, 3.0, 4.0]
    stamp, p, v, e = read_joint_state(data)
    assert stamp == 10 ** 9 and p.size == 0 and e.tolist() == [5.0, 6.0, 7.0, 8.0]


def test_reader_decodes_what_rclpy_writes_including_empty_and_odd_layouts():
    rng = np.random.default_rng(7)
    cases = [(['roll', 'pitch'], [], [4.0, 5.0, 6.0], []),
             (['roll', 'pitch', 'yaw'], [], [], [1.0]),
             ([], [1.5], [], [2.5, 3.5]),
             (['a' * 13, 'b'], list(rng.normal(size=5)), list(rng.normal(size=2)), [])]
    for i, (names, pos, vel, eff) in enumerate(cases):
        msg = JointState(name=names, position=pos, velocity=vel, effort=eff)
        msg.header.frame_id = 'f' * i
        msg.header.stamp.sec, msg.header.stamp.nanosec = 12 + i, 999_999_999 - i
        stamp, p, v, e = read_joint_state(serialize_message(msg))
        assert stamp == (12 + i) * 10 ** 9 + 999_999_999 - i
        np.testing.assert_array_equal(p, pos)
        np.testing.assert_array_equal(v, vel)
        np.testing.assert_array_equal(e, eff)


def test_reader_refuses_truncated_or_foreign_bytes():
    data = JointStateWriter(NAMES[3]).serialize(5, [1, 2, 3], [4, 5, 6], [7, 8, 9])
    for cut in (0, 3, 11, 40, len(data) - 1):
        with pytest.raises(CdrError):
            read_joint_state(data[:cut])
    with pytest.raises(CdrError):
        read_joint_state(b'\x00\x03\x00\x00' + data[4:])    # not plain CDR
    with pytest.raises(CdrError):
        read_clock(b'\x00\x01')


def test_big_endian_joint_state_is_read():
    rb = TYPESTORE.types['sensor_msgs/msg/JointState']
    hdr = TYPESTORE.types['std_msgs/msg/Header']
    stamp = TYPESTORE.types['builtin_interfaces/msg/Time']
    msg = rb(header=hdr(stamp=stamp(sec=3, nanosec=4), frame_id='x'), name=['a'],
             position=np.array([1.25]), velocity=np.array([-2.0]), effort=np.array([]))
    data = TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState', little_endian=False)
    assert data[1] == 0
    s, p, v, e = read_joint_state(data)
    assert s == 3_000_000_004 and p.tolist() == [1.25] and v.tolist() == [-2.0]
    assert e.size == 0


def test_clock_round_trip_and_step_rounding():
    w = ClockWriter()
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012):
        data = w.serialize(ns)
        assert data == serialize_message(_clock(ns))
        msg = deserialize_message(data, Clock)
        assert msg.clock.sec * 10 ** 9 + msg.clock.nanosec == ns
        assert read_clock(data) == ns
    clock = StepClock(0.001)
    assert clock.step_of(2_999_999) == 3 and clock.step_of(2_499_999) == 2
    late = StepClock(0.001, origin_ns=1_000_000_000)
    assert late.step_of(late.stamp_ns(7) + 499_999) == 7 and late.stamp_ns(0) == 10 ** 9


def _clock(ns):
    c = Clock()
    c.clock.sec, c.clock.nanosec = divmod(ns, 10 ** 9)
    return c


def test_the_layout_fast_path_reads_what_the_general_decoder_reads():
    from hover_afsmc.recording import cdr
    rng = np.random.default_rng(7)
    writers = [cdr.JointStateWriter(['roll', 'pitch', 'yaw']),
               cdr.JointStateWriter(['a', 'bb', 'ccc', 'dddd'], with_position=False),
               cdr.JointStateWriter(['x'], frame_id='base')]
    for w in writers * 3:
        n = w.n
        for _ in range(20):
            values = rng.normal(size=(3, n))
            data = w.serialize(int(rng.integers(0, 2**40)), *values)
            fast = cdr.read_joint_state(data)             # the layout is known by now
            slow = cdr._read_joint_state(data)
            assert fast[0] == slow[0]
            for a, b in zip(fast[1:], slow[1:]):
                np.testing.assert_array_equal(a, b)
    # Same length, other names: the general decoder again, not a stale layout.
    a = cdr.JointStateWriter(['ab', 'cd']).serialize(5, [1, 2], [3, 4], [5, 6])
    b = cdr.JointStateWriter(['xy', 'zw']).serialize(5, [1, 2], [3, 4], [5, 6])
    assert len(a) == len(b)
    cdr.read_joint_state(a)
    assert [list(x) for x in cdr.read_joint_state(b)[1:]] == [[1, 2], [3, 4], [5, 6]]


def test_many_joint_states_read_as_each_one_alone():
    from hover_afsmc.recording import cdr
    rng = np.random.default_rng(11)
    w = cdr.JointStateWriter(['roll', 'pitch', 'yaw'], frame_id='hover')
    datas = [w.serialize(int(rng.integers(0, 2**50)), *rng.normal(size=(3, 3)))
             for _ in range(40)]
    # The same length and other names; rclpy's own bytes (uninitialised padding there
    # is not read); one big-endian message: each is decoded alone.
    datas.insert(5, cdr.JointStateWriter(['llor', 'hctip', 'way'], 'hovre').serialize(
        3, [1, 2, 3], [4, 5, 6], [7, 8, 9]))
    assert len(datas[5]) == len(datas[0])
    msg = JointState(name=['roll', 'pitch', 'yaw'], position=[1.0, 2.0, 3.0],
                     velocity=[4.0, 5.0, 6.0], effort=[7.0, 8.0, 9.0])
    msg.header.stamp.sec = 9
    datas.append(serialize_message(msg))
    datas.insert(0, TYPESTORE.serialize_cdr(
        TYPESTORE.deserialize_cdr(datas[3], 'sensor_msgs/msg/JointState'),
        'sensor_msgs/msg/JointState', little_endian=False))
    stamps, pos, vel, eff = cdr.read_joint_states(datas)
    assert pos.shape == vel.shape == eff.shape == (len(datas), 3)
    for i, data in enumerate(datas):
        one = cdr._read_joint_state(data)
        assert stamps[i] == one[0]
        for many, alone in zip((pos, vel, eff), one[1:]):
            np.testing.assert_array_equal(many[i], alone)
    # Arrays of other lengths in one list: refused, not mixed.
    four = cdr.JointStateWriter(NAMES[4], with_position=False).serialize(1, None, [1] * 4,
                                                                         [2] * 4)
    with pytest.raises(CdrError, match='differ in length'):
        cdr.read_joint_states(datas + [four])
    with pytest.raises(CdrError):
        cdr.read_joint_states(datas + [datas[1][:30]])
    assert cdr.read_joint_states([])[0].shape == (0,)
