"""A lean MCAP writer: chunked, compressed, indexed, and safe to kill.

It writes the MCAP format (https://mcap.dev/spec) as rosbag2's MCAP storage does: a
header, the data section (schemas and channels as they are registered, then chunks of
messages, each followed by its message indexes, then metadata), the summary (schemas,
channels, statistics, metadata and chunk indexes, summary offsets) and the footer.

Why not the ``mcap`` package's writer: per message it cost about 17 us of Python, and it
closes a chunk only by size.  Here a message is one ``struct.pack_into`` and a chunk is
also closed when it is older than ``max_chunk_age``, so that a SIGKILL loses at most that
much time of data whatever the message rate.  Schema and channel records go to the file
ahead of the chunks that use them, so a cut file stays readable chunk by chunk.

With ``max_cache_size`` the file is written by a thread of its own: the caller only
appends messages to the open chunk and hands closed chunks over, so that a write that the
kernel holds up (a busy disk) never holds up the caller.  What waits for the thread is
bounded: a message that would take the bytes not yet in the file beyond
``max_cache_size`` is dropped (the newest is dropped, the buffer keeps what came first)
and counted, unless ``block_when_full`` is set (then the caller waits for room).
"""

import collections
import queue
import struct
import threading
import time
import zlib
from typing import Any, BinaryIO, Callable, Deque, Dict, List, Optional, Tuple

MAGIC = b'\x89MCAP0\r\n'

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 7, 8, 11, 12
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 13, 14, 15

_RECORD = struct.Struct('<BQ')
#: A message record's fixed part: opcode, length, channel, sequence, log and publish time.
_MESSAGE = struct.Struct('<BQHIQQ')


def _string(text: str) -> bytes:
    raw = text.encode('utf-8')
    return struct.pack('<I', len(raw)) + raw


def _string_map(data: Dict[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in data.items())
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD.pack(opcode, len(body)) + body


def check_cache_size(max_cache_size: int, chunk_size: int) -> None:
    """Raise ValueError unless ``max_cache_size`` is 0 or holds two chunks at least."""
    if 0 < max_cache_size < 2 * chunk_size:
        raise ValueError(f'max_cache_size ({max_cache_size}) must be 0 or at least twice '
                         f'chunk_size ({chunk_size})')


#: What the writer does, in the order it was asked (see McapWriter._run).
_JOB_RECORD, _JOB_METADATA, _JOB_CHUNK = 1, 2, 3
_Job = Tuple[Any, ...]


class McapWriter:
    """Write an MCAP file of profile ``profile`` to an open binary file.

    Parameters
    ----------
    stream : binary file
        Written sequentially; ``flush()`` is called after each chunk.
    profile, library : str
        The header's fields (``ros2`` for a ROS 2 bag).
    chunk_size : int
        Bytes of records before a chunk is closed.
    max_chunk_age : float
        s: a chunk is also closed when its first message is this old (checked on every
        write and on :meth:`tick`).
    compression : {'zstd', 'lz4', ''}
        Of the chunks.
    max_cache_size : int
        Bytes.  0: the file is written in the caller's thread.  Otherwise a writer thread
        compresses and writes the chunks, and the messages not yet in the file (the open
        chunk and the closed ones waiting for the thread) are kept within this many bytes:
        a message beyond it is dropped and counted (:attr:`dropped`).  At least twice
        ``chunk_size`` (a chunk being written and one being filled).

    Attributes
    ----------
    message_count : int
        Messages taken: in the file or on their way to it.
    written_count : int
        Messages in the file (their chunk written and handed to the OS);
        ``written_by_channel`` and ``dropped_by_channel`` count by channel id.
    dropped : int
        Messages dropped because the buffer was full.
    block_when_full : bool
        With a full buffer, wait for the writer thread instead of dropping (for a caller
        that is stopping and has nothing better to do).
    error : BaseException or None
        What stopped the writer thread; every message after it is dropped, and
        :meth:`finish` raises it.
    slowest_compress, slowest_write : float
        s: the longest compression of a chunk, and the longest write and flush of one
        (what a busy disk shows first).

    """

    def __init__(self, stream: BinaryIO, profile: str = 'ros2', library: str = '',
                 chunk_size: int = 262144, max_chunk_age: float = 0.25,
                 compression: str = 'zstd', max_cache_size: int = 0) -> None:
        self._out = stream
        self._pos = 0
        self._crc = 0
        self.chunk_size: int = int(chunk_size)
        self.max_chunk_age: float = float(max_chunk_age)
        self.compression: str = '' if compression in ('', 'none') else compression
        self._compress = _compressor(self.compression)
        self.max_cache_size: int = int(max_cache_size)
        check_cache_size(self.max_cache_size, self.chunk_size)
        self._schemas: List[bytes] = []
        self._channels: List[bytes] = []
        self._metadata: List[Tuple[int, int, str]] = []
        self._chunk_indexes: List[bytes] = []
        self._counts: Dict[int, int] = {}
        self.dropped_by_channel: Dict[int, int] = {}
        self.written_by_channel: Dict[int, int] = {}
        self.message_count: int = 0
        self.written_count: int = 0
        self.dropped: int = 0
        self.block_when_full: bool = False
        self.error: Optional[BaseException] = None
        self.slowest_compress: float = 0.0
        self.slowest_write: float = 0.0
        self.start_time: Optional[int] = None
        self.end_time: Optional[int] = None
        self._next_schema = 1
        self._next_channel = 0
        self._chunk = bytearray()
        self._index: Dict[int, List[int]] = {}      # channel -> [log_time, offset, ...]
        self._chunk_start = self._chunk_end = 0
        self._chunk_opened = 0.0
        # Bytes of closed chunks handed to the writer, and written by it: each counter has
        # one writing thread, so their difference needs no lock.
        self._queued_bytes = 0
        self._written_bytes = 0
        self._inflight: Deque[float] = collections.deque()   # when each closed chunk opened
        self._finished = False
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _string(profile) + _string(library)))
        self._jobs: 'queue.SimpleQueue[Optional[_Job]]' = queue.SimpleQueue()
        self._room = threading.Condition()
        self._thread: Optional[threading.Thread] = None
        if self.max_cache_size:
            self._thread = threading.Thread(target=self._loop, name='mcap_writer',
                                            daemon=True)
            self._thread.start()

    def _write(self, data: bytes) -> None:
        self._out.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _submit(self, job: _Job) -> None:
        """Have the writer do ``job``: now, or on its thread in the order submitted."""
        if self._thread is None:
            self._run(job)
        else:
            self._jobs.put(job)

    def _loop(self) -> None:
        """Do the jobs on the writer thread until the stop sentinel."""
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self.error is not None:
                continue                     # a failed file takes nothing more
            try:
                self._run(job)
            except BaseException as exc:   # noqa: B902 - kept, reported by finish()
                self.error = exc
            with self._room:
                self._room.notify_all()

    def _run(self, job: _Job) -> None:
        """Write one record, metadata record or chunk (the writer's side)."""
        kind = job[0]
        if kind == _JOB_RECORD:
            self._write(job[1])
        elif kind == _JOB_METADATA:
            self._metadata.append((self._pos, len(job[1]), job[2]))
            self._write(job[1])
        else:
            self._write_chunk(*job[1:])

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a schema record; return its id (1, 2, ...)."""
        sid = self._next_schema
        self._next_schema += 1
        rec = _record(OP_SCHEMA, struct.pack('<H', sid) + _string(name) + _string(encoding)
                      + struct.pack('<I', len(data)) + data)
        self._schemas.append(rec)
        self._submit((_JOB_RECORD, rec))
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Dict[str, str]) -> int:
        """Write a channel record; return its id (0, 1, ...)."""
        cid = self._next_channel
        self._next_channel += 1
        rec = _record(OP_CHANNEL, struct.pack('<HH', cid, schema_id) + _string(topic)
                      + _string(message_encoding) + _string_map(metadata))
        self._channels.append(rec)
        self._counts[cid] = 0
        self.dropped_by_channel[cid] = 0
        self.written_by_channel[cid] = 0
        self._submit((_JOB_RECORD, rec))
        return cid

    @property
    def pending_bytes(self) -> int:
        """Return the bytes of messages taken and not yet in the file."""
        return self._queued_bytes - self._written_bytes + len(self._chunk)

    def backlog(self) -> Tuple[int, float]:
        """Return the bytes not yet in the file and the age (s) of the oldest of them.

        The age is what a SIGKILL would lose now of what the writer holds.
        """
        try:
            oldest: Optional[float] = self._inflight[0]
        except IndexError:
            oldest = self._chunk_opened if self._chunk else None
        return self.pending_bytes, 0.0 if oldest is None else time.monotonic() - oldest

    def _full(self, size: int) -> bool:
        """Whether a message of ``size`` bytes finds no room (waits if block_when_full)."""
        while self.pending_bytes + size > self.max_cache_size and self.pending_bytes > 0:
            thread = self._thread
            if not self.block_when_full or self.error is not None or thread is None \
                    or not thread.is_alive():
                return True
            if self._chunk and self._queued_bytes == self._written_bytes:
                self.close_chunk()           # only the open chunk is in the way: hand it on
            with self._room:
                self._room.wait(0.05)
        return False

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> bool:
        """Append one message to the open chunk (closing it when full or old).

        Return False if it was dropped: the buffer of ``max_cache_size`` was full.
        """
        if self.max_cache_size and self._full(_MESSAGE.size + len(data)):
            self.dropped += 1
            self.dropped_by_channel[channel_id] += 1
            self.tick()
            return False
        chunk = self._chunk
        if not chunk:
            self._chunk_start = self._chunk_end = log_time
            self._chunk_opened = time.monotonic()
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        offset = len(chunk)
        chunk += _MESSAGE.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence & 0xFFFFFFFF,
                               log_time, publish_time)
        chunk += data
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = []
        idx.append(log_time)
        idx.append(offset)
        self._counts[channel_id] += 1
        self.message_count += 1
        if self.start_time is None or log_time < self.start_time:
            self.start_time = log_time
        if self.end_time is None or log_time > self.end_time:
            self.end_time = log_time
        if len(chunk) >= self.chunk_size or \
                time.monotonic() - self._chunk_opened >= self.max_chunk_age:
            self.close_chunk()
        return True

    def tick(self) -> None:
        """Close the open chunk if it is older than ``max_chunk_age`` (call it periodically)."""
        if self._chunk and time.monotonic() - self._chunk_opened >= self.max_chunk_age:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Hand the open chunk to the writer: it writes it, its message indexes, and flushes."""
        if not self._chunk:
            return
        raw, self._chunk = self._chunk, bytearray()
        index, self._index = self._index, {}
        count = sum(len(v) for v in index.values()) // 2
        self._queued_bytes += len(raw)
        self._inflight.append(self._chunk_opened)
        self._submit((_JOB_CHUNK, raw, index, self._chunk_start, self._chunk_end, count))

    def _write_chunk(self, raw: bytearray, index: Dict[int, List[int]], start: int, end: int,
                     count: int) -> None:
        """Compress and write one chunk and its message indexes (the writer's side)."""
        t0 = time.perf_counter()
        data = self._compress(raw)
        t1 = time.perf_counter()
        body = (struct.pack('<QQQI', start, end, len(raw), zlib.crc32(raw))
                + _string(self.compression) + struct.pack('<Q', len(data)) + data)
        chunk_offset = self._pos
        rec = _record(OP_CHUNK, body)
        self._write(rec)
        index_offsets: List[Tuple[int, int]] = []
        index_start = self._pos
        for cid, entries in index.items():
            index_offsets.append((cid, self._pos))
            payload = struct.pack(f'<{len(entries)}Q', *entries)
            self._write(_record(OP_MESSAGE_INDEX, struct.pack('<HI', cid, len(payload))
                                + payload))
        offsets = b''.join(struct.pack('<HQ', c, o) for c, o in index_offsets)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQ', start, end, chunk_offset, len(rec))
            + struct.pack('<I', len(offsets)) + offsets
            + struct.pack('<Q', self._pos - index_start) + _string(self.compression)
            + struct.pack('<QQ', len(data), len(raw))))
        self._out.flush()
        t2 = time.perf_counter()
        self.slowest_compress = max(self.slowest_compress, t1 - t0)
        self.slowest_write = max(self.slowest_write, t2 - t1)
        for cid, entries in index.items():
            self.written_by_channel[cid] += len(entries) // 2
        self.written_count += count
        self._written_bytes += len(raw)
        self._inflight.popleft()

    def sync(self) -> None:
        """Hand the open chunk over and wait until the writer has written all (or failed)."""
        self.close_chunk()
        thread = self._thread
        while self._queued_bytes != self._written_bytes and self.error is None \
                and thread is not None and thread.is_alive():
            with self._room:
                self._room.wait(0.05)

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Write a metadata record (closes the open chunk first: records stay in order)."""
        self.close_chunk()
        self._submit((_JOB_METADATA, _record(OP_METADATA, _string(name) + _string_map(data)),
                      name))

    def finish(self) -> None:
        """Write the last chunk, the data end, the summary and the footer.

        With a writer thread, everything it holds is written first; the error that stopped
        it, if any, is raised (the file then stays cut, as after a kill).
        """
        if self._finished:
            return
        self._finished = True
        self.close_chunk()
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join()
            if self.error is not None:
                raise self.error
        self._write(_record(OP_DATA_END, struct.pack('<I', self._crc)))
        summary_start = self._pos
        self._crc = 0
        groups: List[Tuple[int, int, int]] = []

        def group(opcode: int, records: List[bytes]) -> None:
            if records:
                start = self._pos
                for r in records:
                    self._write(r)
                groups.append((opcode, start, self._pos - start))

        group(OP_SCHEMA, self._schemas)
        group(OP_CHANNEL, self._channels)
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in self._counts.items())
        group(OP_STATISTICS, [_record(OP_STATISTICS, struct.pack(
            '<QHIIII', self.message_count, len(self._schemas), len(self._channels), 0,
            len(self._metadata), len(self._chunk_indexes))
            + struct.pack('<QQ', self.start_time or 0, self.end_time or 0)
            + struct.pack('<I', len(counts)) + counts)])
        group(OP_METADATA_INDEX, [_record(OP_METADATA_INDEX, struct.pack('<QQ', off, length)
                                          + _string(name))
                                  for off, length, name in self._metadata])
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        offsets_start = self._pos
        for opcode, start, length in groups:
            self._write(_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', opcode, start, length)))
        footer = _RECORD.pack(OP_FOOTER, 20) + struct.pack('<QQ', summary_start,
                                                           offsets_start)
        self._crc = zlib.crc32(footer, self._crc)
        self._out.write(footer + struct.pack('<I', self._crc) + MAGIC)
        self._out.flush()


def _compressor(name: str) -> Callable[[bytearray], bytes]:
    if name == 'zstd':
        import zstandard  # cost: only the codec of the chosen compression
        return zstandard.ZstdCompressor(level=1).compress
    if name == 'lz4':
        import lz4.frame  # cost: only the codec of the chosen compression
        return lz4.frame.compress
    if name in ('', 'none'):
        return bytes
    raise ValueError(f"compression must be 'zstd', 'lz4' or '' (none), got {name!r}")
