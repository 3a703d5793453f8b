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

from piezo_openloop.errors import RunDataError

from .bag import MCAP_MAGIC, BagRecorder, normalize_msgtype
from .runinfo import RUN_INFO_MSGTYPE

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


def _string(body: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", body, pos)
    return bytes(body[pos + 4 : pos + 4 + n]).decode("utf-8"), pos + 4 + n


def _decompress(data: memoryview, compression: str, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    from rosbags.rosbag2.storage_mcap import decompress

    return decompress(bytes(data), compression, size, 0)


def read_mcap_records(path: Path) -> Recovered:
    """Every complete schema, channel and message record of an mcap file, also inside
    chunks; stops at the first truncated record."""
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise RunDataError(f"{path}: not an mcap file (bad magic)")
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    out = Recovered()
    consumed = len(MCAP_MAGIC)

    def visit(op: int, body: memoryview) -> None:
        if op == OP_SCHEMA:
            (sid,) = struct.unpack_from("<H", body, 0)
            schemas[sid], _ = _string(body, 2)
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, _ = _string(body, 4)
            channels[cid] = (topic, schemas.get(sid, ""))
            out.topics.setdefault(topic, schemas.get(sid, ""))
        elif op == OP_MESSAGE:
            cid, _, log_time = struct.unpack_from("<HIQ", body, 0)
            if cid in channels:
                out.messages.append((channels[cid][0], log_time, bytes(body[22:])))

    for op, body, end in _records(data, consumed):
        if op == OP_CHUNK:
            _, _, size, _ = struct.unpack_from("<QQQI", body, 0)
            compression, pos = _string(body, 28)
            (n,) = struct.unpack_from("<Q", body, pos)
            try:
                inner = _decompress(body[pos + 8 : pos + 8 + n], compression, size)
            except Exception:  # a damaged chunk: keep what came before it
                break
            for iop, ibody, _ in _records(inner, 0):
                visit(iop, ibody)
        else:
            visit(op, body)
        consumed = end
    out.truncated_bytes = len(data) - consumed
    return out


def read_sqlite_records(path: Path) -> Recovered:
    """The committed topics and messages of a rosbag2 sqlite3 file; of one cut short,
    those of its complete pages up to the first missing message
    (:func:`~piezo_openloop.io.sqlite_pages.read_sqlite_pages`)."""
    out = Recovered()
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            topics = {i: (n, t) for i, n, t in con.execute("SELECT id, name, type FROM topics")}
            rows = con.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
            for topic_id, stamp, blob in rows:
                if topic_id in topics:
                    out.messages.append((topics[topic_id][0], int(stamp), bytes(blob)))
        finally:
            con.close()
    except sqlite3.DatabaseError:  # cut short (SQLite refuses it): read its pages
        from .sqlite_pages import read_sqlite_pages

        found, messages = read_sqlite_pages(path)
        return Recovered(topics=found, messages=messages)
    except sqlite3.Error as exc:
        raise RunDataError(f"{path}: cannot read the sqlite3 file ({exc})") from None
    out.topics = {name: msgtype for name, msgtype in topics.values()}
    return out


def _storage_file(bag: Path) -> Path:
    if not bag.is_dir():
        raise RunDataError(f"{bag}: not a bag folder")
    files = sorted(bag.glob("*.mcap")) + sorted(bag.glob("*.db3"))
    if len(files) != 1:
        raise RunDataError(f"{bag}: expected one .mcap or .db3 file, found {len(files)}")
    return files[0]


def reindex_bag(bag: str | Path) -> dict[str, int]:
    """Rebuild ``bag`` (a folder) as a finalized bag; returns messages per topic."""
    bag = Path(bag)
    source = _storage_file(bag)
    storage = "mcap" if source.suffix == ".mcap" else "sqlite3"
    rec = read_mcap_records(source) if storage == "mcap" else read_sqlite_records(source)
    topics = {t: normalize_msgtype(m) for t, m in rec.topics.items() if m}
    run_info = [t for t, m in topics.items() if m == RUN_INFO_MSGTYPE]
    if not topics:
        raise RunDataError(f"{source}: no topics recovered: nothing to reindex")
    work = bag.parent / f".{bag.name}.reindex"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    try:
        kwargs = {"run_info_topic": run_info[0]} if run_info else {}
        try:
            writer = BagRecorder(work / bag.name, storage, topics, **kwargs).open()
        except ValueError as exc:
            raise RunDataError(f"{source}: {exc}") from None
        for topic, stamp, data in rec.messages:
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


__all__ = ["Recovered", "read_mcap_records", "read_sqlite_records", "reindex_bag"]
