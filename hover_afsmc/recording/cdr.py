"""Hand-written CDR for the loop's hot-path messages: sensor_msgs/JointState and Clock.

Why: at 1 kHz, rclpy's conversion of a JointState between Python objects and C structs
(three name strings, three lists) was the largest single cost of the plant and
controller nodes (``bench/bench_realtime.py``, profiled with py-spy).  The loop nodes
therefore publish bytes serialized here (``Publisher.publish(bytes)``, rclpy's raw
publish) and take raw subscriptions, decoding only what they use.

The bytes are the standard XCDR1 encoding that Fast DDS and rosbag2 use: a 4-byte
encapsulation header (plain CDR, little-endian here), then the fields with every
primitive aligned to its size relative to the end of that header.  Padding is zero (Fast
CDR leaves it uninitialised).  ``test/test_cdr.py`` checks both directions against
``rclpy.serialization`` and rosbags.  No rclpy import: this module is plain Python and
NumPy.
"""

import struct
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

#: Message bytes as rclpy hands them over (bytes) or as a buffer holds them.
BytesLike = Union[bytes, bytearray, memoryview]
#: A decoded JointState: stamp (ns), position, velocity, effort (float64 arrays).
JointStateTuple = Tuple[int, npt.NDArray[np.float64], npt.NDArray[np.float64],
                        npt.NDArray[np.float64]]

#: Plain CDR, little-endian: the encapsulation header this module writes.
CDR_LE = b'\x00\x01\x00\x00'
_ENDIAN = {0: '>', 1: '<'}     # encapsulation kind byte -> struct byte order


class CdrError(ValueError):
    """Bytes that are not the expected message (truncated, wrong encapsulation)."""


def _byte_order(data: BytesLike, what: str) -> str:
    """Struct byte order of plain-CDR ``data``; CdrError if it is not (or too short)."""
    if len(data) < 12 or data[0] != 0 or data[1] not in _ENDIAN:
        raise CdrError(f'not a plain-CDR {what} (bad encapsulation header or too short)')
    return _ENDIAN[data[1]]


def _align(off: int, n: int) -> int:
    return (off + n - 1) // n * n


def _string(text: str) -> bytes:
    raw = text.encode('utf-8') + b'\x00'
    return struct.pack('<I', len(raw)) + raw


class JointStateWriter:
    """Serialize sensor_msgs/JointState with fixed names and frame, n values per array.

    The constant part (names, frame_id, sequence lengths) is laid out once; each
    :meth:`serialize` writes the stamp and 3 x n float64 into a preallocated buffer.

    Parameters
    ----------
    names : sequence of str
        ``name`` of every message (length n).
    frame_id : str
        ``header.frame_id``.
    with_position : bool
        False: ``position`` is empty (rotor topics carry velocity and effort only).
    """

    def __init__(self, names: Sequence[str], frame_id: str = '',
                 with_position: bool = True) -> None:
        self.n = n = len(names)
        body = bytearray(struct.pack('<iI', 0, 0) + _string(frame_id))
        body += b'\x00' * (_align(len(body), 4) - len(body))
        body += struct.pack('<I', n)
        for name in names:
            body += b'\x00' * (_align(len(body), 4) - len(body))
            body += _string(name)
        self._layout: list = []                  # (offset, count) of each array
        for i in range(3):                       # position, velocity, effort
            count = n if i or with_position else 0
            body += b'\x00' * (_align(len(body), 4) - len(body))
            body += struct.pack('<I', count)
            if count:
                body += b'\x00' * (_align(len(body), 8) - len(body))
            self._layout.append((len(body) + 4, count))
            body += b'\x00' * (8 * count)
        self._buf = bytearray(CDR_LE) + body
        self._arrays = [np.frombuffer(self._buf, dtype='<f8', count=c, offset=o)
                        for o, c in self._layout]
        self._stamp = struct.Struct('<iI')

    def serialize(self, stamp_ns: int, position: Optional[npt.ArrayLike],
                  velocity: npt.ArrayLike, effort: npt.ArrayLike) -> bytes:
        """Return the message bytes.

        Parameters
        ----------
        stamp_ns : int
            ``header.stamp`` in ns (>= 0).
        position, velocity, effort : array_like, shape (n,)
            The three arrays (float64); ``position`` is ignored without ``with_position``.

        Returns
        -------
        bytes
        """
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self._stamp.pack_into(self._buf, 4, sec, nanosec)
        pos, vel, eff = self._arrays
        if pos.size:
            pos[:] = position
        vel[:] = velocity
        eff[:] = effort
        return bytes(self._buf)


#: Layouts seen, by message length: the bytes between the stamp and the first array (the
#: frame id, the names, the first count) and the (offset, count) of each array.  The loop's
#: messages keep one layout, so after the first one a message is checked and sliced.
_Layout = Tuple[int, bytes, Tuple[Tuple[int, bytes, int, int], ...]]
#: A remembered layout and how to read its arrays in one unpack: the Struct of every
#: double from the first array's start (the counts between them skipped), that start, and
#: where each array's values end in what it unpacks.
_Known = Tuple[int, bytes, Tuple[Tuple[int, bytes, int, int], ...], struct.Struct, int,
               Tuple[int, int, int]]
_LAYOUTS: Dict[int, _Known] = {}
_STAMP = struct.Struct('<iI')


def read_joint_state(data: BytesLike) -> JointStateTuple:
    """Decode sensor_msgs/JointState bytes: the stamp and the three arrays.

    Accepts either byte order, any frame_id and names, and trailing padding (Fast CDR
    sizes its buffer generously).

    Parameters
    ----------
    data : bytes
        A serialized message (encapsulation header included).

    Returns
    -------
    stamp_ns : int
        ``header.stamp`` in ns.
    position, velocity, effort : ndarray, shape (len,)
        Float64 copies of the bytes (three parts of one new array).

    Raises
    ------
    CdrError
        If the bytes are truncated or not plain CDR.
    """
    layout = _LAYOUTS.get(len(data))
    if layout is not None and data[:4] == CDR_LE and data[12:layout[0]] == layout[1]:
        counts_ok = True
        for count_at, count_bytes, _, _ in layout[2]:
            if data[count_at:count_at + 4] != count_bytes:
                counts_ok = False
                break
        if counts_ok:
            sec, nanosec = _STAMP.unpack_from(data, 4)
            # One unpack and one array, cut in three: a third of three frombuffer copies.
            _, _, _, doubles, start, (a, b, c) = layout
            values = np.array(doubles.unpack_from(data, start), dtype=np.float64)
            return sec * 1_000_000_000 + nanosec, values[:a], values[a:b], values[b:c]
    out = _read_joint_state(data)
    if data[:4] == CDR_LE:
        _remember_layout(data)
    return out


def _remember_layout(data: BytesLike) -> None:
    """Note where the arrays of this (little-endian) message lie, for the next one."""
    layout = _layout_of(data)
    if layout is None or len(_LAYOUTS) >= 64:
        return
    fmt, start, pos = '<', 0, -1
    ends: List[int] = []
    for _, _, at, n in layout[2]:
        if n:
            if pos < 0:
                start = at
            elif at > pos:
                fmt += f'{at - pos}x'
            fmt += f'{n}d'
            pos = at + 8 * n
        ends.append((ends[-1] if ends else 0) + n)
    _LAYOUTS[len(data)] = layout + (struct.Struct(fmt), start, (ends[0], ends[1], ends[2]))


def _layout_of(data: BytesLike) -> Optional[_Layout]:
    """Return where the arrays of a little-endian message lie; None if it is cut short."""
    try:
        off = 4 + 8
        off += 4 + struct.unpack_from('<I', data, off)[0]          # frame_id
        off = _align(off - 4, 4) + 4
        count = struct.unpack_from('<I', data, off)[0]
        off += 4
        for _ in range(count):
            off = _align(off - 4, 4) + 4
            off += 4 + struct.unpack_from('<I', data, off)[0]
        header_end = _align(off - 4, 4) + 4
        arrays = []
        for _ in range(3):
            off = _align(off - 4, 4) + 4
            count_at = off
            n = struct.unpack_from('<I', data, off)[0]
            off += 4
            if n:
                off = _align(off - 4, 8) + 4
            arrays.append((count_at, bytes(data[count_at:count_at + 4]), off, n))
            off += 8 * n
    except struct.error:
        return None
    if off > len(data) or header_end > len(data):
        return None
    return header_end, bytes(data[12:header_end]), tuple(arrays)


#: Many decoded JointStates: stamps (ns), shape (m,), and position, velocity, effort,
#: shape (m, n) each.
JointStateRows = Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64],
                       npt.NDArray[np.float64], npt.NDArray[np.float64]]


def read_joint_states(datas: Sequence[BytesLike]) -> JointStateRows:
    """Decode many sensor_msgs/JointState messages at once, as :func:`read_joint_state` would.

    The messages of one topic of a bag share one layout (the writer's names and frame), so
    those of each length are checked against the first one's constant bytes as a block and
    sliced as arrays; any other message is decoded alone.

    Parameters
    ----------
    datas : sequence of bytes
        Serialized messages (encapsulation headers included).

    Returns
    -------
    stamps : ndarray of int64, shape (m,)
        ``header.stamp`` in ns.
    position, velocity, effort : ndarray of float64, shape (m, n_p), (m, n_v), (m, n_e)

    Raises
    ------
    CdrError
        If a message is truncated or not plain CDR, or the messages' arrays differ in
        length.
    """
    m = len(datas)
    stamps = np.empty(m, dtype=np.int64)
    arrays: list = [None, None, None]
    groups: Dict[int, list] = {}
    for i, data in enumerate(datas):
        groups.setdefault(len(data), []).append(i)

    def put(rows: npt.NDArray[np.intp], values: Sequence[npt.NDArray[np.float64]]) -> None:
        for j, v in enumerate(values):
            if arrays[j] is None:
                arrays[j] = np.empty((m, v.shape[1]))
            elif arrays[j].shape[1] != v.shape[1]:
                raise CdrError('JointState messages whose arrays differ in length')
            arrays[j][rows] = v

    for size, idx in groups.items():
        first = datas[idx[0]]
        layout = _layout_of(first) if bytes(first[:4]) == CDR_LE else None
        rows = np.asarray(idx, dtype=np.intp)
        alone = rows
        if layout is not None:
            block = np.frombuffer(b''.join(datas[i] for i in idx), dtype=np.uint8)
            block = block.reshape(len(idx), size)
            header_end, _, fields = layout
            fixed = np.r_[0:4, 12:header_end,
                          np.concatenate([np.arange(c, c + 4) for c, _, _, _ in fields])]
            same = (block[:, fixed] == block[0, fixed]).all(axis=1)
            alone = rows[~same]
            kept = block[same]
            sec = kept[:, 4:8].copy().view('<i4')[:, 0].astype(np.int64)
            nanosec = kept[:, 8:12].copy().view('<u4')[:, 0].astype(np.int64)
            stamps[rows[same]] = sec * 1_000_000_000 + nanosec
            put(rows[same], [kept[:, at:at + 8 * n].copy().view('<f8').astype(np.float64)
                             for _, _, at, n in fields])
        for i in alone:
            stamp, *values = _read_joint_state(datas[i])
            stamps[i] = stamp
            put(np.array([i]), [v[None, :] for v in values])
    if m == 0:
        return stamps, np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0))
    return stamps, arrays[0], arrays[1], arrays[2]


def _read_joint_state(data: BytesLike) -> JointStateTuple:
    """Decode any JointState (either byte order, any layout): the slow path of the reader."""
    end = _byte_order(data, 'message')
    mv = memoryview(data)[4:]
    size = len(mv)
    u32 = struct.Struct(end + 'I')
    try:
        sec, nanosec = struct.unpack_from(end + 'iI', mv, 0)
        off = 8
        off += 4 + u32.unpack_from(mv, off)[0]              # frame_id
        off = _align(off, 4)
        count = u32.unpack_from(mv, off)[0]
        off += 4
        for _ in range(count):                               # names
            off = _align(off, 4)
            off += 4 + u32.unpack_from(mv, off)[0]
        arrays = []
        dtype = np.dtype(end + 'f8')
        for _ in range(3):
            off = _align(off, 4)
            n = u32.unpack_from(mv, off)[0]
            off += 4
            if n:
                off = _align(off, 8)
                if off + 8 * n > size:
                    raise CdrError('truncated JointState array')
                arrays.append(np.frombuffer(mv, dtype=dtype, count=n, offset=off)
                              .astype(np.float64))
                off += 8 * n
            else:
                arrays.append(np.zeros(0))
    except struct.error as exc:
        raise CdrError(f'truncated JointState: {exc}') from None
    if off > size:
        raise CdrError('truncated JointState')
    return sec * 1_000_000_000 + nanosec, arrays[0], arrays[1], arrays[2]


def try_read_joint_state(data: BytesLike) -> Optional[JointStateTuple]:
    """:func:`read_joint_state`, or None for bytes it refuses (a node counts and drops them)."""
    try:
        return read_joint_state(data)
    except CdrError:
        return None


class ClockWriter:
    """Serialize rosgraph_msgs/Clock into a preallocated buffer."""

    def __init__(self) -> None:
        self._buf = bytearray(CDR_LE + b'\x00' * 8)
        self._stamp = struct.Struct('<iI')

    def serialize(self, stamp_ns: int) -> bytes:
        """Return the bytes of a Clock at ``stamp_ns`` (int ns >= 0)."""
        self._stamp.pack_into(self._buf, 4, *divmod(int(stamp_ns), 1_000_000_000))
        return bytes(self._buf)


def read_clock(data: BytesLike) -> int:
    """Decode rosgraph_msgs/Clock (or any message that starts with a Time) to ns.

    Raises
    ------
    CdrError
        If the bytes are too short or not plain CDR.
    """
    sec, nanosec = struct.unpack_from(_byte_order(data, 'Clock') + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec
