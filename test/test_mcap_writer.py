"""The lean MCAP writer against the ``mcap`` package's reader, and rosbag2's schema text."""

import io

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

import hover_afsmc.recording.mcap_writer as mw
from hover_afsmc.recording.bag import BagWriter, check_mcap, read_raw, recover
from hover_afsmc.recording.msgdefs import message_definition, share_dirs


def _write(n=2000, chunk_size=4096, compression='zstd'):
    buf = io.BytesIO()
    w = mw.McapWriter(buf, library='test', chunk_size=chunk_size, compression=compression)
    sid = w.register_schema('rosgraph_msgs/msg/Clock', 'ros2msg', b'builtin_interfaces/Time clock')
    a = w.register_channel('/a', 'cdr', sid, {'k': 'v'})
    b = w.register_channel('/b', 'cdr', sid, {})
    for i in range(n):
        w.add_message(a if i % 3 else b, 1000 + i, bytes([i % 256]) * (i % 50), 2000 + i, i)
    w.add_metadata('meta', {'x': '1'})
    w.finish()
    return buf.getvalue()


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_what_it_writes_the_mcap_reader_reads_back_exactly(compression):
    data = _write(compression=compression)
    records = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    assert type(records[-1]).__name__ == 'Footer'
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary.statistics.message_count == 2000
    assert summary.statistics.channel_message_counts == {0: 1333, 1: 667}
    assert len(summary.chunk_indexes) > 10
    msgs = list(reader.iter_messages(log_time_order=True))
    assert [m.log_time for _, _, m in msgs] == list(range(1000, 3000))
    for i, (_, ch, m) in enumerate(msgs):
        assert m.data == bytes([i % 256]) * (i % 50) and m.publish_time == 2000 + i
        assert m.sequence == i and ch.topic == ('/a' if i % 3 else '/b')
    assert {m.name: m.metadata for m in reader.iter_metadata()} == {'meta': {'x': '1'}}


def test_a_chunk_is_closed_when_it_is_old(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(mw.time, 'monotonic', lambda: now[0])
    buf = io.BytesIO()
    w = mw.McapWriter(buf, chunk_size=1 << 30, max_chunk_age=0.25)
    cid = w.register_channel('/a', 'cdr', w.register_schema('x', 'ros2msg', b''), {})
    w.add_message(cid, 1, b'x', 1)
    size = len(buf.getvalue())
    now[0] = 0.2
    w.add_message(cid, 2, b'x', 2)
    w.tick()
    assert len(buf.getvalue()) == size            # still open: younger than 0.25 s
    now[0] = 0.3
    w.tick()
    assert len(buf.getvalue()) > size             # closed and written out
    w.finish()


def test_a_cut_file_keeps_every_complete_chunk(tmp_path):
    bag = tmp_path / 'b'
    w = BagWriter(bag, chunk_size=2048)
    w.add_topic('/x/clock', 'rosgraph_msgs/msg/Clock')
    for k in range(3000):
        w.write('/x/clock', b'\x00\x01\x00\x00' + k.to_bytes(4, 'little') + bytes(4), k)
    w.finish()
    path = next(bag.glob('*.mcap'))
    data = path.read_bytes()
    cut = tmp_path / 'cut' / 'cut_0.mcap'
    cut.parent.mkdir()
    cut.write_bytes(data[:len(data) * 2 // 3])
    out, n = recover(cut.parent)
    check_mcap(out)
    logs = [t for _, _, t, _ in read_raw(out)]
    assert 1000 < n == len(logs) < 3000 and logs == list(range(n))


def _msg_file(pkg, name):
    return next(d / pkg / 'msg' / f'{name}.msg' for d in share_dirs()
                if (d / pkg / 'msg' / f'{name}.msg').is_file())


def test_schema_text_is_rosbag2s():
    """The type's .msg text, then each dependency as its field spells it, depth first."""
    text = message_definition('sensor_msgs/msg/JointState')
    sep = '\n' + '=' * 80 + '\n'
    parts = text.split(sep)
    assert parts[0] == _msg_file('sensor_msgs', 'JointState').read_text()
    assert parts[1] == 'MSG: std_msgs/Header\n' + _msg_file('std_msgs', 'Header').read_text()
    assert parts[2] == ('MSG: builtin_interfaces/Time\n'
                        + _msg_file('builtin_interfaces', 'Time').read_text())
    heads = [p.split('\n', 1)[0] for p in message_definition(
        'diagnostic_msgs/msg/DiagnosticArray').split(sep)[1:]]
    assert heads == ['MSG: diagnostic_msgs/DiagnosticStatus', 'MSG: diagnostic_msgs/KeyValue',
                     'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert message_definition('rosgraph_msgs/msg/Clock').count('MSG: ') == 1


def _by_topic(path):
    out = {}
    for topic, _, log_ns, data in read_raw(path, None, ordered=False):
        logs, datas = out.setdefault(topic, ([], []))
        logs.append(log_ns)
        datas.append(data)
    return out


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_reading_by_the_message_indexes_gives_what_the_reader_gives(tmp_path, monkeypatch,
                                                                    compression):
    from hover_afsmc.recording import bag
    w = BagWriter(tmp_path / 'b', chunk_size=4096, compression=compression)
    for topic in ('/a', '/b', '/c'):
        w.add_topic(topic, 'rosgraph_msgs/msg/Clock')
    for i in range(3000):
        w.write(('/a', '/b', '/b', '/c')[i % 4], bytes([i % 256]) * (i % 70), 10 ** 6 + i)
    w.finish()
    want = _by_topic(tmp_path / 'b')
    # The indexed path does not fall back on the reader (which would mask a wrong index).
    monkeypatch.setattr(bag, 'read_raw', lambda *a, **k: iter(()))
    assert bag.read_by_topic(tmp_path / 'b', ['/a', '/b']) == {t: want[t] for t in ('/a', '/b')}
    out = {'/x': ([], [])}
    with open(bag.mcap_path(tmp_path / 'b'), 'rb') as fh:
        assert bag._read_indexed(fh, {'/x'}, out) and out == {'/x': ([], [])}
    assert bag.read_by_topic(tmp_path / 'b', []) == {}


def test_a_file_without_message_indexes_is_read_by_the_reader(tmp_path):
    from mcap.writer import IndexType, Writer
    from hover_afsmc.recording import bag
    path = tmp_path / 'plain.mcap'
    with open(path, 'wb') as fh:
        w = Writer(fh, chunk_size=2048, index_types=IndexType.CHUNK)
        w.start(profile='ros2', library='test')
        sid = w.register_schema('rosgraph_msgs/msg/Clock', 'ros2msg',
                                b'builtin_interfaces/Time clock')
        cids = [w.register_channel(t, 'cdr', sid) for t in ('/a', '/b')]
        for i in range(500):
            w.add_message(cids[i % 2], 5 + i, bytes([i % 256]) * (i % 30), 5 + i, i)
        w.finish()
    got = bag.read_by_topic(path, ['/a', '/b'])
    assert got == _by_topic(path) and len(got['/a'][0]) == 250
