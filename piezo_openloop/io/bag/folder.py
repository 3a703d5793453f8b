"""Opening a bag, and telling a finalized one from what a killed recorder leaves (no
metadata.yaml, an mcap without its summary): the advice is ``piezo-openloop reindex``."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader

from piezo_openloop.errors import RunDataError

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


@contextmanager
def reading(path: Path) -> Iterator[Reader]:
    """The open bag (:func:`_open_reader`), closed afterwards; an exception rosbags raises
    on a corrupt file meanwhile (OverflowError, struct.error, ...) becomes the one-line
    :func:`_unreadable`, a RunDataError passes as it is."""
    reader = _open_reader(path)
    try:
        yield reader
    except RunDataError:
        raise
    except Exception as exc:
        raise _unreadable(path, exc) from None
    finally:
        reader.close()
