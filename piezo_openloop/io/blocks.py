"""Blocks of samples per message: trajectory_msgs/msg/JointTrajectory CDR, numpy only.

With ``samples_per_message`` B > 1 every chain topic carries B consecutive samples per
message as a standard ``trajectory_msgs/msg/JointTrajectory`` (docs/interfaces.md
"Sample messages"):

- ``header.stamp``: the stamp of the block's first sample (int ns, t_start + offset_k);
- ``joint_names``: the channel names (one per channel, as JointState ``name``);
- ``points[j]``: sample j of the block; ``time_from_start`` = stamp_j - stamp_0 exactly
  (builtin_interfaces/Duration, whole ns), the value in ``positions`` (m) or ``effort``
  (V), one entry per channel, ``velocities`` optional (m/s), the others empty.

So every sample's exact stamp is header.stamp + time_from_start.  The nodes publish and
take the serialised bytes (no per-point Python message objects): :func:`encode_block`
writes them into a cached template with numpy, :func:`decode_block` reads them back and
falls back to rosbags for any message of another shape (big endian, ragged points).
Each template is checked once (:func:`use_layout_check`): by default it must be
rosbags' own serialisation of the same message, byte for byte; the ROS nodes check it
with rclpy's deserialiser instead (nodes/blocks.py: rclpy is loaded there already, and
rosbags' type store would cost each node about 0.4 s of CPU at start-up).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from piezo_openloop.errors import RunDataError
from piezo_openloop.signals import JOINT_TRAJECTORY_MSGTYPE

NS_PER_S = 1_000_000_000
_HEADER = 4
# JointState field (signals.py) -> JointTrajectoryPoint field; in the point's order
POINT_FIELDS: dict[str, str] = {
    "position": "positions",
    "velocity": "velocities",
    "acceleration": "accelerations",
    "effort": "effort",
}
_POINT_ORDER = ("position", "velocity", "acceleration", "effort")


@dataclass(frozen=True)
class BlockLayout:
    """Byte layout of one JointTrajectory shape: ``template`` (uint8, zeros in stamp,
    durations and values), ``values[field]`` (n_points, 8 * n_channels) byte indices,
    ``durations`` (n_points, 8) byte indices, ``counts`` the sequence-length words
    (index, expected value) that identify the shape."""

    names: tuple[str, ...]
    fields: tuple[str, ...]
    n_points: int
    template: np.ndarray
    values: dict[str, np.ndarray]
    durations: np.ndarray
    count_words: np.ndarray
    # When the points repeat with a period of k = 1 or 2 points (alignment padding
    # alternates with the offset mod 8): (k, byte index of point 0, length of k points,
    # then per point q < k: {field: value offset}, duration offset, count-word
    # offsets), so that the points are strided views of the message (no gathers).
    periodic: tuple | None = None

    @property
    def size(self) -> int:
        return int(self.template.size)


class _Buffer:
    def __init__(self) -> None:
        self.data = bytearray(b"\x00\x01\x00\x00")  # CDR little endian

    def align(self, n: int) -> None:
        self.data.extend(b"\x00" * ((-(len(self.data) - _HEADER)) % n))

    def u32(self, value: int) -> int:
        self.align(4)
        at = len(self.data)
        self.data.extend(struct.pack("<I", value))
        return at

    def string(self, text: str) -> None:
        raw = text.encode("utf-8") + b"\x00"
        self.u32(len(raw))
        self.data.extend(raw)

    def reserve(self, n: int) -> int:
        at = len(self.data)
        self.data.extend(b"\x00" * n)
        return at


@lru_cache(maxsize=64)
def block_layout(
    names: tuple[str, ...], fields: tuple[str, ...], n_points: int, frame_id: str = ""
) -> BlockLayout:
    """The layout of a JointTrajectory with ``n_points`` points whose ``fields``
    (JointState names: position, velocity, effort) hold one float64 per name."""
    unknown = set(fields) - set(POINT_FIELDS)
    if unknown:
        raise ValueError(f"fields: {sorted(unknown)} not in {list(POINT_FIELDS)}")
    if n_points < 1:
        raise ValueError("n_points: a block has at least one sample")
    n = len(names)
    buf = _Buffer()
    buf.reserve(8)  # header.stamp: int32 sec, uint32 nanosec
    buf.string(frame_id)
    buf.u32(n)
    for name in names:
        buf.string(name)
    count_words = [(buf.u32(n_points), n_points)]
    starts: dict[str, list[int]] = {f: [] for f in fields}
    durations = []
    for _ in range(n_points):
        for f in _POINT_ORDER:
            count = n if f in fields else 0
            count_words.append((buf.u32(count), count))
            if count:
                buf.align(8)
                starts[f].append(buf.reserve(8 * n))
        buf.align(4)
        durations.append(buf.reserve(8))
    span = np.arange(8 * n)
    periodic = _periodic(
        {f: np.asarray(v) for f, v in starts.items()},
        np.asarray(durations),
        np.asarray([w for w, _ in count_words[1:]]).reshape(n_points, len(_POINT_ORDER)),
        len(buf.data),
    )
    layout = BlockLayout(
        names=names,
        fields=fields,
        n_points=n_points,
        template=np.frombuffer(bytes(buf.data), dtype=np.uint8).copy(),
        values={f: np.asarray(s)[:, None] + span for f, s in starts.items()},
        durations=np.asarray(durations)[:, None] + np.arange(8),
        count_words=np.asarray(count_words, dtype=np.int64),
        periodic=periodic,
    )
    _CHECK[0](layout.template.tobytes(), names, fields, n_points, frame_id)
    return layout


def _periodic(
    starts: dict[str, np.ndarray], durations: np.ndarray, counts: np.ndarray, size: int
) -> tuple | None:
    """The points' common byte layout with a period of 1 or 2 points, if the message
    ends with the last point (see ``BlockLayout.periodic``); else None."""
    n_points = len(counts)
    for k in (1, 2):
        if n_points % k or n_points < 2 * k:
            continue
        p0 = int(counts[0, 0])
        unit = int(counts[k, 0] - p0)
        if p0 + unit * (n_points // k) != size:
            continue
        columns = [durations, *counts.T, *starts.values()]
        if any(np.any(np.diff(c[q::k]) != unit) for c in columns for q in range(k)):
            continue
        per_point = tuple(
            (
                {f: int(v[q]) - p0 for f, v in starts.items()},
                int(durations[q]) - p0,
                tuple(int(c) - p0 for c in counts[q]),
            )
            for q in range(k)
        )
        return (k, p0, unit, per_point)
    return None


def _units(buf: np.ndarray, layout: BlockLayout) -> np.ndarray:
    """(n_points / k, length of k points) view of a periodic layout's points."""
    k, p0, unit, _ = layout.periodic  # type: ignore[misc]
    return buf[p0 : p0 + unit * (layout.n_points // k)].reshape(-1, unit)


def _gather(units: np.ndarray, layout: BlockLayout, offset_of, width: int) -> np.ndarray:
    """(n_points, width) bytes at each point's ``offset_of(q)`` (q: point in the period)."""
    k, per_point = layout.periodic[0], layout.periodic[3]  # type: ignore[index]
    out = np.empty((layout.n_points, width), dtype=np.uint8)
    for q in range(k):
        at = offset_of(per_point[q])
        out[q::k] = units[:, at : at + width]
    return out


def _scatter(units: np.ndarray, layout: BlockLayout, offset_of, data: np.ndarray) -> None:
    k, per_point = layout.periodic[0], layout.periodic[3]  # type: ignore[index]
    width = data.shape[1]
    for q in range(k):
        at = offset_of(per_point[q])
        units[:, at : at + width] = data[q::k]


#: (template, names, fields, n_points, frame_id) -> None: raises RuntimeError unless the
#: CDR bytes ``template`` are the JointTrajectory with zero stamps, durations and values,
#: one float64 per name in each of ``fields`` per point
LayoutCheck = Callable[[bytes, tuple[str, ...], tuple[str, ...], int, str], None]


def rosbags_reference(
    names: tuple[str, ...], fields: tuple[str, ...], n_points: int, frame_id: str
) -> bytes:
    """rosbags' serialisation of the zero JointTrajectory of a layout."""
    from .runinfo import typestore

    store = typestore()
    types = store.types
    zero = np.zeros(len(names))
    empty = np.zeros(0)
    points = [
        types["trajectory_msgs/msg/JointTrajectoryPoint"](
            **{POINT_FIELDS[f]: zero if f in fields else empty for f in _POINT_ORDER},
            time_from_start=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        )
        for _ in range(n_points)
    ]
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=frame_id
    )
    msg = types[JOINT_TRAJECTORY_MSGTYPE](header=header, joint_names=list(names), points=points)
    return bytes(store.serialize_cdr(msg, JOINT_TRAJECTORY_MSGTYPE, little_endian=True))


def rosbags_check(
    template: bytes, names: tuple[str, ...], fields: tuple[str, ...], n_points: int, frame_id: str
) -> None:
    """The default :data:`LayoutCheck`: ``template`` is :func:`rosbags_reference`."""
    if template != rosbags_reference(names, fields, n_points, frame_id):
        raise RuntimeError("JointTrajectory block layout differs from rosbags' serialisation")


_CHECK: list[LayoutCheck] = [rosbags_check]


def use_layout_check(check: LayoutCheck) -> None:
    """Check the layouts made from now on with ``check`` (a ROS node: rclpy's
    deserialiser, nodes/blocks.py) instead of :func:`rosbags_check`."""
    _CHECK[0] = check


def encode_block(
    stamps_ns: Sequence[int] | np.ndarray,
    names: Sequence[str],
    values: Mapping[str, np.ndarray],
) -> bytes:
    """Samples k = 0..B-1 (stamps int ns, increasing) -> one JointTrajectory (CDR bytes).

    ``values`` maps a JointState field name (``position``, ``velocity``, ``effort``) to a
    (B, n_channels) array (a (B,) array for one channel)."""
    stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    b = stamps.size
    layout = block_layout(tuple(names), tuple(values), b)
    out = layout.template.copy()
    t0 = int(stamps[0])
    if not 0 <= t0 < 2**31 * NS_PER_S:
        raise ValueError(f"stamp {t0} ns outside builtin_interfaces/Time (0 .. 2**31 s)")
    sec, nanosec = divmod(t0, NS_PER_S)
    out[4:12] = np.frombuffer(struct.pack("<iI", sec, nanosec), dtype=np.uint8)
    rel = stamps - t0
    if b > 1 and not (np.diff(rel) > 0).all():
        raise ValueError("stamps_ns: a block's stamps must increase")
    dur = np.empty((b, 2), dtype="<u4")
    dur[:, 0] = (rel // NS_PER_S).astype("<i4").view("<u4")
    dur[:, 1] = rel % NS_PER_S
    n = len(layout.names)
    raw_values = {
        f: np.ascontiguousarray(np.asarray(values[f], dtype="<f8").reshape(b, n))
        .view(np.uint8)
        .reshape(b, 8 * n)
        for f in layout.values
    }
    if layout.periodic is not None:
        units = _units(out, layout)
        _scatter(units, layout, lambda pp: pp[1], dur.view(np.uint8).reshape(b, 8))
        for f, v in raw_values.items():
            _scatter(units, layout, lambda pp, f=f: pp[0][f], v)
        return out.tobytes()
    out[layout.durations] = dur.view(np.uint8).reshape(b, 8)
    for f, idx in layout.values.items():
        out[idx] = raw_values[f]
    return out.tobytes()


def _read_prefix(raw: bytes) -> tuple[int, str, list[str], int, int]:
    """(stamp ns, frame_id, joint names, number of points, offset after it)."""

    def u32(pos: int) -> tuple[int, int]:
        pos += (-(pos - _HEADER)) % 4
        return struct.unpack_from("<I", raw, pos)[0], pos + 4

    def string(pos: int) -> tuple[str, int]:
        size, pos = u32(pos)
        return raw[pos : pos + size - 1].decode("utf-8"), pos + size

    sec, nanosec = struct.unpack_from("<iI", raw, 4)
    frame_id, pos = string(12)
    count, pos = u32(pos)
    names = []
    for _ in range(count):
        name, pos = string(pos)
        names.append(name)
    n_points, pos = u32(pos)
    return sec * NS_PER_S + nanosec, frame_id, names, n_points, pos


def _first_point_fields(raw: bytes, pos: int, n: int) -> tuple[str, ...] | None:
    """Fields of the first point holding n values; None if a field has another length."""
    fields = []
    for f in _POINT_ORDER:
        pos += (-(pos - _HEADER)) % 4
        (count,) = struct.unpack_from("<I", raw, pos)
        pos += 4
        if count == n and n:
            fields.append(f)
            pos += (-(pos - _HEADER)) % 8 + 8 * n
        elif count:
            return None
    return tuple(fields)


def decode_block(raw: bytes | memoryview) -> tuple[np.ndarray, list[str], dict[str, np.ndarray]]:
    """One JointTrajectory (CDR bytes) -> (stamps int64 ns (B,), joint names,
    {JointState field: (B, n) float64}) for the fields that hold a value per joint."""
    raw = bytes(raw)
    if len(raw) >= _HEADER + 12 and raw[1] == 1:
        try:
            t0, frame_id, names, n_points, pos = _read_prefix(raw)
            fields = _first_point_fields(raw, pos, len(names)) if n_points else None
        except (struct.error, UnicodeDecodeError):
            fields = None
        if fields is not None:
            layout = block_layout(tuple(names), fields, n_points, frame_id)
            buf = np.frombuffer(raw, dtype=np.uint8)
            if buf.size == layout.size and _counts_match(buf, layout):
                return _unpack(buf, layout, t0)
    return _decode_with_rosbags(raw)


def _counts_match(buf: np.ndarray, layout: BlockLayout) -> bool:
    if layout.periodic is not None:
        at = int(layout.count_words[0, 0])
        if buf[at : at + 4].view("<u4")[0] != layout.n_points:
            return False
        units = _units(buf, layout)
        want = layout.count_words[1 : 1 + len(_POINT_ORDER), 1]
        for q in range(len(_POINT_ORDER)):
            got = _gather(units, layout, lambda pp, q=q: pp[2][q], 4).view("<u4").reshape(-1)
            if not (got == want[q]).all():
                return False
        return True
    idx = layout.count_words[:, 0][:, None] + np.arange(4)
    got = buf[idx].copy().view("<u4").reshape(-1)
    return bool(np.array_equal(got, layout.count_words[:, 1]))


def _unpack(
    buf: np.ndarray, layout: BlockLayout, t0: int
) -> tuple[np.ndarray, list[str], dict[str, np.ndarray]]:
    b, n = layout.n_points, len(layout.names)
    if layout.periodic is not None:
        units = _units(buf, layout)
        dur = _gather(units, layout, lambda pp: pp[1], 8).view("<u4").reshape(b, 2)
        values = {
            f: _gather(units, layout, lambda pp, f=f: pp[0][f], 8 * n).view("<f8").reshape(b, n)
            for f in layout.values
        }
    else:
        dur = buf[layout.durations].copy().view("<u4").reshape(b, 2)
        values = {f: buf[idx].copy().view("<f8").reshape(b, n) for f, idx in layout.values.items()}
    sec = dur[:, 0].view("<i4").astype(np.int64)
    stamps = t0 + sec * NS_PER_S + dur[:, 1].astype(np.int64)
    return stamps, list(layout.names), values


def _decode_with_rosbags(raw: bytes) -> tuple[np.ndarray, list[str], dict[str, np.ndarray]]:
    from .cdr import deserialize_cdr, stamp_ns_of

    try:
        msg = deserialize_cdr(raw, JOINT_TRAJECTORY_MSGTYPE)
    except Exception as exc:  # rosbags raises several types on malformed input
        raise RunDataError(f"cannot decode {JOINT_TRAJECTORY_MSGTYPE} ({exc})") from None
    names = list(msg.joint_names)
    t0 = stamp_ns_of(msg)
    stamps = np.array(
        [
            t0 + int(p.time_from_start.sec) * NS_PER_S + int(p.time_from_start.nanosec)
            for p in msg.points
        ],
        dtype=np.int64,
    )
    values: dict[str, np.ndarray] = {}
    for f in _POINT_ORDER:
        columns = [np.asarray(getattr(p, POINT_FIELDS[f]), dtype=float) for p in msg.points]
        if columns and all(c.size == len(names) and c.size for c in columns):
            values[f] = np.vstack(columns)
    return stamps, names, values


def decode_block_series(
    raws: Sequence[bytes], field_name: str, channel: str | None, where: str = ""
) -> tuple[np.ndarray, np.ndarray, str]:
    """JointTrajectory messages of one topic -> (stamps int64 ns, values of ``channel``
    in JointState field ``field_name``, channel), every sample of every message in
    order.  ``channel`` None: the first joint name."""
    stamps: list[np.ndarray] = []
    values: list[np.ndarray] = []
    for k, raw in enumerate(raws):
        try:
            s, names, fields = decode_block(raw)
        except RunDataError as exc:
            raise RunDataError(f"{where}: message {k}: {exc}") from None
        if channel is None:
            if not names:
                raise RunDataError(f"{where}: JointTrajectory with no joint_names")
            channel = names[0]
        if channel not in names:
            raise RunDataError(f"{where}: channel '{channel}' not in joint_names {names}")
        if field_name not in fields:
            raise RunDataError(
                f"{where}: message {k} has no {POINT_FIELDS[field_name]} value per joint"
            )
        stamps.append(s)
        values.append(fields[field_name][:, names.index(channel)])
    if not stamps:
        return np.empty(0, np.int64), np.empty(0), channel or ""
    return np.concatenate(stamps), np.concatenate(values), str(channel)


def split_blocks(n_samples: int, samples_per_message: int) -> list[tuple[int, int]]:
    """(start, stop) of each message's samples: blocks of B, the last one shorter."""
    b = max(1, int(samples_per_message))
    return [(k, min(k + b, n_samples)) for k in range(0, n_samples, b)]


__all__ = [
    "POINT_FIELDS",
    "BlockLayout",
    "block_layout",
    "decode_block",
    "decode_block_series",
    "encode_block",
    "rosbags_check",
    "rosbags_reference",
    "split_blocks",
    "use_layout_check",
]
