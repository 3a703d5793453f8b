"""``piezo-openloop reindex BAG``: make a bag whose recorder was killed readable again
(as ``ros2 bag reindex``), no rclpy.

A killed recorder leaves its storage file without metadata.yaml and, for mcap, without
the summary section (the recorder flushes every ``BagRecorder.FLUSH_PERIOD_S``, so the
file holds everything up to about then).  :func:`reindex_bag` reads every complete
record it can (an mcap is scanned record by record up to the first truncated one; a
sqlite3 file's committed rows), writes them to a new, finalized bag of the same storage
with the same bag times, and puts it in place; the original file is kept beside it as
``<file>.orig``.
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from piezo_openloop.errors import RunDataError

from .bag import MCAP_MAGIC, BagRecorder, normalize_msgtype
from .runinfo import RUN_INFO_MSGTYPES

OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x03, 0x04, 0x05, 0x06


@dataclass
class Recovered:
    """What a storage file still holds: topic -> type, and messages in file order."""

    topics: dict[str, str] = field(default_factory=dict)
    messages: list[tuple[str, int, bytes]] = field(default_factory=list)  # topic, ns, CDR
    truncated_bytes: int = 0  # bytes at the end that were not a complete record


def _records(buf: bytes | memoryview, start: int) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, body, end offset) of each complete record from ``start``."""
    view = memoryview(buf)
    pos = start
    while pos + 9 <= len(view):
        op = view[pos]
        (size,) = struct.unpack_from("<Q", view, pos + 1)
        end = pos + 9 + size
        if end > len(view):
            return
        yield op, view[pos + 9 : end], end
        pos = end


def _file_records(f: BinaryIO, start: int, length: int) -> Iterator[tuple[int, bytes, int]]:
    """(opcode, body, end offset) of each complete record of an open file from
    ``start``, read one record at a time (memory: the largest record, a chunk)."""
    pos = start
    f.seek(pos)
    while True:
        head = f.read(9)
        if len(head) < 9:
            return
        (size,) = struct.unpack_from("<Q", head, 1)
        if pos + 9 + size > length:  # cut off (or a length no record has)
            return
        body = f.read(size)
        if len(body) < size:
            return
        pos += 9 + size
        yield head[0], body, pos


def _string(body: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", body, pos)
    return bytes(body[pos + 4 : pos + 4 + n]).decode("utf-8"), pos + 4 + n


def _decompress(data: memoryview, compression: str, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    from rosbags.rosbag2.storage_mcap import decompress

    return decompress(bytes(data), compression, size, 0)


class McapScan:
    """One pass over an mcap file, record by record (also inside chunks), up to the
    first truncated or damaged record: :meth:`messages` yields (topic, bag time ns,
    CDR) in file order and fills ``topics`` (topic -> type) and ``truncated_bytes``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.topics: dict[str, str] = {}
        #: topic -> its channel's ``offered_qos_profiles`` metadata (rosbag2 YAML)
        self.offers: dict[str, str] = {}
        self.truncated_bytes = 0

    def messages(self, want: bool = True) -> Iterator[tuple[str, int, bytes]]:
        """The messages (none with ``want=False``: a pass for the topics only)."""
        path = self.path
        schemas: dict[int, str] = {}
        channels: dict[int, tuple[str, str]] = {}
        length = path.stat().st_size
        with path.open("rb") as f:
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise RunDataError(f"{path}: not an mcap file (bad magic)")
            consumed = len(MCAP_MAGIC)

            def declare(op: int, body: memoryview) -> None:
                if op == OP_SCHEMA:
                    (sid,) = struct.unpack_from("<H", body, 0)
                    schemas[sid], _ = _string(body, 2)
                elif op == OP_CHANNEL:
                    cid, sid = struct.unpack_from("<HH", body, 0)
                    topic, pos = _string(body, 4)
                    channels[cid] = (topic, schemas.get(sid, ""))
                    self.topics.setdefault(topic, schemas.get(sid, ""))
                    offers = _channel_offers(body, pos)
                    if offers:
                        self.offers.setdefault(topic, offers)

            unpack = struct.unpack_from
            for op, raw, end in _file_records(f, consumed, length):
                body = memoryview(raw)
                if op == OP_CHUNK:
                    _, _, size, _ = unpack("<QQQI", body, 0)
                    compression, pos = _string(body, 28)
                    (n,) = unpack("<Q", body, pos)
                    try:
                        inner = _decompress(body[pos + 8 : pos + 8 + n], compression, size)
                    except Exception:  # a damaged chunk: keep what came before it
                        break
                    records: Iterator[tuple[int, memoryview, int]] = _records(inner, 0)
                else:
                    records = iter([(op, body, end)])
                for iop, ibody, _ in records:
                    if iop == OP_MESSAGE:
                        if want:
                            cid, _, log_time = unpack("<HIQ", ibody, 0)
                            if cid in channels:
                                yield channels[cid][0], log_time, bytes(ibody[22:])
                    else:
                        declare(iop, ibody)
                consumed = end
        self.truncated_bytes = length - consumed


def _channel_offers(body: memoryview, pos: int) -> str:
    """The ``offered_qos_profiles`` entry of an mcap channel record's metadata (after
    its topic at ``pos``: the message encoding, then a map of strings); '' without."""
    try:
        _, pos = _string(body, pos)  # message encoding
        (size,) = struct.unpack_from("<I", body, pos)
        pos, end = pos + 4, pos + 4 + size
        while pos < end:
            key, pos = _string(body, pos)
            value, pos = _string(body, pos)
            if key == "offered_qos_profiles":
                return value
    except (struct.error, UnicodeDecodeError, ValueError):
        pass
    return ""


def read_mcap_records(path: Path) -> Recovered:
    """Every complete schema, channel and message record of an mcap file, also inside
    chunks; stops at the first truncated record (in memory: :class:`McapScan` streams)."""
    scan = McapScan(path)
    messages = list(scan.messages())
    return Recovered(scan.topics, messages, scan.truncated_bytes)


def _sqlite_topics(con: sqlite3.Connection) -> dict[int, tuple[str, str]]:
    return {i: (n, t) for i, n, t in con.execute("SELECT id, name, type FROM topics")}


def _sqlite_messages(path: Path) -> Iterator[tuple[str, int, bytes]]:
    """The committed messages of a rosbag2 sqlite3 file, streamed in insertion order
    (sqlite3.DatabaseError for a file SQLite will not read)."""
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        topics = _sqlite_topics(con)
        rows = con.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
        for topic_id, stamp, blob in rows:
            if topic_id in topics:
                yield topics[topic_id][0], int(stamp), bytes(blob)
    finally:
        con.close()


def read_sqlite_records(path: Path) -> Recovered:
    """The committed topics and messages of a rosbag2 sqlite3 file; of one cut short,
    those of its complete pages up to the first missing message
    (:func:`~piezo_openloop.io.sqlite_pages.read_sqlite_pages`)."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            topics = {name: msgtype for name, msgtype in _sqlite_topics(con).values()}
        finally:
            con.close()
        return Recovered(topics, list(_sqlite_messages(path)))
    except sqlite3.DatabaseError:  # cut short (SQLite refuses it): read its pages
        from .sqlite_pages import read_sqlite_pages

        found, messages = read_sqlite_pages(path)
        return Recovered(topics=found, messages=messages)
    except sqlite3.Error as exc:
        raise RunDataError(f"{path}: cannot read the sqlite3 file ({exc})") from None


def _storage_file(bag: Path) -> Path:
    if not bag.is_dir():
        raise RunDataError(f"{bag}: not a bag folder")
    files = sorted(bag.glob("*.mcap")) + sorted(bag.glob("*.db3"))
    if len(files) != 1:
        raise RunDataError(f"{bag}: expected one .mcap or .db3 file, found {len(files)}")
    return files[0]


Source = tuple[dict[str, str], dict[str, str], Iterator[tuple[str, int, bytes]]]


def _source(path: Path, storage: str) -> Source:
    """(topic -> type, topic -> offered QoS YAML, the messages as they are read) of a
    storage file: an mcap in two passes (the topics, then the messages); a sqlite3 file
    streamed by SQLite (which may raise sqlite3.DatabaseError on the way:
    :func:`_pages_source` then)."""
    if storage == "mcap":
        first = McapScan(path)
        for _ in first.messages(want=False):
            pass
        return first.topics, first.offers, McapScan(path).messages()
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        topics = {name: msgtype for name, msgtype in _sqlite_topics(con).values()}
        try:
            rows = con.execute("SELECT name, offered_qos_profiles FROM topics")
            offers = {name: str(text or "") for name, text in rows}
        except sqlite3.OperationalError:  # a schema without the column
            offers = {}
    finally:
        con.close()
    return topics, offers, _sqlite_messages(path)


def _pages_source(path: Path) -> Source:
    """A sqlite3 file SQLite will not read (cut short): its pages' rows (in memory); the
    offered QoS is not recovered there."""
    from .sqlite_pages import read_sqlite_pages

    found, messages = read_sqlite_pages(path)
    return found, {}, iter(messages)


def _rebuild(
    bag: Path,
    source: Path,
    storage: str,
    found: dict[str, str],
    offers: dict[str, str],
    messages: Iterator[tuple[str, int, bytes]],
) -> dict[str, int]:
    """Copy ``messages`` into a new bag of ``storage`` and put it in place of ``source``
    (kept as ``<file>.orig``); nothing changes if the copy fails."""
    topics = {t: normalize_msgtype(m) for t, m in found.items() if m}
    run_info = [t for t, m in topics.items() if m in RUN_INFO_MSGTYPES]
    if not topics:
        raise RunDataError(f"{source}: no topics recovered: nothing to reindex")
    work = bag.parent / f".{bag.name}.reindex"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    try:
        kwargs: dict = {"run_info_topic": run_info[0]} if run_info else {}
        parsed = {t: _parsed_offers(offers.get(t, "")) for t in topics}
        kwargs["offered_qos"] = {t: q for t, q in parsed.items() if q}
        try:
            writer = BagRecorder(work / bag.name, storage, topics, **kwargs).open()
        except ValueError as exc:
            raise RunDataError(f"{source}: {exc}") from None
        # on an error or a stop signal the new file is not finalized, only removed
        for topic, stamp, data in messages:
            if topic in topics:
                writer.write_raw(topic, data, stamp)
        counts = writer.message_counts
        writer.close()
        source.rename(source.with_name(source.name + ".orig"))
        (bag / "metadata.yaml").unlink(missing_ok=True)
        for item in (work / bag.name).iterdir():
            item.rename(bag / item.name)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return counts


def _parsed_offers(text: str) -> list:
    """rosbag2's ``offered_qos_profiles`` YAML as rosbags profiles ([] if unreadable)."""
    from rosbags.rosbag2.metadata import parse_qos

    try:
        return parse_qos(text) if text.strip() else []
    except Exception:  # a damaged entry: the profiles are not known
        return []


def reindex_bag(bag: str | Path) -> dict[str, int]:
    """Rebuild ``bag`` (a folder) as a finalized bag; returns messages per topic.
    Messages are copied as they are read: memory does not grow with the bag (but for a
    sqlite3 file cut short, whose pages are read whole)."""
    bag = Path(bag)
    source = _storage_file(bag)
    storage = "mcap" if source.suffix == ".mcap" else "sqlite3"
    try:
        try:
            return _rebuild(bag, source, storage, *_source(source, storage))
        except sqlite3.DatabaseError:  # cut short: SQLite refuses it, read its pages
            return _rebuild(bag, source, storage, *_pages_source(source))
    except sqlite3.Error as exc:
        raise RunDataError(f"{source}: cannot read the sqlite3 file ({exc})") from None


__all__ = ["McapScan", "Recovered", "read_mcap_records", "read_sqlite_records", "reindex_bag"]
