"""The recorder's bounded buffer: a disk that does not take writes never holds up receiving.

A file whose writes wait until the test lets them go stands for a disk the kernel holds
up.  Nothing here depends on the machine's speed: the buffer's bound and the messages'
sizes decide what is kept and what is dropped.
"""

import io
import threading
import time

import pytest

import hover_afsmc.recording.bag as bag_module
from hover_afsmc.recording.bag import bag_info, BagWriter, check_mcap, COUNTS_RECORD
from hover_afsmc.recording.bag import read_raw, recover
from hover_afsmc.recording.counts import RecorderCounts

TOPIC = '/x/state'
#: 69 bytes of data: one message is 100 bytes of chunk (a 31-byte record head).
PAYLOAD = 69
#: Ten times the time the test waits for anything: only a hang reaches it.
HANG = 30.0


class _Disk:
    """A file whose writes wait while ``free`` is clear, or fail with ``fail``."""

    def __init__(self, path, mode='wb'):
        self._fh = io.open(path, mode)
        self.free = threading.Event()
        self.free.set()
        self.fail = None

    def write(self, data):
        self.free.wait()
        if self.fail is not None:
            raise self.fail
        return self._fh.write(data)

    def flush(self):
        self._fh.flush()

    def close(self):
        self._fh.close()


@pytest.fixture
def disk(monkeypatch):
    """The next bag's file, as a :class:`_Disk`."""
    disks = []

    def opener(path, mode='r', *args, **kwargs):
        if mode != 'wb':
            return io.open(path, mode, *args, **kwargs)
        disks.append(_Disk(path, mode))
        return disks[-1]
    monkeypatch.setattr(bag_module, 'open', opener, raising=False)
    return disks


def _message(k):
    return k.to_bytes(4, 'little') + bytes(PAYLOAD - 4)


def _in_thread(fn):
    """Run ``fn`` in a thread; return whether it ended (False: it hangs)."""
    t = threading.Thread(target=fn, daemon=True)
    t.start()
    t.join(HANG)
    return not t.is_alive()


def _until(predicate):
    while not predicate():
        time.sleep(0.01)


def _writer(path, **kw):
    w = BagWriter(path, chunk_size=1024, max_cache_size=4096, max_chunk_age=1e6, **kw)
    w.add_topic(TOPIC, 'sensor_msgs/msg/JointState')
    return w


def test_a_blocked_disk_drops_the_newest_and_receiving_never_waits(tmp_path, disk):
    w = _writer(tmp_path / 'b')
    disk[0].free.clear()                                   # the disk takes nothing now
    kept = []
    assert _in_thread(lambda: kept.extend(w.write(TOPIC, _message(k), k) for k in range(200)))
    # 3 chunks of 11 messages (1100 bytes each) wait for the disk and 7 messages fill the
    # open one: 4000 bytes; the 41st would make 4100 > 4096.  Every newer one is dropped.
    assert kept == [True] * 40 + [False] * 160
    assert w.dropped() == w.dropped(TOPIC) == 160 and w.count == 40
    assert w.written() == 0 and w.pending_bytes == 4000
    # A lockstep plant is told nothing more while over half the bound waits: it waits.
    assert not RecorderCounts(w, TOPIC, 1_000_000).may_report_progress()
    disk[0].free.set()
    assert _in_thread(lambda: _until(RecorderCounts(w, TOPIC, 1_000_000).may_report_progress))
    w.finish()
    check_mcap(w.directory)
    assert [int.from_bytes(d[:4], 'little') for _, _, _, d in read_raw(w.directory)] == \
        list(range(40))


def test_drops_are_logged_at_most_once_a_second_and_counted(tmp_path, disk):
    w = _writer(tmp_path / 'b')
    tally = RecorderCounts(w, TOPIC, 1_000_000)
    disk[0].free.clear()

    def receive(ks):
        for k in ks:
            tally.message(TOPIC)
            tally.state_stamp(k * 1_000_000)
            w.write(TOPIC, _message(k), k)
    assert tally.drop_report(9.0) is None                  # nothing dropped: nothing said
    assert _in_thread(lambda: receive(range(0, 100)))
    line = tally.drop_report(10.0)
    assert line is not None and 'dropped the 60 newest message(s)' in line
    assert '60 in all, 60 of them states' in line
    assert _in_thread(lambda: receive(range(100, 150)))   # 50 more dropped ...
    assert tally.drop_report(10.5) is None                 # ... but within the second
    assert tally.drop_report(10.999) is None
    line = tally.drop_report(11.0)
    assert line is not None and 'dropped the 50 newest message(s)' in line
    assert '110 in all' in line
    assert tally.drop_report(12.5) is None                 # nothing new: nothing said
    disk[0].free.set()
    w.flush_all()
    w.custom_data.update(tally.custom_data())
    w.finish()
    data = bag_info(w.directory)['custom_data']
    assert data['received_states'] == '150' and data['written_states'] == '40'
    assert data['dropped_states'] == '110' and data['missing_states'] == '0'
    assert data['received_messages'] == '150' and data['written_messages'] == '40'
    assert data['dropped_messages'] == '110' and data['drop_rule'] == 'newest'
    assert int(data['received_states']) == int(data['written_states']) + int(
        data['dropped_states'])
    assert data['max_cache_size'] == '4096' and int(data['backlog_max_bytes']) >= 0
    assert 'states: 150 received, 40 written, 110 dropped, 0 missing' in tally.summary()


def test_a_stopping_recorder_waits_for_the_disk_instead_of_dropping(tmp_path, disk):
    w = _writer(tmp_path / 'b')
    disk[0].free.clear()
    w.block_when_full()
    done = threading.Event()

    def receive():
        for k in range(100):
            w.write(TOPIC, _message(k), k)
        done.set()
    t = threading.Thread(target=receive, daemon=True)
    t.start()
    assert not done.wait(0.5)                  # the disk holds it up: it waits, drops none
    assert w.dropped() == 0
    disk[0].free.set()
    t.join(HANG)
    assert done.is_set() and w.dropped() == 0
    w.finish()
    assert len(list(read_raw(w.directory))) == 100


def test_a_failing_disk_stops_the_writer_drops_the_rest_and_finish_says_so(tmp_path, disk):
    w = _writer(tmp_path / 'b')
    disk[0].fail = OSError(28, 'No space left on device')
    for k in range(100):
        w.write(TOPIC, _message(k), k)
    w._writer.close_chunk()
    assert _in_thread(lambda: [w.write(TOPIC, _message(k), k) for k in range(100, 200)])
    # The writer thread meets the failing disk on its own time: wait for it, not a race.
    assert _in_thread(lambda: _until(lambda: w.error is not None))
    assert isinstance(w.error, OSError) and w.dropped() > 0
    with pytest.raises(OSError, match='No space left'):
        w.finish()
    assert not (w.directory / 'metadata.yaml').exists()


def test_a_bag_recovered_after_a_kill_tells_the_counts_it_can(tmp_path, disk):
    w = _writer(tmp_path / 'b')
    tally = RecorderCounts(w, TOPIC, 1_000_000)
    disk[0].free.clear()

    def receive(ks):
        for k in ks:
            tally.message(TOPIC)
            tally.state_stamp(k * 1_000_000)
            w.write(TOPIC, _message(k), k)
    receive(range(0, 100))                         # 40 kept, 60 dropped
    disk[0].free.set()
    w.add_metadata(COUNTS_RECORD, tally.counts_record(0.0))
    assert _in_thread(lambda: _until(lambda: w.pending_bytes == 0))
    receive(range(105, 125))                       # 5 states never came: missing
    w._writer.close_chunk()
    assert _in_thread(lambda: _until(lambda: w.pending_bytes == 0))
    # The recorder is killed here: the file has no summary, no footer, no metadata.yaml.
    cut = tmp_path / 'cut' / 'cut_0.mcap'
    cut.parent.mkdir()
    cut.write_bytes(w.path.read_bytes())
    out, n = recover(cut.parent)
    data = bag_info(out)['custom_data']
    assert n == 60 and data['written_states'] == '60' and data['written_messages'] == '60'
    # What the recorder counted before its last record: 60 dropped, and no missing yet.
    assert data['dropped_states'] == '60' and data['missing_states'] == '0'
    assert data['received_states'] == '120' and data['state_topic'] == TOPIC
    assert data['counted_until_ns'] == str(99 * 1_000_000)
    assert 'not_known' in data
    disk[0].free.set()
    w.finish()


def test_the_buffer_must_hold_two_chunks(tmp_path):
    with pytest.raises(ValueError, match='at least twice chunk_size'):
        BagWriter(tmp_path / 'b', chunk_size=4096, max_cache_size=4096)
    assert not (tmp_path / 'b').exists()            # refused before anything is made
