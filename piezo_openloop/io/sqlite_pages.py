"""The rows of a rosbag2 sqlite3 file that SQLite itself will not open (cut short: a
full disk, a truncated copy), read from its pages (no SQLite call; the file format of
https://www.sqlite.org/fileformat2.html).

Every complete page of the file is scanned; each table-leaf cell whose record has the
shape of a ``topics`` row (id, name, type, serialization format, QoS, hash: text) or a
``messages`` row (id, topic_id, timestamp, data blob) is kept, by rowid (a cell copied by
a B-tree rebalance is the same row).  Rows are appended in rowid order and the writer
puts new pages at the end of the file, so the rows found are the run's first messages;
:func:`read_sqlite_pages` keeps the messages up to the first missing rowid, a prefix.
"""

from __future__ import annotations

import struct
from pathlib import Path

from piezo_openloop.errors import RunDataError

SQLITE_MAGIC = b"SQLite format 3\x00"
TABLE_LEAF = 0x0D


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    """An SQLite varint at ``pos``: (value, position after it)."""
    value = 0
    for i in range(8):
        byte = buf[pos + i]
        value = (value << 7) | (byte & 0x7F)
        if byte < 0x80:
            return value, pos + i + 1
    return (value << 8) | buf[pos + 8], pos + 9


def _values(record: bytes) -> list[object] | None:
    """The column values of a record (None for a malformed one)."""
    try:
        header_size, pos = _varint(record, 0)
        types = []
        while pos < header_size:
            serial, pos = _varint(record, pos)
            types.append(serial)
        out: list[object] = []
        pos = header_size
        sizes = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8}
        for serial in types:
            if serial in (0, 8, 9):
                out.append(None if serial == 0 else serial - 8)
            elif serial in sizes:
                n = sizes[serial]
                out.append(int.from_bytes(record[pos : pos + n], "big", signed=True))
                pos += n
            elif serial == 7:
                out.append(struct.unpack_from(">d", record, pos)[0])
                pos += 8
            elif serial >= 12:
                n = (serial - 12) // 2
                chunk = record[pos : pos + n]
                out.append(bytes(chunk) if serial % 2 == 0 else chunk.decode("utf-8"))
                pos += n
            else:
                return None
        return out if pos <= len(record) else None
    except (IndexError, UnicodeDecodeError, struct.error):
        return None


class _Pages:
    def __init__(self, data: bytes) -> None:
        (size,) = struct.unpack_from(">H", data, 16)
        self.size = 65536 if size == 1 else size
        self.usable = self.size - data[20]
        self.data = data
        self.count = len(data) // self.size  # complete pages only

    def page(self, number: int) -> bytes | None:
        if not 1 <= number <= self.count:
            return None
        return self.data[(number - 1) * self.size : number * self.size]

    def payload(self, page: bytes, pos: int, length: int) -> bytes | None:
        """A cell's payload from ``pos``, following overflow pages (None if cut off)."""
        u = self.usable
        local_max = u - 35
        if length <= local_max:
            return page[pos : pos + length]
        least = (u - 12) * 32 // 255 - 23
        local = least + (length - least) % (u - 4)
        local = local if local <= local_max else least
        parts = [page[pos : pos + local]]
        (nxt,) = struct.unpack_from(">I", page, pos + local)
        remaining = length - local
        while remaining > 0:
            over = self.page(nxt)
            if over is None:
                return None
            take = min(remaining, u - 4)
            parts.append(over[4 : 4 + take])
            remaining -= take
            (nxt,) = struct.unpack_from(">I", over, 0)
        return b"".join(parts)

    def leaf_rows(self) -> list[tuple[int, list[object]]]:
        """(rowid, values) of every table-leaf cell of every complete page (the rowids
        of different tables overlap)."""
        rows: list[tuple[int, list[object]]] = []
        for number in range(1, self.count + 1):
            page = self.page(number)
            assert page is not None
            head = 100 if number == 1 else 0
            if page[head] != TABLE_LEAF:
                continue
            (cells,) = struct.unpack_from(">H", page, head + 3)
            for i in range(cells):
                try:
                    (ptr,) = struct.unpack_from(">H", page, head + 8 + 2 * i)
                    length, pos = _varint(page, ptr)
                    rowid, pos = _varint(page, pos)
                    payload = self.payload(page, pos, length)
                except (IndexError, struct.error):
                    continue
                values = _values(payload) if payload is not None else None
                if values is not None:
                    rows.append((rowid, values))
        return rows


def read_sqlite_pages(path: Path) -> tuple[dict[str, str], list[tuple[str, int, bytes]]]:
    """(topic -> type, messages (topic, bag time ns, CDR) in rowid order up to the first
    missing rowid) of a rosbag2 sqlite3 file, from its complete pages."""
    data = path.read_bytes()
    if not data.startswith(SQLITE_MAGIC) or len(data) < 100:
        raise RunDataError(f"{path}: not an sqlite3 file (bad header)")
    rows = _Pages(data).leaf_rows()
    topics: dict[int, tuple[str, str]] = {}
    messages: dict[int, tuple[int, int, bytes]] = {}
    for rowid, v in rows:
        if len(v) == 6 and v[0] is None and all(isinstance(x, str) for x in v[1:]):
            topics.setdefault(rowid, (str(v[1]), str(v[2])))  # topics: name, type, ...
        elif (
            len(v) == 4
            and v[0] is None
            and isinstance(v[1], int)
            and isinstance(v[2], int)
            and isinstance(v[3], bytes)
        ):
            messages.setdefault(rowid, (v[1], v[2], v[3]))
    out: list[tuple[str, int, bytes]] = []
    rowid = 1
    while rowid in messages:
        topic_id, stamp, blob = messages[rowid]
        if topic_id not in topics:
            break
        out.append((topics[topic_id][0], stamp, blob))
        rowid += 1
    return dict(topics.values()), out


__all__ = ["read_sqlite_pages"]
