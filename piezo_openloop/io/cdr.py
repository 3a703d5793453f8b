"""CDR (de)serialisation of the run messages with rosbags, single and vectorised.

Single messages go through rosbags' serializer.  Whole topics (thousands of samples with
the same names and field lengths) use a vectorised path: one template message
serialised by rosbags, then the stamp and value bytes of every sample written into
copies of it with numpy (and read back the same way).  The byte layout comes from
:func:`joint_state_layout` / :func:`temperature_layout` (XCDR1 little endian, alignment
counted from the end of the 4-byte encapsulation header); the template length must equal
the computed layout and the first and last messages are decoded again with rosbags and
compared, so a layout error cannot pass silently.  Anything unusual (big endian, names
or lengths changing within a topic) falls back to one rosbags call per message.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.serde import SerdeError

from piezo_openloop.errors import RunDataError
from piezo_openloop.signals import JOINT_STATE_MSGTYPE, TEMPERATURE_MSGTYPE

from .runinfo import typestore

NS_PER_S = 1_000_000_000
_HEADER = 4  # CDR encapsulation header
JOINT_STATE_ARRAYS = ("position", "velocity", "effort")


def _stamp(stamp_ns: int) -> Any:
    stamp_ns = int(stamp_ns)
    if not 0 <= stamp_ns < 2**31 * NS_PER_S:
        raise ValueError(f"stamp_ns: {stamp_ns} outside builtin_interfaces/Time (0 .. 2**31 s)")
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return typestore().types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def joint_state_cdr(
    stamp_ns: int,
    names: Sequence[str],
    position: Sequence[float] | np.ndarray = (),
    velocity: Sequence[float] | np.ndarray = (),
    effort: Sequence[float] | np.ndarray = (),
    frame_id: str = "",
) -> bytes:
    """A sensor_msgs/msg/JointState serialised to CDR (little endian) with rosbags.

    ``stamp_ns`` is the header stamp (int ns); position in m, effort in V here.
    """
    store = typestore()
    types = store.types
    header = types["std_msgs/msg/Header"](stamp=_stamp(stamp_ns), frame_id=frame_id)
    msg = types[JOINT_STATE_MSGTYPE](
        header=header,
        name=list(names),
        position=np.asarray(position, dtype=np.float64).reshape(-1),
        velocity=np.asarray(velocity, dtype=np.float64).reshape(-1),
        effort=np.asarray(effort, dtype=np.float64).reshape(-1),
    )
    return bytes(store.serialize_cdr(msg, JOINT_STATE_MSGTYPE, little_endian=True))


def temperature_cdr(
    stamp_ns: int, temperature_degc: float, variance: float = 0.0, frame_id: str = ""
) -> bytes:
    """A sensor_msgs/msg/Temperature (degC) serialised to CDR (little endian) with rosbags."""
    store = typestore()
    types = store.types
    header = types["std_msgs/msg/Header"](stamp=_stamp(stamp_ns), frame_id=frame_id)
    msg = types[TEMPERATURE_MSGTYPE](
        header=header, temperature=float(temperature_degc), variance=float(variance)
    )
    return bytes(store.serialize_cdr(msg, TEMPERATURE_MSGTYPE, little_endian=True))


def deserialize_cdr(raw: bytes | memoryview, msgtype: str) -> Any:
    """rosbags' ``deserialize_cdr``, also accepting trailing bytes after the message.

    ``rclpy.serialization.serialize_message`` returns its size *estimate*, which can be
    longer than the message (8 bytes for a two-name JointState with efforts), and
    rosbags rejects more than 3 trailing bytes.  The raw bytes a subscription receives
    are exact; this keeps bags written either way readable.
    """
    store = typestore()
    try:
        return store.deserialize_cdr(raw, msgtype)
    except SerdeError as exc:
        if "size mismatch" not in str(exc):
            raise
    msgdef = store.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    return func(memoryview(raw)[_HEADER:], 0, msgdef.cls, store)[0]


def stamp_ns_of(msg: Any) -> int:
    """Header stamp of a deserialised message, integer ns."""
    return int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)


# ---------------------------------------------------------------- byte layout


@dataclass(frozen=True)
class Layout:
    """Byte offsets in a whole CDR message (header included).

    ``size``: message length; ``fields``: name -> offset of the first float64 of that
    field; ``fixed``: ranges (start, stop) of bytes that must be equal in every message
    of a topic (encapsulation id, string lengths and characters, sequence lengths).
    """

    size: int
    fields: dict[str, int]
    fixed: tuple[tuple[int, int], ...]


class _Cursor:
    def __init__(self) -> None:
        self.pos = 0  # in the payload, after the encapsulation header
        self.fixed: list[tuple[int, int]] = [(0, 2)]

    def align(self, n: int) -> None:
        self.pos = (self.pos + n - 1) // n * n

    def take(self, n: int, fixed: bool = False) -> int:
        start = self.pos + _HEADER
        if fixed:
            self.fixed.append((start, start + n))
        self.pos += n
        return start

    def string(self, text: str) -> None:
        self.align(4)
        self.take(4 + len(text.encode("utf-8")) + 1, fixed=True)

    def header(self, frame_id: str) -> None:
        self.take(8)  # builtin_interfaces/Time: int32 sec, uint32 nanosec
        self.string(frame_id)


def joint_state_layout(names: Sequence[str], counts: Sequence[int], frame_id: str = "") -> Layout:
    """Layout of a JointState with ``names`` and (position, velocity, effort) lengths."""
    cur = _Cursor()
    cur.header(frame_id)
    cur.align(4)
    cur.take(4, fixed=True)
    for name in names:
        cur.string(name)
    offsets: dict[str, int] = {}
    for field_name, count in zip(JOINT_STATE_ARRAYS, counts, strict=True):
        cur.align(4)
        cur.take(4, fixed=True)
        if count:
            cur.align(8)
            offsets[field_name] = cur.take(8 * count)
    return Layout(cur.pos + _HEADER, offsets, tuple(cur.fixed))


def temperature_layout(frame_id: str = "") -> Layout:
    """Layout of a sensor_msgs/msg/Temperature."""
    cur = _Cursor()
    cur.header(frame_id)
    cur.align(8)
    offsets = {"temperature": cur.take(8), "variance": cur.take(8)}
    return Layout(cur.pos + _HEADER, offsets, tuple(cur.fixed))


def _check_stamps(stamps_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if stamps_ns.size and (stamps_ns.min() < 0 or stamps_ns.max() >= 2**31 * NS_PER_S):
        raise ValueError("stamps_ns: outside builtin_interfaces/Time (0 .. 2**31 s)")
    sec, nanosec = np.divmod(stamps_ns, NS_PER_S)
    return sec.astype("<i4"), nanosec.astype("<u4")


def _fill(
    template: bytes, layout: Layout, stamps_ns: np.ndarray, field_offset: int, values: np.ndarray
) -> np.ndarray:
    if len(template) != layout.size:
        raise RuntimeError(f"CDR layout {layout.size} B differs from rosbags' {len(template)} B")
    n = stamps_ns.size
    sec, nanosec = _check_stamps(stamps_ns)
    rows = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    rows[:, 4:8] = sec.reshape(n, 1).view(np.uint8)
    rows[:, 8:12] = nanosec.reshape(n, 1).view(np.uint8)
    width = 8 * values.shape[1]
    rows[:, field_offset : field_offset + width] = values.astype("<f8").view(np.uint8)
    return rows


def _verify(rows: np.ndarray, msgtype: str, stamps_ns: np.ndarray, read: Any) -> None:
    for k in {0, rows.shape[0] - 1}:
        msg = typestore().deserialize_cdr(rows[k].tobytes(), msgtype)
        if stamp_ns_of(msg) != stamps_ns[k] or not read(msg, k):
            raise RuntimeError(f"vectorised CDR of {msgtype} disagrees with rosbags")


def encode_joint_states(
    stamps_ns: np.ndarray, names: Sequence[str], field_name: str, values: np.ndarray
) -> np.ndarray:
    """One JointState per stamp, ``values[k]`` (shape (n,) or (n, len(names))) in
    ``field_name``; the other arrays empty.  Returns an (n, size) uint8 array, row k the
    CDR bytes of message k (identical to :func:`joint_state_cdr`)."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    values = np.asarray(values, dtype=np.float64).reshape(stamps_ns.size, len(names))
    if field_name not in JOINT_STATE_ARRAYS:
        raise ValueError(f"field_name: expected one of {JOINT_STATE_ARRAYS}, got {field_name!r}")
    counts = [len(names) if f == field_name else 0 for f in JOINT_STATE_ARRAYS]
    layout = joint_state_layout(names, counts)
    template = joint_state_cdr(0, names, **{field_name: np.zeros(len(names))})
    if stamps_ns.size == 0:
        return np.empty((0, len(template)), dtype=np.uint8)
    rows = _fill(template, layout, stamps_ns, layout.fields[field_name], values)
    _verify(
        rows,
        JOINT_STATE_MSGTYPE,
        stamps_ns,
        lambda m, k: np.array_equal(getattr(m, field_name), values[k], equal_nan=True),
    )
    return rows


def encode_temperatures(
    stamps_ns: np.ndarray, temperature_degc: np.ndarray, frame_id: str = ""
) -> np.ndarray:
    """One Temperature per stamp (variance 0); (n, size) uint8 array as above."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    values = np.asarray(temperature_degc, dtype=np.float64).reshape(stamps_ns.size, 1)
    layout = temperature_layout(frame_id)
    template = temperature_cdr(0, 0.0, frame_id=frame_id)
    if stamps_ns.size == 0:
        return np.empty((0, len(template)), dtype=np.uint8)
    rows = _fill(template, layout, stamps_ns, layout.fields["temperature"], values)
    _verify(
        rows,
        TEMPERATURE_MSGTYPE,
        stamps_ns,
        lambda m, k: np.array_equal([m.temperature], values[k], equal_nan=True),
    )
    return rows


# ---------------------------------------------------------------- decoding


def _stack_fixed(raws: Sequence[bytes], layout: Layout) -> np.ndarray | None:
    """(n, size) uint8 rows when every message has the layout of the first, else None."""
    size = len(raws[0])
    if size < layout.size or any(len(r) != size for r in raws):
        return None
    rows = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), size)
    if rows[0, 1] != 1:  # big endian: leave to rosbags
        return None
    for start, stop in layout.fixed:
        block = rows[:, start:stop]
        if not (block == block[0]).all():
            return None
    return rows


def _stamps_of(rows: np.ndarray) -> np.ndarray:
    sec = rows[:, 4:8].copy().view("<i4").reshape(-1).astype(np.int64)
    nanosec = rows[:, 8:12].copy().view("<u4").reshape(-1).astype(np.int64)
    return sec * NS_PER_S + nanosec


def decode_joint_states(
    raws: Sequence[bytes], field_name: str, channel: str | None, where: str = ""
) -> tuple[np.ndarray, np.ndarray, str]:
    """JointState CDR messages -> (stamps int64 ns, values of ``channel`` in
    ``field_name``, channel), in the given order.  ``channel`` None: the first name.
    ``where`` prefixes error messages (file and topic)."""
    if field_name not in JOINT_STATE_ARRAYS:
        raise ValueError(f"field: expected one of {JOINT_STATE_ARRAYS}, got {field_name!r}")
    if not raws:
        return np.empty(0, np.int64), np.empty(0), channel or ""
    first = _decode_one(raws[0], JOINT_STATE_MSGTYPE, where)
    last = _decode_one(raws[-1], JOINT_STATE_MSGTYPE, where)
    names = list(first.name)
    channel = _pick_channel(names, channel, where)
    index = names.index(channel)
    counts = [len(getattr(first, f)) for f in JOINT_STATE_ARRAYS]
    layout = joint_state_layout(names, counts, first.header.frame_id)
    rows = _stack_fixed(raws, layout)
    if rows is not None and counts[JOINT_STATE_ARRAYS.index(field_name)] > index:
        start = layout.fields[field_name] + 8 * index
        values = rows[:, start : start + 8].copy().view("<f8").reshape(-1)
        stamps = _stamps_of(rows)
        if _agrees(stamps, values, first, last, lambda m: getattr(m, field_name)[index]):
            return stamps, values, channel
    return _decode_joint_states_one_by_one(raws, field_name, channel, where)


def _decode_one(raw: bytes, msgtype: str, where: str) -> Any:
    try:
        return deserialize_cdr(raw, msgtype)
    except SerdeError as exc:
        raise RunDataError(f"{where}: cannot decode {msgtype} ({exc})") from None


def _agrees(stamps: np.ndarray, values: np.ndarray, first: Any, last: Any, value: Any) -> bool:
    """The vectorised decode of the first and last message equals rosbags' decode."""
    got = np.array([values[0], values[-1]])
    want = np.array([value(first), value(last)], dtype=np.float64)
    return (
        stamps[0] == stamp_ns_of(first)
        and stamps[-1] == stamp_ns_of(last)
        and got.tobytes() == want.tobytes()
    )


def _pick_channel(names: list[str], channel: str | None, where: str) -> str:
    if channel is None:
        if not names:
            raise RunDataError(f"{where}: JointState with an empty name list")
        return names[0]
    if channel not in names:
        raise RunDataError(f"{where}: channel '{channel}' not in names {names}")
    return channel


def _decode_joint_states_one_by_one(
    raws: Sequence[bytes], field_name: str, channel: str, where: str
) -> tuple[np.ndarray, np.ndarray, str]:
    stamps = np.empty(len(raws), dtype=np.int64)
    values = np.empty(len(raws))
    last_names: list[str] | None = None
    index = 0
    for k, raw in enumerate(raws):
        msg = _decode_one(raw, JOINT_STATE_MSGTYPE, f"{where}: message {k}")
        if msg.name != last_names:
            last_names = list(msg.name)
            index = last_names.index(_pick_channel(last_names, channel, where))
        column = getattr(msg, field_name)
        stamps[k] = stamp_ns_of(msg)
        if len(column) <= index:
            raise RunDataError(
                f"{where}: message at stamp {stamps[k]} ns has no {field_name} value "
                f"for channel '{channel}'"
            )
        values[k] = column[index]
    return stamps, values, channel


def decode_temperatures(raws: Sequence[bytes], where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Temperature CDR messages -> (stamps int64 ns, temperature degC), in order."""
    if not raws:
        return np.empty(0, np.int64), np.empty(0)
    first = _decode_one(raws[0], TEMPERATURE_MSGTYPE, where)
    last = _decode_one(raws[-1], TEMPERATURE_MSGTYPE, where)
    layout = temperature_layout(first.header.frame_id)
    rows = _stack_fixed(raws, layout)
    if rows is not None:
        start = layout.fields["temperature"]
        values = rows[:, start : start + 8].copy().view("<f8").reshape(-1)
        stamps = _stamps_of(rows)
        if _agrees(stamps, values, first, last, lambda m: m.temperature):
            return stamps, values
    stamps = np.empty(len(raws), dtype=np.int64)
    values = np.empty(len(raws))
    for k, raw in enumerate(raws):
        msg = _decode_one(raw, TEMPERATURE_MSGTYPE, f"{where}: message {k}")
        stamps[k] = stamp_ns_of(msg)
        values[k] = msg.temperature
    return stamps, values
