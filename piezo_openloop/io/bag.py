"""rosbag2 bags (mcap or sqlite3) through the ``rosbags`` library; no rclpy.

- :class:`BagRecorder` writes raw CDR bytes received by the ``recorder`` node straight
  into a bag (no decode), plus one RunInfo message.
- :func:`~piezo_openloop.io.bag_writer.write_run_bag` (in :mod:`.bag_writer`) writes
  an offline :class:`RunData`, in time order and small chunks.
- :func:`read_bag_run` (used by ``load_run``) and :func:`read_topic_series` read back.

Topic layout (docs/interfaces.md): ``<namespace>/<signal>`` for the signals in
:data:`~piezo_openloop.io.run_data.SIGNALS`, plus ``<namespace>/run_info``; the default
namespace is ``/piezo``.  Every connection carries its message definition and RIHS01
hash, so Foxglove and ``ros2 bag info`` can read the mcap files.  Bags are rosbag2
format version 9 (Kilted); rosbags writes only versions 8 and 9.
"""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import yaml
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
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

from .. import __version__
from .blocks import decode_block_series
from .cdr import (
    decode_joint_states,
    decode_temperatures,
    joint_state_cdr,
    temperature_cdr,
)
from .run_data import DEFAULT_CHANNEL, RunData, ns_to_seconds
from .runinfo import (
    RUN_INFO_MSGTYPE,
    RUN_INFO_MSGTYPES,
    RunInfo,
    deserialize_run_info,
    serialize_run_info,
    typestore,
)

DEFAULT_NAMESPACE = "/piezo"
RUN_INFO_TOPIC = "run_info"
BAG_VERSION = 9
STORAGES: dict[str, StoragePlugin] = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


def topic_name(signal: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """Fully qualified topic of ``signal`` ("reference", ..., "run_info") in ``namespace``."""
    return f"{namespace.rstrip('/')}/{signal}"


def run_topics(namespace: str = DEFAULT_NAMESPACE) -> dict[str, str]:
    """Topic -> message type for every signal of a run plus run_info."""
    topics = {topic_name(s, namespace): SIGNAL_FIELDS[s][0] for s in SIGNALS}
    topics[topic_name(RUN_INFO_TOPIC, namespace)] = RUN_INFO_MSGTYPE
    return topics


def normalize_msgtype(msgtype: str) -> str:
    """``sensor_msgs/JointState`` -> ``sensor_msgs/msg/JointState`` (ROS 2 form)."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return msgtype


def _storage_plugin(storage: str) -> StoragePlugin:
    try:
        return STORAGES[storage]
    except (KeyError, TypeError):
        raise ValueError(f"storage: expected one of {sorted(STORAGES)}, got {storage!r}") from None


def _refuse_existing(path: Path) -> None:
    if path.exists():
        raise RunDataError(f"{path}: bag directory already exists (not overwriting)")


# ---------------------------------------------------------------- recorder


class BagRecorder:
    """Write raw CDR messages to a new rosbag2 bag (mcap default, or sqlite3).

        ``topics`` maps fully qualified topic names to message types (default:
        :func:`run_topics` for ``/piezo``); the RunInfo topic ``run_info_topic`` is always
        added.  Every connection carries the message definition and its RIHS01 hash.

        Thread safety: ``write_raw`` and ``close`` take one re-entrant lock, so executor
        threads and a shutdown path may call them concurrently.  A ``close()`` that
        interrupts a ``write_raw`` in the same thread (a signal handler) is deferred until that
        write returns.  Messages written after ``close()`` are dropped and counted in
        ``dropped_after_close``.  With sqlite3, rosbags commits only on close, so a process
        killed without ``close()`` keeps what the last :meth:`flush` put on disk (mcap: the
    closed chunks, sqlite3: the committed rows); ``piezo-openloop reindex`` makes it a bag.
    """

    FLUSH_PERIOD_S = 0.5  # s: at most this much is lost when the recorder is killed

    def __init__(
        self,
        path: str | Path,
        storage: str = "mcap",
        topics: Mapping[str, str] | None = None,
        *,
        run_info_topic: str = topic_name(RUN_INFO_TOPIC),
    ) -> None:
        self.path = Path(path)
        self.storage = storage
        self._plugin = _storage_plugin(storage)
        store = typestore()
        wanted = dict(run_topics() if topics is None else topics)
        wanted.setdefault(run_info_topic, RUN_INFO_MSGTYPE)
        self.topics: dict[str, str] = {}
        for topic, msgtype in wanted.items():
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ValueError(f"topics: topic name {topic!r} is not fully qualified")
            full = normalize_msgtype(str(msgtype))
            if full not in store.types:
                raise ValueError(f"topics[{topic!r}]: unknown message type {msgtype!r}")
            self.topics[topic] = full
        if self.topics[run_info_topic] not in RUN_INFO_MSGTYPES:  # reindex keeps the old name
            raise ValueError(f"run_info_topic: {run_info_topic!r} is not of type RunInfo")
        self.run_info_topic = run_info_topic
        _refuse_existing(self.path)
        self._writer: Writer | None = None
        self._connections: dict[str, Any] = {}
        self._lock = threading.RLock()
        self._writing = False
        self._close_pending = False
        self._closed = False
        self._counts: dict[str, int] = {}
        self.dropped_after_close = 0

    # -- life cycle
    def open(self) -> BagRecorder:
        """Create the bag directory and register every topic; returns self."""
        if self._writer is not None or self._closed:
            raise RunDataError(f"{self.path}: recorder already opened")
        _refuse_existing(self.path)
        store = typestore()
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=self._plugin)
        try:
            writer.open()
        except Exception as exc:
            raise RunDataError(f"{self.path}: cannot create bag ({exc})") from None
        for topic, msgtype in self.topics.items():
            self._connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
        self._writer = writer
        return self

    def close(self) -> None:
        """Finalise the bag (index, metadata.yaml).  Idempotent; never raises twice."""
        with self._lock:
            if self._writing:  # re-entered from a signal handler inside write_raw
                self._close_pending = True
                return
            self._close_now()

    def _close_now(self) -> None:
        writer, self._writer = self._writer, None
        self._closed = True
        self._close_pending = False
        if writer is None:
            return
        self._counts = {c.topic: writer.counts[c.id] for c in writer.connections}
        try:
            writer.close()
        except Exception as exc:
            try:
                writer.abort()
            finally:
                raise RunDataError(f"{self.path}: failed to finalise bag ({exc})") from None

    def __enter__(self) -> BagRecorder:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # Keep what was recorded, also on an exception or Ctrl-C.
        self.close()

    def flush(self) -> None:
        """Put everything written so far on disk, readable after a SIGKILL (with
        ``piezo-openloop reindex``): mcap closes the pending chunk, sqlite3 commits.
        The recorder node calls this every ``FLUSH_PERIOD_S``."""
        with self._lock:
            storage = getattr(self._writer, "storage", None)
            if storage is None:
                return
            if hasattr(storage, "close_chunk"):  # rosbags McapWriter
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            elif hasattr(storage, "conn"):  # rosbags Sqlite3Writer
                storage.conn.commit()

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        with self._lock:
            writer = self._writer
            if writer is None:
                return dict(self._counts)
            return {c.topic: writer.counts[c.id] for c in writer.connections}

    # -- writing
    def write_raw(self, topic: str, data: bytes | memoryview, timestamp_ns: int) -> None:
        """Store one serialised (CDR) message as received, at bag time ``timestamp_ns``.

        No decoding: the hot path of the recorder node.  Raises RunDataError before
        ``open()`` and for a topic that was not declared.
        """
        with self._lock:
            self._writing = True
            try:
                writer = self._writer
                if writer is None:
                    if self._closed:
                        self.dropped_after_close += 1
                        return
                    raise RunDataError(f"{self.path}: write before open()")
                try:
                    connection = self._connections[topic]
                except KeyError:
                    raise RunDataError(f"{self.path}: topic {topic!r} was not declared") from None
                writer.write(connection, timestamp_ns, data)
            finally:
                self._writing = False
                if self._close_pending:
                    self._close_now()

    def write_run_info(
        self,
        info: RunInfo | Mapping[str, Any] | None = None,
        /,
        *,
        timestamp_ns: int | None = None,
        **fields: Any,
    ) -> RunInfo:
        """Serialise one RunInfo (from ``info`` updated by ``fields``) and write it.

        ``timestamp_ns`` is the bag time (default: the wall clock now).  Returns the RunInfo
        written.  Field names are those of :class:`~piezo_openloop.io.runinfo.RunInfo`.
        """
        values = dict(info.to_dict() if isinstance(info, RunInfo) else (info or {}))
        values.update(fields)
        values.setdefault("package_version", __version__)
        run_info = RunInfo(**values)
        stamp = _time.time_ns() if timestamp_ns is None else int(timestamp_ns)
        self.write_raw(self.run_info_topic, serialize_run_info(run_info), stamp)
        return run_info


# ---------------------------------------------------------------- offline writer
# in bag_writer.py: write_run_bag, run_info_for (the offline writer builds on BagRecorder)


# ---------------------------------------------------------------- reading


MCAP_MAGIC = b"\x89MCAP0\r\n"


def _reindex_hint(path: Path) -> str:
    return f"run `piezo-openloop reindex {path}` to rebuild its index and metadata"


def _unreadable(path: Path, exc: BaseException) -> RunDataError:
    """A bag rosbags cannot read (corrupt, truncated): one line, with the way out."""
    reason = " ".join(f"{type(exc).__name__}: {exc}".split())
    return RunDataError(
        f"{path}: cannot read bag ({reason}); if its recorder was killed, " + _reindex_hint(path)
    )


def _open_reader(path: Path) -> Reader:
    """Open a bag directory, or a bare storage file (``.mcap``/``.db3``) given as such.

    A directory with a storage file but no readable metadata.yaml (missing, not YAML, not
    a rosbag2 bagfile information, or naming files that are not there), as a killed
    recorder leaves it, is refused with the advice to reindex it; so is an mcap without
    its summary (the closing magic)."""
    if path.is_dir():
        check_bag_folder(path)
    elif path.suffix == ".mcap" and not _mcap_complete(path):
        raise RunDataError(
            f"{path}: the bag was not finalized (its recorder was killed?); " + _reindex_hint(path)
        )
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:
        raise _unreadable(path, exc) from None
    return reader


def storage_files(folder: Path) -> list[Path]:
    """The rosbag2 storage files (``*.mcap``, ``*.db3``) directly in ``folder``."""
    return sorted(folder.glob("*.mcap")) + sorted(folder.glob("*.db3"))


def check_bag_folder(path: Path) -> None:
    """RunDataError unless ``path`` is a finalized bag folder: a metadata.yaml that
    rosbag2 can use, naming storage files that exist, each mcap complete.  A folder with
    storage files but no such metadata gets the advice to run ``piezo-openloop reindex``;
    one without either is not a bag."""
    files = storage_files(path)
    problem = _metadata_problem(path)
    if problem is None:
        named = [path / name for name in _metadata_files(path)]
        incomplete = [f for f in named if f.suffix == ".mcap" and not _mcap_complete(f)]
        if not incomplete:
            return
        problem = f"{incomplete[0].name} has no summary (not finalized)"
    elif not files:
        raise RunDataError(f"{path}: not a rosbag2 directory ({problem}, no .mcap or .db3 file)")
    raise RunDataError(
        f"{path}: the bag was not finalized ({problem}; its recorder was killed?); "
        + _reindex_hint(path)
    )


def _metadata_problem(path: Path) -> str | None:
    """Why ``path``/metadata.yaml is no usable rosbag2 metadata (None: it is)."""
    meta = path / "metadata.yaml"
    if not meta.is_file():
        return "no metadata.yaml"
    try:
        doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return "metadata.yaml is not readable YAML"
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict) or not isinstance(info.get("relative_file_paths"), list):
        return "metadata.yaml is not rosbag2 bagfile information"
    missing = [n for n in info["relative_file_paths"] if not (path / str(n)).is_file()]
    if missing or not info["relative_file_paths"]:
        return f"metadata.yaml names {missing[0] if missing else 'no'} storage file"
    return None


def _metadata_files(path: Path) -> list[str]:
    doc = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
    return [str(n) for n in doc["rosbag2_bagfile_information"]["relative_file_paths"]]


def _mcap_complete(path: Path) -> bool:
    """Whether an mcap file ends with its closing magic (written last, with the summary)."""
    try:
        with path.open("rb") as f:
            f.seek(0, 2)
            if f.tell() < 2 * len(MCAP_MAGIC):
                return False
            f.seek(-len(MCAP_MAGIC), 2)
            return f.read() == MCAP_MAGIC
    except OSError:
        return False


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
    reader = _open_reader(path)
    try:
        connections, msgtype = _topic_connections(path, reader, topic)
        raws = _read_raws(reader, connections)[topic]
    except RunDataError:
        raise
    except Exception as exc:  # rosbags on a corrupt file: OverflowError, struct.error, ...
        raise _unreadable(path, exc) from None
    finally:
        reader.close()
    stamps, values, _ = _decode_series(f"{path}: topic {topic!r}", msgtype, raws, field, channel)
    return stamps, values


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
    reader = _open_reader(path)
    try:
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
    except RunDataError:
        raise
    except Exception as exc:  # rosbags on a corrupt file: OverflowError, struct.error, ...
        raise _unreadable(path, exc) from None
    finally:
        reader.close()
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


__all__ = [
    "BAG_VERSION",
    "DEFAULT_NAMESPACE",
    "SIGNAL_FIELDS",
    "STORAGES",
    "BagRecorder",
    "joint_state_cdr",
    "read_bag_run",
    "read_topic_series",
    "run_topics",
    "temperature_cdr",
    "topic_name",
]
