"""Reading a run back: :func:`read_bag_run` (used by ``load_run``) aligns every signal by
header stamp; :func:`read_topic_series` reads one topic."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from piezo_openloop.errors import RunDataError
from piezo_openloop.registry import DRIVER_EVENT
from piezo_openloop.signals import (
    JOINT_STATE_MSGTYPE,
    JOINT_TRAJECTORY_MSGTYPE,
    SIGNAL_FIELDS,
    SIGNALS,
    TEMPERATURE_MSGTYPE,
)

from ..blocks import decode_block_series
from ..cdr import decode_joint_states, decode_temperatures
from ..run_data import DEFAULT_CHANNEL, RunData, ns_to_seconds
from ..runinfo import RUN_INFO_MSGTYPES, RunInfo, deserialize_run_info, typestore
from .folder import reading
from .names import DEFAULT_NAMESPACE, RUN_INFO_TOPIC, topic_name


def _find_namespace(path: Path, topics: Iterable[str]) -> str:
    found: dict[str, set[str]] = {}
    for topic in topics:
        head, _, base = topic.rpartition("/")
        if base in SIGNALS:
            found.setdefault(head or "/", set()).add(base)
    if not found:
        raise RunDataError(
            f"{path}: no run topics in bag (expected e.g. {topic_name('displacement')})"
        )
    if len(found) == 1:
        return next(iter(found))
    if DEFAULT_NAMESPACE in found:
        return DEFAULT_NAMESPACE
    raise RunDataError(f"{path}: run topics in several namespaces: {', '.join(sorted(found))}")


def _topic_connections(
    path: Path, reader: Reader, topic: str, expected_msgtype: str | None = None
) -> tuple[list[Any], str]:
    """The connections of ``topic`` and their one message type (checked)."""
    connections = [c for c in reader.connections if c.topic == topic]
    if not connections:
        raise RunDataError(f"{path}: no topic {topic!r} in bag")
    msgtypes = {c.msgtype for c in connections}
    if len(msgtypes) != 1:
        raise RunDataError(f"{path}: topic {topic!r} has several types {sorted(msgtypes)}")
    msgtype = msgtypes.pop()
    if expected_msgtype == JOINT_STATE_MSGTYPE and msgtype == JOINT_TRAJECTORY_MSGTYPE:
        return connections, msgtype  # the block form of a JointState signal
    if expected_msgtype is not None and msgtype != expected_msgtype:
        raise RunDataError(
            f"{path}: topic {topic!r} has type {msgtype}, expected {expected_msgtype}"
        )
    return connections, msgtype


def _read_raws(reader: Reader, connections: list[Any]) -> dict[str, list[bytes]]:
    """Raw messages per topic in bag order, in one pass over the bag."""
    raws: dict[str, list[bytes]] = {c.topic: [] for c in connections}
    for conn, _, raw in reader.messages(connections=connections):
        raws[conn.topic].append(raw)
    return raws


def _decode_series(
    where: str, msgtype: str, raws: list[bytes], field_name: str | None, channel: str | None
) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Raw messages -> (stamps int64 ns, values float64, channel), order kept.

    JointState: ``field_name`` of entry ``channel`` (default: first name of the first
    message).  Temperature: the ``temperature`` field (channel not used).
    """
    if msgtype == TEMPERATURE_MSGTYPE:
        if field_name not in (None, "temperature"):
            raise ValueError(f"field: Temperature has no float field {field_name!r} to read")
        stamps, values = decode_temperatures(raws, where)
        return stamps, values, channel
    if msgtype == JOINT_TRAJECTORY_MSGTYPE:  # samples_per_message > 1
        return decode_block_series(raws, field_name or "position", channel, where)
    if msgtype != JOINT_STATE_MSGTYPE:
        raise RunDataError(f"{where} has type {msgtype}, expected {JOINT_STATE_MSGTYPE}")
    if not raws:
        return np.empty(0, np.int64), np.empty(0), channel
    return decode_joint_states(raws, field_name or "position", channel, where)


def read_topic_series(
    bag: str | Path,
    topic: str,
    field: str | None = None,
    channel: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(header stamps int64 ns, values float64) of one topic, in bag order (unsorted).

    ``field`` defaults to the docs/interfaces.md field for known signal topics, else
    ``position`` (JointState) / ``temperature`` (Temperature); ``channel`` defaults to
    the first JointState name.
    """
    path = Path(bag)
    if field is None:
        base = topic.rpartition("/")[2]
        field = SIGNAL_FIELDS[base][1] if base in SIGNAL_FIELDS else None
    with reading(path) as reader:
        connections, msgtype = _topic_connections(path, reader, topic)
        raws = _read_raws(reader, connections)[topic]
    stamps, values, _ = _decode_series(f"{path}: topic {topic!r}", msgtype, raws, field, channel)
    return stamps, values


def read_raw_topic(bag: str | Path, topic: str) -> tuple[str, list[Any], list[tuple[int, bytes]]]:
    """(message type, offered QoS profiles, [(bag time ns, CDR bytes)] in bag order) of
    one topic: what a player needs to publish it again as it was recorded."""
    path = Path(bag)
    with reading(path) as reader:
        connections, msgtype = _topic_connections(path, reader, topic)
        offers = list(getattr(connections[0].ext, "offered_qos_profiles", []) or [])
        messages = [(int(t), bytes(raw)) for _, t, raw in reader.messages(connections=connections)]
    return msgtype, offers, messages


def _read_run_info(path: Path, reader: Reader, topic: str) -> RunInfo | None:
    # the type's name, or the name of bags written before piezo_openloop_interfaces
    connections = [c for c in reader.connections if c.msgtype in RUN_INFO_MSGTYPES]
    preferred = [c for c in connections if c.topic == topic] or connections
    if not preferred:
        return None
    conn = preferred[0]
    store = typestore()
    if conn.digest and conn.digest != store.hash_rihs01(conn.msgtype) and conn.msgdef.data:
        # Another version of RunInfo: decode with the definition stored in the bag.
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
    for _, _, raw in reader.messages(connections=[conn]):
        try:
            return deserialize_run_info(raw, store, conn.msgtype)
        except RunDataError as exc:
            raise RunDataError(f"{path}: topic {conn.topic!r}: {exc}") from None
    return None


def _align(
    series: Mapping[str, tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, int], dict[str, int]]:
    """Put every series on the union of all stamps (exact int ns).

    A repeated stamp within one series keeps its first sample in bag order; a stamp
    without a sample is NaN.  Returns (grid, values, missing counts, duplicate counts).
    """
    if not series:
        return np.empty(0, dtype=np.int64), {}, {}, {}
    grid = np.unique(np.concatenate([s for s, _ in series.values()]))
    aligned: dict[str, np.ndarray] = {}
    missing: dict[str, int] = {}
    duplicates: dict[str, int] = {}
    for name, (stamps, values) in series.items():
        unique, first = np.unique(stamps, return_index=True)
        out = np.full(grid.size, np.nan)
        out[np.searchsorted(grid, unique)] = values[first]
        aligned[name] = out
        missing[name] = int(grid.size - unique.size)
        duplicates[name] = int(stamps.size - unique.size)
    return grid, aligned, missing, duplicates


def hold_last(values: np.ndarray) -> np.ndarray:
    """NaN samples take the last value before them (zero-order hold); leading NaN stay."""
    index = np.where(np.isnan(values), 0, np.arange(values.size))
    np.maximum.accumulate(index, out=index)
    return values[index]


def read_bag_run(
    path: str | Path, channel: str | None = None, namespace: str | None = None
) -> RunData:
    """Read a run from a rosbag2 bag (mcap or sqlite3, detected by rosbags).

    Signals are aligned by header stamp (see :func:`_align`); ``time`` is relative to
    RunInfo ``start_time`` when present and not after the first stamp, else to the first
    stamp.  ``namespace`` defaults to the one holding the run topics (``/piezo`` if
    several).  ``channel`` selects a JointState entry by name (default: the first).
    """
    path = Path(path)
    with reading(path) as reader:
        ns = namespace or _find_namespace(path, (c.topic for c in reader.connections))
        present = {c.topic for c in reader.connections}
        signals = [s for s in SIGNALS if topic_name(s, ns) in present]
        connections: list[Any] = []
        msgtypes: dict[str, str] = {}
        for signal in signals:
            conns, msgtypes[signal] = _topic_connections(
                path, reader, topic_name(signal, ns), SIGNAL_FIELDS[signal][0]
            )
            connections += conns
        events = [c for c in reader.connections if c.topic == topic_name(DRIVER_EVENT, ns)]
        raws = _read_raws(reader, connections + events)
        info = _read_run_info(path, reader, topic_name(RUN_INFO_TOPIC, ns))
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    # displacement first: its first name is the default channel
    for signal in sorted(signals, key=lambda s: s != "displacement"):
        topic = topic_name(signal, ns)
        field_name = SIGNAL_FIELDS[signal][1]
        stamps, values, channel = _decode_series(
            f"{path}: topic {topic!r}", msgtypes[signal], raws[topic], field_name, channel
        )
        if stamps.size:  # a declared topic nothing was published on counts as absent
            series[signal] = (stamps, values)
    if not series:
        raise RunDataError(f"{path}: no samples on the run topics under {ns}")
    end_ns = end_of_run_stamp(raws.get(topic_name(DRIVER_EVENT, ns), []))
    ramp = 0
    if end_ns is not None:  # the end-of-run ramp is not the run's samples
        drive = series.get("drive_voltage")
        ramp = int(np.count_nonzero(drive[0] > end_ns)) if drive is not None else 0
        series = {k: (st[st <= end_ns], v[st <= end_ns]) for k, (st, v) in series.items()}
    grid, aligned, missing, duplicates = _align(series)
    if JOINT_TRAJECTORY_MSGTYPE in msgtypes.values() and "temperature" in aligned:
        # block form: one Temperature per message, at its first sample, held over it
        aligned["temperature"] = hold_last(aligned["temperature"])
        missing.pop("temperature", None)
    t0 = int(grid[0])
    if (
        info is not None
        and 0 <= grid[0] - info.start_time_ns
        and (grid[-1] - info.start_time_ns < 2**53)
    ):
        t0 = info.start_time_ns
    rate = info.sample_rate_hz if info is not None and info.sample_rate_hz > 0 else 0.0
    return RunData(
        time=ns_to_seconds(grid - t0),
        **{s: aligned[s] for s in SIGNALS if s in aligned},
        channel=channel or DEFAULT_CHANNEL,
        sample_rate_hz=rate,
        run_info=info.to_dict() if info is not None else {},
        source=str(path),
        t0_ns=t0,
        missing_samples={k: v for k, v in missing.items() if v},
        duplicate_samples={k: v for k, v in duplicates.items() if v},
        end_of_run_samples=ramp,
    )


def end_of_run_stamp(event_raws: list[bytes]) -> int | None:
    """The ``stamp_ns`` of the actuator driver's ``end_of_run`` event (std_msgs/String
    CDR, JSON), the last sample of the run before the end-of-run ramp; None without one."""
    import json
    import struct

    for raw in event_raws:
        try:
            (size,) = struct.unpack_from("<I" if raw[1] == 1 else ">I", raw, 4)
            event = json.loads(bytes(raw[8 : 8 + size - 1]).decode("utf-8"))
        except (struct.error, ValueError, IndexError):
            continue
        if isinstance(event, dict) and event.get("event") == "end_of_run":
            return int(event.get("stamp_ns", -1))
    return None
