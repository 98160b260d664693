"""A lean MCAP writer: chunked, compressed, indexed, and safe to kill.

It writes the MCAP format (https://mcap.dev/spec) as rosbag2's MCAP storage does: a
header, the data section (schemas and channels as they are registered, then chunks of
messages, each followed by its message indexes, then metadata), the summary (schemas,
channels, statistics, metadata and chunk indexes, summary offsets) and the footer.

Why not the ``mcap`` package's writer: per message it cost about 17 us of Python, and it
closes a chunk only by size.  Here a message is one ``struct.pack_into`` and a chunk is
also closed when it is older than ``max_chunk_age``, so that a SIGKILL loses at most that
much time of data whatever the message rate.  Schema and channel records go straight to
the file, ahead of the chunks that use them, so a cut file stays readable chunk by chunk.
"""

import struct
import time
import zlib
from typing import BinaryIO, Callable, Dict, List, Optional, Tuple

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

    """

    def __init__(self, stream: BinaryIO, profile: str = 'ros2', library: str = '',
                 chunk_size: int = 262144, max_chunk_age: float = 0.25,
                 compression: str = 'zstd') -> None:
        self._out = stream
        self._pos = 0
        self._crc = 0
        self.chunk_size: int = int(chunk_size)
        self.max_chunk_age: float = float(max_chunk_age)
        self.compression: str = '' if compression in ('', 'none') else compression
        self._compress = _compressor(self.compression)
        self._schemas: List[bytes] = []
        self._channels: List[bytes] = []
        self._metadata: List[Tuple[int, int, str]] = []
        self._chunk_indexes: List[bytes] = []
        self._counts: Dict[int, int] = {}
        self.message_count: int = 0
        self.start_time: Optional[int] = None
        self.end_time: Optional[int] = None
        self._next_schema = 1
        self._next_channel = 0
        self._chunk = bytearray()
        self._index: Dict[int, List[int]] = {}      # channel -> [log_time, offset, ...]
        self._chunk_start = self._chunk_end = 0
        self._chunk_opened = 0.0
        self._finished = False
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _string(profile) + _string(library)))

    def _write(self, data: bytes) -> None:
        self._out.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a schema record; return its id (1, 2, ...)."""
        sid = self._next_schema
        self._next_schema += 1
        rec = _record(OP_SCHEMA, struct.pack('<H', sid) + _string(name) + _string(encoding)
                      + struct.pack('<I', len(data)) + data)
        self._schemas.append(rec)
        self._write(rec)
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
        self._write(rec)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Append one message to the open chunk (closing it when full or old)."""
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

    def tick(self) -> None:
        """Close the open chunk if it is older than ``max_chunk_age`` (call it periodically)."""
        if self._chunk and time.monotonic() - self._chunk_opened >= self.max_chunk_age:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Write the open chunk and its message indexes, and push them to the OS."""
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        self._chunk = bytearray()
        data = self._compress(raw)
        body = (struct.pack('<QQQI', self._chunk_start, self._chunk_end, len(raw),
                            zlib.crc32(raw)) + _string(self.compression)
                + struct.pack('<Q', len(data)) + data)
        chunk_offset = self._pos
        rec = _record(OP_CHUNK, body)
        self._write(rec)
        index_offsets: List[Tuple[int, int]] = []
        index_start = self._pos
        for cid, entries in self._index.items():
            index_offsets.append((cid, self._pos))
            payload = struct.pack(f'<{len(entries)}Q', *entries)
            self._write(_record(OP_MESSAGE_INDEX, struct.pack('<HI', cid, len(payload))
                                + payload))
        self._index = {}
        offsets = b''.join(struct.pack('<HQ', c, o) for c, o in index_offsets)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQ', self._chunk_start, self._chunk_end, chunk_offset, len(rec))
            + struct.pack('<I', len(offsets)) + offsets
            + struct.pack('<Q', self._pos - index_start) + _string(self.compression)
            + struct.pack('<QQ', len(data), len(raw))))
        self._out.flush()

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Write a metadata record (closes the open chunk first: records stay in order)."""
        self.close_chunk()
        rec = _record(OP_METADATA, _string(name) + _string_map(data))
        self._metadata.append((self._pos, len(rec), name))
        self._write(rec)

    def finish(self) -> None:
        """Write the last chunk, the data end, the summary and the footer."""
        if self._finished:
            return
        self._finished = True
        self.close_chunk()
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


def _compressor(name: str) -> Callable[[bytes], bytes]:
    if name == 'zstd':
        import zstandard
        return zstandard.ZstdCompressor(level=1).compress
    if name == 'lz4':
        import lz4.frame
        return lz4.frame.compress
    if name in ('', 'none'):
        return bytes
    raise ValueError(f"compression must be 'zstd', 'lz4' or '' (none), got {name!r}")
