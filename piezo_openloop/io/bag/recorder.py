"""Writing: :class:`BagRecorder` puts raw CDR bytes received by the ``recorder`` node
straight into a new bag (no decode), plus one RunInfo message."""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Writer

from piezo_openloop.errors import RunDataError

from ... import __version__
from ..runinfo import RUN_INFO_MSGTYPE, RUN_INFO_MSGTYPES, RunInfo, serialize_run_info, typestore
from .names import (
    BAG_VERSION,
    RUN_INFO_TOPIC,
    _refuse_existing,
    _storage_plugin,
    normalize_msgtype,
    run_topics,
    topic_name,
)
from .qos import graph_offer


class BagRecorder:
    """Write raw CDR messages to a new rosbag2 bag (mcap default, or sqlite3).

        ``topics`` maps fully qualified topic names to message types (default:
        :func:`run_topics` for ``/piezo``); the RunInfo topic ``run_info_topic`` is always
        added.  Every connection carries the message definition and its RIHS01 hash, and
        its ``offered_qos_profiles`` (rosbag2's metadata): ``offered_qos[topic]`` (default:
        none known; the RunInfo topic: :data:`~.qos.GRAPH_OFFERS` ``run_info``).  With
        ``deferred``, ``open()`` registers only the RunInfo topic and each other topic is
        registered by :meth:`connect` (the recorder node, once it discovered the topic's
        publishers and their offers), else at its first message or at ``close()``.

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
        offered_qos: Mapping[str, Sequence[Qos]] | None = None,
        deferred: bool = False,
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
        self.offered_qos: dict[str, list[Qos]] = {
            t: list(q) for t, q in (offered_qos or {}).items()
        }
        self.offered_qos.setdefault(run_info_topic, [graph_offer(run_info_topic)])
        self.deferred = deferred
        self._store = typestore()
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
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=self._plugin)
        try:
            writer.open()
        except Exception as exc:
            raise RunDataError(f"{self.path}: cannot create bag ({exc})") from None
        self._writer = writer
        for topic in self.topics:
            if not self.deferred or topic == self.run_info_topic:
                self._connect(topic)
        return self

    def connect(self, topic: str, offered_qos: Sequence[Qos] | None = None) -> None:
        """Register a declared ``topic`` in the bag with the profiles its publishers
        offer (default: ``offered_qos`` given at construction).  A topic already
        registered keeps what it has."""
        with self._lock:
            if self._writer is None:
                raise RunDataError(f"{self.path}: connect before open()")
            if topic not in self.topics:
                raise RunDataError(f"{self.path}: topic {topic!r} was not declared")
            if offered_qos is not None and topic not in self._connections:
                self.offered_qos[topic] = list(offered_qos)
            self._connect(topic)

    def _connect(self, topic: str, writer: Writer | None = None) -> Any:
        connection = self._connections.get(topic)
        writer = writer or self._writer
        if connection is None and writer is not None:
            connection = writer.add_connection(
                topic,
                self.topics[topic],
                typestore=self._store,
                offered_qos_profiles=self.offered_qos.get(topic, ()),
            )
            self._connections[topic] = connection
        return connection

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
        for topic in self.topics:  # every declared topic is in the bag, messages or not
            self._connect(topic, writer)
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
    def connected(self) -> dict[str, Any]:
        """Topic -> its bag connection, for the topics registered so far."""
        return self._connections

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
                connection = self._connections.get(topic)
                if connection is None:
                    if topic not in self.topics:
                        raise RunDataError(f"{self.path}: topic {topic!r} was not declared")
                    connection = self._connect(topic)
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
