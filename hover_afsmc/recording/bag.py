"""rosbag2 bags in MCAP: a writer of serialized messages, a reader, and a recovery tool.

A bag is a directory ``<dir>/`` with ``metadata.yaml`` and ``<name>_0.mcap``, the layout
of a Jazzy ``ros2 bag record -s mcap``.  The MCAP has profile ``ros2``, one ``ros2msg``
schema per type (the full definition text), ``cdr`` channels carrying the QoS metadata
rosbag2 writes, zstd-compressed chunks and a summary with statistics.  Messages are
written exactly as they came off the wire: no decode, no re-encode.

If the writer is killed, every chunk already written stays readable:
:func:`recover` rebuilds a complete bag from them, with the counts a recorder kept in the
file (:data:`COUNTS_RECORD`).  With ``max_cache_size`` a writer thread writes the file and
what waits for it is bounded (:class:`BagWriter`).
"""

import io
import os
import pathlib
import struct
from typing import Any, BinaryIO, Dict, Iterable, Iterator, List, Mapping, Optional, Tuple

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
import yaml

from hover_afsmc.core._types import StrPath
from hover_afsmc.recording.mcap_writer import check_cache_size, McapWriter
from hover_afsmc.recording.mcap_writer import OP_CHUNK, OP_MESSAGE, OP_MESSAGE_INDEX
from hover_afsmc.recording.msgdefs import message_definition, type_hash

MCAP_MAGIC = b'\x89MCAP0\r\n'
ROSBAG2_VERSION = 9


class BagError(ValueError):
    """A file is not a readable bag; the message names the file and the problem."""


def qos_yaml(profiles: Optional[Iterable[Mapping[str, Any]]] = None) -> str:
    """Return the ``offered_qos_profiles`` YAML text rosbag2 stores per channel.

    ``profiles`` is a list of mappings (one per publisher, see
    :func:`hover_afsmc.ros.qos.rosbag2_profile`); by default the one profile of this
    package's loop publishers (reliable, volatile, keep last 1000).
    """
    if profiles is None:
        profiles = [default_profile()]
    return dump_yaml(list(profiles)).strip()


def default_profile(reliability: str = 'reliable', durability: str = 'volatile', depth: int = 1000,
                    history: str = 'keep_last') -> Dict[str, Any]:
    """Return one rosbag2 QoS profile mapping with infinite durations."""
    # A fresh mapping each time: shared ones would become YAML anchors.
    def infinite() -> Dict[str, int]:
        return {'sec': 9223372036, 'nsec': 854775807}
    return {'history': history, 'depth': depth, 'reliability': reliability,
            'durability': durability, 'deadline': infinite(), 'lifespan': infinite(),
            'liveliness': 'automatic', 'liveliness_lease_duration': infinite(),
            'avoid_ros_namespace_conventions': False}


class BagWriter:
    """Write serialized ROS 2 messages into a rosbag2 MCAP bag directory.

    Parameters
    ----------
    directory : path
        Created; must not hold a bag already.
    chunk_size : int
        Bytes per chunk before compression.
    max_chunk_age : float
        s: a chunk is closed at least this often, so a SIGKILL loses at most this much
        time of messages (plus what waits for the writer thread).
    compression : str
        ``zstd`` (default), ``lz4`` or ``none``.
    max_cache_size : int
        Bytes: 0 writes the file in the caller's thread; otherwise a writer thread does,
        and the messages waiting for it are kept within this bound: beyond it the newest
        are dropped and counted (:class:`~hover_afsmc.recording.mcap_writer.McapWriter`).

    """

    def __init__(self, directory: StrPath, chunk_size: int = 262144, compression: str = 'zstd',
                 library: str = '', max_chunk_age: float = 0.25,
                 max_cache_size: int = 0) -> None:
        self.directory: pathlib.Path = pathlib.Path(directory)
        check_cache_size(max_cache_size, chunk_size)
        if (self.directory / 'metadata.yaml').exists():
            raise BagError(f'{self.directory}: already holds a bag')
        self.directory.mkdir(parents=True, exist_ok=True)
        self.name: str = self.directory.name
        self.path: pathlib.Path = self.directory / f'{self.name}_0.mcap'
        self._file: BinaryIO = open(self.path, 'wb')
        self._writer = McapWriter(self._file, profile='ros2', library=library or 'hover_afsmc',
                                  chunk_size=chunk_size, max_chunk_age=max_chunk_age,
                                  compression=compression, max_cache_size=max_cache_size)
        self._schemas: Dict[str, int] = {}
        self.topics: Dict[str, Dict[str, Any]] = {}   # topic -> dict(type, channel, count, qos)
        self.count: int = 0
        self.custom_data: Dict[str, str] = {}
        self._finished = False

    def add_topic(self, topic: str, type_name: str, qos: Optional[str] = None) -> int:
        """Register a topic of ROS type ``pkg/msg/Type``; return its channel id.

        ``qos`` is the ``offered_qos_profiles`` YAML text (:func:`qos_yaml`).
        """
        if topic in self.topics:
            return self.topics[topic]['channel']
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, 'ros2msg', message_definition(type_name).encode())
        qos = qos or qos_yaml()
        channel = self._writer.register_channel(
            topic, 'cdr', self._schemas[type_name],
            {'offered_qos_profiles': qos, 'topic_type_hash': type_hash(type_name)})
        self.topics[topic] = {'type': type_name, 'channel': channel, 'count': 0, 'qos': qos}
        return channel

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None, sequence: int = 0) -> bool:
        """Append one serialized message (bytes) to ``topic`` at ``log_time_ns``.

        Return False if it was dropped (the writer's buffer was full; see :meth:`dropped`).
        """
        entry = self.topics[topic]
        if not self._writer.add_message(entry['channel'], log_time_ns, data,
                                        log_time_ns if publish_time_ns is None
                                        else publish_time_ns, sequence):
            return False
        entry['count'] += 1
        self.count += 1
        return True

    def dropped(self, topic: Optional[str] = None) -> int:
        """Return the messages dropped for a full buffer (of ``topic``, or in all)."""
        if topic is None:
            return self._writer.dropped
        entry = self.topics.get(topic)
        return 0 if entry is None else self._writer.dropped_by_channel[entry['channel']]

    def written(self, topic: Optional[str] = None) -> int:
        """Return how many messages are in the file now (of ``topic``, or all)."""
        if topic is None:
            return self._writer.written_count
        entry = self.topics.get(topic)
        return 0 if entry is None else self._writer.written_by_channel[entry['channel']]

    def backlog(self) -> Tuple[int, float]:
        """Return the bytes not yet in the file and the age (s) of the oldest of them."""
        return self._writer.backlog()

    @property
    def pending_bytes(self) -> int:
        """Return the bytes of messages taken and not yet in the file."""
        return self._writer.pending_bytes

    @property
    def max_cache_size(self) -> int:
        """Return the writer's bound on what waits for the disk (bytes; 0: no thread)."""
        return self._writer.max_cache_size

    def slowest(self) -> Tuple[float, float]:
        """Return the longest compression and the longest write of a chunk so far (s)."""
        return self._writer.slowest_compress, self._writer.slowest_write

    @property
    def error(self) -> Optional[BaseException]:
        """Return what stopped the writer thread, or None."""
        return self._writer.error

    def block_when_full(self) -> None:
        """From now on wait for room in a full buffer instead of dropping (when stopping)."""
        self._writer.block_when_full = True

    def flush_all(self) -> None:
        """Write every message taken into the file now (wait for the writer thread)."""
        if not self._finished:
            self._writer.sync()

    def flush(self) -> None:
        """Close the open chunk if it is old enough (call it periodically)."""
        if not self._finished:
            self._writer.tick()

    def add_metadata(self, name: str, data: Mapping[Any, Any]) -> None:
        """Store a MCAP metadata record (string -> string)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def finish(self) -> None:
        """Write the last chunk, the summary, the footer and metadata.yaml.

        An error of the writer thread is raised (as OSError) after the file is closed;
        the file is then cut, and :func:`recover` rebuilds it.
        """
        if self._finished:
            return
        self._finished = True
        info = self.bag_info()
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(
            info['rosbag2_bagfile_information'])})
        try:
            self._writer.finish()
        except OSError:
            self._file.close()
            raise
        except Exception as exc:   # noqa: B902 - the writer thread's error, whatever it is
            self._file.close()
            raise OSError(f'{self.path}: writing failed: {exc!r}') from exc
        self._file.close()
        write_metadata(self.directory, info)

    def bag_info(self) -> Dict[str, Any]:
        """Return the metadata.yaml content for what was written."""
        return make_info([(t, e['type'], e['qos'], e['count']) for t, e in self.topics.items()],
                         self.path.name, self._writer.start_time or 0,
                         self._writer.end_time or 0, self.count, self.custom_data)


def make_info(topics: Iterable[Tuple[str, str, str, int]], file_name: str, first_ns: int,
              last_ns: int, count: int, custom_data: Optional[Mapping[str, str]] = None
              ) -> Dict[str, Any]:
    """Build the rosbag2 (version 9) metadata for one MCAP file."""
    duration = max(0, last_ns - first_ns)
    return {'rosbag2_bagfile_information': {
        'version': ROSBAG2_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': first_ns},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t, 'type': ty, 'serialization_format': 'cdr',
                                'offered_qos_profiles': yaml.safe_load(q),
                                'type_description_hash': type_hash(ty)},
             'message_count': n}
            for t, ty, q, n in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': first_ns},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': dict(custom_data or {}),
        'ros_distro': 'jazzy',
    }}


class _NoAliasDumper(yaml.SafeDumper):
    """A YAML dumper that writes repeated mappings out instead of as anchors."""

    def ignore_aliases(self, data: Any) -> bool:
        """Never alias."""
        return True


def dump_yaml(data: Any) -> str:
    """Dump YAML without anchors and aliases, in insertion order."""
    return yaml.dump(data, Dumper=_NoAliasDumper, sort_keys=False, default_flow_style=False)


def write_metadata(directory: StrPath, info: Mapping[str, Any]) -> None:
    """Write metadata.yaml atomically (a reader never sees half a file)."""
    path = pathlib.Path(directory) / 'metadata.yaml'
    tmp = path.with_suffix('.yaml.tmp')
    tmp.write_text(dump_yaml(info))
    os.replace(tmp, path)


# -- reading ---------------------------------------------------------------------------

def mcap_path(path: StrPath) -> pathlib.Path:
    """Return the MCAP file of a bag directory or the path itself; raise BagError if none."""
    p = pathlib.Path(path)
    if not p.exists():
        raise BagError(f'{p}: no such file or directory')
    if p.is_dir():
        files = sorted(p.glob('*.mcap'))
        if not files:
            raise BagError(f'{p}: a directory without a .mcap file, not a bag')
        return files[0]
    return p


def check_mcap(path: StrPath) -> pathlib.Path:
    """Raise :class:`BagError` unless ``path`` is a complete MCAP file of profile ros2."""
    path = mcap_path(path)
    size = path.stat().st_size
    if size == 0:
        raise BagError(f'{path}: empty file')
    with open(path, 'rb') as fh:
        head = fh.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise BagError(f'{path}: not an MCAP file (no MCAP magic at the start)')
        fh.seek(max(0, size - len(MCAP_MAGIC)))
        tail = fh.read()
    if tail != MCAP_MAGIC:
        raise BagError(f'{path}: truncated (no MCAP footer); the recorder was probably '
                       f'killed. Run bag_recover {path.parent if path.parent.name else path} '
                       'to rebuild it from its complete chunks')
    try:
        with open(path, 'rb') as fh:
            reader = make_reader(fh)
            header = reader.get_header()
            summary = reader.get_summary()
    except (McapError, struct.error, ValueError, EOFError) as exc:
        raise BagError(f'{path}: corrupt MCAP: {exc}') from None
    if header.profile != 'ros2':
        raise BagError(f'{path}: MCAP profile is {header.profile!r}, not ros2: not a ROS 2 bag')
    if summary is None:
        raise BagError(f'{path}: MCAP without a summary')
    for ch in summary.channels.values():
        if ch.schema_id not in summary.schemas:
            raise BagError(f'{path}: channel {ch.topic} has no schema: not a ROS 2 bag')
    return path


def bag_topics(path: StrPath) -> Dict[str, Tuple[str, int]]:
    """Return {topic: (type, message count)} of a complete bag."""
    path = check_mcap(path)
    with open(path, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None      # check_mcap refused a bag without one
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    return {ch.topic: (summary.schemas[ch.schema_id].name, counts.get(cid, 0))
            for cid, ch in summary.channels.items()}


def read_raw(path: StrPath, topics: Optional[Iterable[str]] = None, ordered: bool = True
             ) -> Iterator[Tuple[str, str, int, bytes]]:
    """Yield (topic, type name, log_time_ns, data bytes) in log-time order.

    ``ordered=False``: in the file's order, without merging the chunks by log time (a
    third of the reading's cost), for a reader that orders what it needs itself.
    """
    path = check_mcap(path)
    with open(path, 'rb') as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages(
                topics=list(topics) if topics else None, log_time_order=ordered):
            assert schema is not None   # check_mcap refused a channel without one
            yield channel.topic, schema.name, message.log_time, message.data


def read_by_topic(path: StrPath, topics: Iterable[str]
                  ) -> Dict[str, Tuple[List[int], List[bytes]]]:
    """Return {topic: (log times in ns, data bytes)} of ``topics``, each in the file's order.

    Where every chunk has its message indexes (as this package's recorder and rosbag2's
    MCAP writer write them), only the indexed messages of ``topics`` are cut out of each
    decompressed chunk; elsewhere, or if the counts disagree with the file's statistics,
    :func:`read_raw` reads the file.
    """
    path = check_mcap(path)
    wanted = set(topics)
    if not wanted:
        return {}
    out: Dict[str, Tuple[List[int], List[bytes]]] = {t: ([], []) for t in wanted}
    try:
        with open(path, 'rb') as fh:
            if _read_indexed(fh, wanted, out):
                return out
    except Exception:   # noqa: B902 - any file the fast path cannot follow: the reader's say
        pass
    out = {t: ([], []) for t in wanted}
    for topic, _, log_ns, data in read_raw(path, wanted, ordered=False):
        out[topic][0].append(log_ns)
        out[topic][1].append(data)
    return out


def _read_indexed(fh: BinaryIO, wanted: Iterable[str],
                  out: Dict[str, Tuple[List[int], List[bytes]]]) -> bool:
    """Fill ``out`` through the chunk and message indexes; False where they do not cover it."""
    summary = make_reader(fh).get_summary()
    if summary is None or not summary.chunk_indexes or summary.statistics is None:
        return False
    channels = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in wanted}
    counts = summary.statistics.channel_message_counts
    if sum(counts.get(c, 0) for c in channels) and any(
            not ci.message_index_offsets for ci in summary.chunk_indexes):
        return False
    message = struct.Struct('<QHIQ')     # a message record's length, channel, sequence, time
    for ci in summary.chunk_indexes:
        mine = [c for c in channels if c in ci.message_index_offsets]
        if not mine:
            continue
        fh.seek(ci.chunk_start_offset)
        raw = fh.read(ci.chunk_length)
        if raw[0] != OP_CHUNK:
            return False
        at = 1 + 8 + 8 + 8
        size = struct.unpack_from('<Q', raw, at)[0]
        at += 8 + 4
        n = struct.unpack_from('<I', raw, at)[0]
        compression = raw[at + 4:at + 4 + n].decode()
        at += 4 + n
        length = struct.unpack_from('<Q', raw, at)[0]
        records = _decompress(compression, raw[at + 8:at + 8 + length], size)
        for cid in mine:
            fh.seek(ci.message_index_offsets[cid])
            head = fh.read(1 + 8 + 2 + 4)
            if head[0] != OP_MESSAGE_INDEX:
                return False
            entries = struct.unpack_from('<I', head, 11)[0]
            pairs = struct.unpack(f'<{entries // 8}Q', fh.read(entries))
            logs, datas = out[channels[cid]]
            for k in range(0, len(pairs), 2):
                off = pairs[k + 1]
                # The record the entry points at is this channel's message of that time.
                size, channel, _, log_ns = message.unpack_from(records, off + 1)
                if records[off] != OP_MESSAGE or channel != cid or log_ns != pairs[k]:
                    return False
                end = off + 9 + size
                if end > len(records):
                    return False
                logs.append(pairs[k])
                datas.append(records[off + 31:end])
    return all(len(out[channels[c]][0]) == counts.get(c, 0) for c in channels)


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """Return a chunk's records, decompressed by the chunk's own codec."""
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard  # cost: only the codec of the file's compression
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame  # cost: only the codec of the file's compression
        return lz4.frame.decompress(data)
    raise ValueError(f'unknown chunk compression {compression!r}')


def bag_info(directory: StrPath) -> Dict[str, Any]:
    """Return ``rosbag2_bagfile_information`` of a bag's metadata.yaml (a dict)."""
    text = (pathlib.Path(directory) / 'metadata.yaml').read_text()
    return yaml.safe_load(text)['rosbag2_bagfile_information']


def read_metadata(path: StrPath) -> Dict[str, Dict[str, str]]:
    """Return the MCAP metadata records of a bag as {name: {key: value}}."""
    path = check_mcap(path)
    with open(path, 'rb') as fh:
        return {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}


#: Name of the metadata records in which a recorder keeps its counts while it runs (see
#: :func:`recover`): what a SIGKILL would otherwise take with it.
COUNTS_RECORD = 'hover_afsmc_recorder_counts'
#: What a recovered bag cannot tell (its custom_data ``not_known``).
NOT_KNOWN = ('what the recorder received after its last complete chunk (lost with the '
             'process), and drops or gaps after counted_until_ns')


def recover(path: StrPath, out_dir: Optional[StrPath] = None) -> Tuple[pathlib.Path, int]:
    """Rebuild a complete bag from the complete chunks of a truncated MCAP.

    The recovered bag's custom_data says what it holds: ``written_messages`` and
    ``written_states`` (readable), and the recorder's own counts of dropped and missing
    states as of its newest :data:`COUNTS_RECORD` in the file (none: nothing dropped or
    missing by then), and what cannot be known (``not_known``).

    Parameters
    ----------
    path : path
        A bag directory or its ``.mcap``.
    out_dir : path, optional
        Directory of the recovered bag (default ``<bag>_recovered`` beside it).

    Returns
    -------
    (pathlib.Path, int)
        The recovered bag directory and the number of messages saved.

    """
    src = mcap_path(path)
    raw = src.read_bytes()
    if not raw.startswith(MCAP_MAGIC):
        raise BagError(f'{src}: not an MCAP file (no MCAP magic at the start)')
    out = pathlib.Path(out_dir) if out_dir else src.parent.with_name(
        f'{src.parent.name}_recovered')
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    messages: List[Message] = []
    metadata: List[Any] = []   # mcap.records.Metadata, matched by name below
    stream = StreamReader(io.BytesIO(raw), skip_magic=False, emit_chunks=False)
    try:
        for record in stream.records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                messages.append(record)
            elif type(record).__name__ == 'Metadata':
                metadata.append(record)
    except Exception:   # noqa: B902 - the cut tail fails to parse in many ways (struct,
        pass            # EOF, zstd): everything read before it is complete and kept.
    writer = BagWriter(out)
    by_topic: Dict[int, str] = {}
    for cid, ch in channels.items():
        schema = schemas.get(ch.schema_id)
        if schema is None:
            continue
        qos = ch.metadata.get('offered_qos_profiles')
        writer.add_topic(ch.topic, schema.name, qos)
        by_topic[cid] = ch.topic
    counts: Dict[str, str] = {}
    for m in metadata:
        if m.name == COUNTS_RECORD:
            counts = dict(m.metadata)         # the newest wins
        elif m.name != 'rosbag2':
            writer.add_metadata(m.name, m.metadata)
    messages.sort(key=lambda m: m.log_time)
    for m in messages:
        if m.channel_id in by_topic:
            writer.write(by_topic[m.channel_id], m.data, m.log_time, m.publish_time, m.sequence)
    writer.custom_data.update(recovered_counts(writer, counts))
    writer.custom_data['recovered_from'] = str(src)
    writer.finish()
    return out, len(messages)


def recovered_counts(writer: BagWriter, counts: Mapping[str, str]) -> Dict[str, str]:
    """Return the counts a recovered bag can give (its custom_data), from what it holds.

    ``counts`` is the recorder's newest :data:`COUNTS_RECORD` ({} if none).
    """
    state_topic = counts.get('state_topic') or next(
        (t for t, e in writer.topics.items()
         if t.endswith('/state') and e['type'] == 'sensor_msgs/msg/JointState'), '')
    written = writer.topics[state_topic]['count'] if state_topic in writer.topics else 0
    dropped = int(counts.get('dropped_states', 0))
    out = {'written_messages': str(writer.count), 'written_states': str(written),
           'dropped_messages': counts.get('dropped_messages', '0'),
           'dropped_states': str(dropped), 'received_states': str(written + dropped),
           'missing_states': counts.get('missing_states', '0'),
           'repeated_messages_dropped': counts.get('repeated_messages_dropped', '0'),
           'counted_until_ns': counts.get('counted_until_ns', '0'), 'not_known': NOT_KNOWN}
    if state_topic:
        out['state_topic'] = state_topic
    return out
