"""Lab CSV files (docs/interfaces.md "Lab data: CSV") and the feedforward CSVs.

Format: a header row, comma separated, lines starting with ``#`` are comments and may
carry ``# key: value`` metadata (``sample_rate_hz``, ``channel``, ``t0_ns`` are read).

- lab run: ``time`` (s), ``voltage`` (V, what reached the actuator, i.e.
  ``RunData.drive_voltage``), ``displacement`` (m); optional ``reference`` (m),
  ``temperature`` (degC).  One channel per file, or several: ``voltage_<channel>`` and
  ``displacement_<channel>`` per channel (optional ``reference_<channel>``,
  ``temperature_<channel>``, else the shared ``reference`` / ``temperature``), one
  channel read at a time (:func:`lab_csv_channels`, ``read_lab_csv(path, channel)``).
- reference (feedforward input): ``time`` (s), ``reference`` (m).
- drive (feedforward output): ``time`` (s), ``reference`` (m), ``voltage`` (V).

Column names are matched after stripping blanks, case-insensitively; extra columns are
ignored.  Values are written with ``repr`` (shortest exact form), so a write/read round
trip gives back the same floats.  Every error is a :class:`RunDataError` with a one-line
message naming the file and the column or row at fault (rows count data rows from 1; the
file line number is given too).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from piezo_openloop.errors import RunDataError

from .run_data import DEFAULT_CHANNEL, RunData, estimate_sample_rate

LAB_REQUIRED = ("time", "voltage", "displacement")
LAB_OPTIONAL = ("reference", "temperature")


class CsvTable(NamedTuple):
    """Parsed columns (float64 arrays) and ``# key: value`` metadata of one CSV file."""

    columns: dict[str, np.ndarray]
    metadata: dict[str, str]


class ReferenceCsv(NamedTuple):
    """A reference trajectory: time (s), reference (m), sample_rate_hz (Hz)."""

    time: np.ndarray
    reference: np.ndarray
    sample_rate_hz: float


class DriveCsv(NamedTuple):
    """A drive waveform: time (s), reference (m), voltage (V), sample_rate_hz (Hz)."""

    time: np.ndarray
    reference: np.ndarray
    voltage: np.ndarray
    sample_rate_hz: float


def _column_values(path: Path, name: str, cells: list[str], line_numbers: list[int]) -> np.ndarray:
    try:
        values = np.array(cells, dtype=np.float64)
    except ValueError:
        values = None
    if values is None or not np.all(np.isfinite(values)):
        for row, (cell, line) in enumerate(zip(cells, line_numbers, strict=True), start=1):
            try:
                value = float(cell)
            except ValueError:
                raise RunDataError(
                    f"{path}: row {row} (line {line}), column '{name}': "
                    f"non-numeric value {cell.strip()!r}"
                ) from None
            if not math.isfinite(value):
                raise RunDataError(
                    f"{path}: row {row} (line {line}), column '{name}': "
                    f"{cell.strip()} value (NaN/inf not allowed)"
                )
        raise RunDataError(f"{path}: column '{name}': unreadable values")  # pragma: no cover
    return values


def read_csv_table(
    path: str | Path, required: Sequence[str], optional: Sequence[str] = ()
) -> CsvTable:
    """Parse a comma-separated file with a header row and ``#`` comments.

    Returns the ``required`` and present ``optional`` columns as float64 arrays (all
    finite) and the metadata comments.  A ``time`` column must be strictly increasing.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
        raise RunDataError(f"{path}: cannot read CSV file ({reason})") from None
    metadata: dict[str, str] = {}
    header: list[str] | None = None
    rows: list[list[str]] = []
    line_numbers: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, sep, value = stripped[1:].partition(":")
            if sep and key.strip():
                metadata[key.strip()] = value.strip()
            continue
        if header is None:
            header = [h.strip().lower() for h in line.split(",")]
            header_line = number
            continue
        rows.append(line.split(","))
        line_numbers.append(number)
    if header is None:
        raise RunDataError(f"{path}: empty file (no header row)")
    seen: set[str] = set()
    for name in header:
        if not name:
            raise RunDataError(f"{path}: line {header_line}: empty column name in header")
        if name in seen:
            raise RunDataError(f"{path}: line {header_line}: column '{name}' appears twice")
        seen.add(name)
    for name in required:
        if name not in seen:
            raise RunDataError(f"{path}: missing column '{name}' (header has: {', '.join(header)})")
    if not rows:
        raise RunDataError(f"{path}: no data rows after the header")
    width = len(header)
    for row, (cells, line) in enumerate(zip(rows, line_numbers, strict=True), start=1):
        if len(cells) != width:
            raise RunDataError(
                f"{path}: row {row} (line {line}): {len(cells)} values for {width} columns"
            )
    columns: dict[str, np.ndarray] = {}
    for name in (*required, *(o for o in optional if o in seen)):
        j = header.index(name)
        columns[name] = _column_values(path, name, [r[j] for r in rows], line_numbers)
    if "time" in columns:
        time = columns["time"]
        bad = np.flatnonzero(np.diff(time) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise RunDataError(
                f"{path}: row {k + 1} (line {line_numbers[k]}), column 'time': "
                f"{float(time[k])!r} s is not after the previous {float(time[k - 1])!r} s "
                "(time must increase strictly)"
            )
    return CsvTable(columns, metadata)


def _metadata_float(path: Path, metadata: Mapping[str, str], key: str) -> float:
    if key not in metadata:
        return 0.0
    try:
        value = float(metadata[key])
    except ValueError:
        raise RunDataError(f"{path}: comment '{key}': not a number ({metadata[key]!r})") from None
    if not math.isfinite(value) or value < 0:
        raise RunDataError(f"{path}: comment '{key}': invalid value {metadata[key]!r}")
    return value


def _sample_rate(path: Path, metadata: Mapping[str, str], time: np.ndarray) -> float:
    rate = _metadata_float(path, metadata, "sample_rate_hz")
    return rate if rate > 0 else estimate_sample_rate(time)


def _header(path: Path) -> list[str]:
    """The header row's column names (stripped, lower case), as read_csv_table reads it."""
    try:
        with path.open(encoding="utf-8-sig") as f:
            for line in f:
                stripped = line.strip()
                if stripped and not stripped.startswith("#"):
                    return [h.strip().lower() for h in line.split(",")]
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
        raise RunDataError(f"{path}: cannot read CSV file ({reason})") from None
    raise RunDataError(f"{path}: empty file (no header row)")


def _channels_of(header: Sequence[str]) -> list[str]:
    """Channel names of a multi-channel header (``voltage_<c>`` with ``displacement_<c>``,
    in header order); [] when the file has the single-channel ``voltage`` and
    ``displacement`` columns (those take precedence)."""
    names = set(header)
    if "voltage" in names and "displacement" in names:
        return []
    return [
        h[len("voltage_") :]
        for h in header
        if h.startswith("voltage_") and len(h) > 8 and f"displacement_{h[8:]}" in names
    ]


def lab_csv_channels(path: str | Path) -> list[str]:
    """The channels a lab CSV holds: its ``# channel:`` (default ``"actuator"``) for a
    single-channel file, the ``<channel>`` names of its ``voltage_<channel>`` /
    ``displacement_<channel>`` column pairs otherwise (lower case, header order)."""
    path = Path(path)
    channels = _channels_of(_header(path))
    if channels:
        return channels
    return [read_lab_csv(path).channel]  # (reads the whole file: its '# channel:')


def read_lab_csv(path: str | Path, channel: str | None = None) -> RunData:
    """Read a lab CSV into a RunData (``voltage`` -> ``drive_voltage``).

    Metadata comments used: ``sample_rate_hz`` (Hz, else estimated from ``time``),
    ``channel`` (default ``"actuator"``), ``t0_ns`` (int, default 0).  A multi-channel
    file (``voltage_<c>``, ``displacement_<c>`` column pairs) gives channel ``channel``
    (matched case-insensitively; default the first pair's), its ``reference_<c>`` /
    ``temperature_<c>`` or else the shared ``reference`` / ``temperature`` columns; a
    ``channel`` it does not hold is an error naming the ones it does.  A single-channel
    file holds its ``# channel:``; another ``channel`` is an error.
    """
    path = Path(path)
    channels = _channels_of(_header(path))
    if channels:
        return _read_channel(path, channels, channel)
    columns, metadata = read_csv_table(path, LAB_REQUIRED, LAB_OPTIONAL)
    own = metadata.get("channel", "") or DEFAULT_CHANNEL
    if channel is not None and channel != own:
        raise RunDataError(f"{path}: channel '{channel}' not in file (it holds '{own}')")
    return _lab_run(path, columns, metadata, own)


def _read_channel(path: Path, channels: list[str], channel: str | None) -> RunData:
    name = channels[0] if channel is None else channel.strip().lower()
    if name not in channels:
        raise RunDataError(
            f"{path}: channel '{channel}' not in file (it holds {', '.join(channels)})"
        )
    own = {c: f"{c}_{name}" for c in ("voltage", "displacement", *LAB_OPTIONAL)}
    header = set(_header(path))
    optional = [own[c] if own[c] in header else c for c in LAB_OPTIONAL]
    columns, metadata = read_csv_table(
        path, ("time", own["voltage"], own["displacement"]), optional
    )
    picked = {"time": columns["time"]}
    picked["voltage"] = columns[own["voltage"]]
    picked["displacement"] = columns[own["displacement"]]
    for c, col in zip(LAB_OPTIONAL, optional, strict=True):
        if col in columns:
            picked[c] = columns[col]
    return _lab_run(path, picked, metadata, name)


def _lab_run(
    path: Path, columns: Mapping[str, np.ndarray], metadata: Mapping[str, str], channel: str
) -> RunData:
    t0_ns = 0
    if "t0_ns" in metadata:
        try:
            t0_ns = int(metadata["t0_ns"])
        except ValueError:
            raise RunDataError(
                f"{path}: comment 't0_ns': not an integer ({metadata['t0_ns']!r})"
            ) from None
    try:
        return RunData(
            time=columns["time"],
            reference=columns.get("reference"),
            drive_voltage=columns["voltage"],
            displacement=columns["displacement"],
            temperature=columns.get("temperature"),
            channel=channel,
            sample_rate_hz=_sample_rate(path, metadata, columns["time"]),
            source=str(path),
            t0_ns=t0_ns,
        )
    except ValueError as exc:
        raise RunDataError(f"{path}: {exc}") from None


def _write_table(
    path: Path,
    columns: Mapping[str, np.ndarray],
    comments: Iterable[str],
    overwrite: bool,
) -> None:
    if path.exists() and not overwrite:
        raise RunDataError(f"{path}: file exists (not overwriting)")
    n = None
    for name, values in columns.items():
        if values.ndim != 1 or (n is not None and values.size != n):
            raise ValueError(f"column '{name}': expected 1-D of the same length as time")
        n = values.size
        if not np.all(np.isfinite(values)):
            raise ValueError(
                f"column '{name}': contains NaN/inf (missing samples); "
                "drop them first, e.g. RunData.drop_missing()"
            )
    if "time" in columns and np.any(np.diff(columns["time"]) <= 0):
        raise ValueError("column 'time': must increase strictly")
    lines = [f"# {c}" for c in comments]
    lines.append(",".join(columns))
    as_lists = [v.tolist() for v in columns.values()]
    lines.extend(",".join(map(repr, row)) for row in zip(*as_lists, strict=True))
    try:
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise RunDataError(f"{path}: cannot write CSV file ({exc.strerror})") from None


def write_lab_csv(path: str | Path, run: RunData, *, overwrite: bool = False) -> None:
    """Write ``run`` as a lab CSV (time, voltage, displacement[, reference][, temperature]).

    ``voltage`` is ``run.voltage`` (drive_voltage, else voltage_command).  Metadata
    comments: sample_rate_hz, channel, t0_ns, and scenario / plant_preset from run_info.
    Raises ValueError when a needed signal is absent or holds NaN (missing samples).
    """
    path = Path(path)
    if run.voltage is None:
        raise ValueError("run: no drive_voltage or voltage_command for column 'voltage'")
    if run.displacement is None:
        raise ValueError("run: no displacement for column 'displacement'")
    columns = {"time": run.time, "voltage": run.voltage, "displacement": run.displacement}
    for name in LAB_OPTIONAL:
        if getattr(run, name) is not None:
            columns[name] = getattr(run, name)
    comments = [
        "piezo_openloop lab run: time s, voltage V, displacement m, reference m, temperature degC",
        f"sample_rate_hz: {run.sample_rate_hz!r}",
        f"channel: {run.channel}",
        f"t0_ns: {run.t0_ns}",
    ]
    for key in ("scenario", "plant_preset", "package_version"):
        value = str(run.run_info.get(key, ""))
        if value and "\n" not in value:
            comments.append(f"{key}: {value}")
    _write_table(path, columns, comments, overwrite)


def read_reference_csv(path: str | Path) -> ReferenceCsv:
    """Read a feedforward reference CSV (``time`` s, ``reference`` m)."""
    path = Path(path)
    columns, metadata = read_csv_table(path, ("time", "reference"))
    return ReferenceCsv(
        columns["time"], columns["reference"], _sample_rate(path, metadata, columns["time"])
    )


def write_reference_csv(
    path: str | Path,
    time: np.ndarray,
    reference: np.ndarray,
    *,
    sample_rate_hz: float | None = None,
    overwrite: bool = False,
) -> None:
    """Write a reference CSV (``time`` s, ``reference`` m)."""
    columns = {"time": np.asarray(time, float), "reference": np.asarray(reference, float)}
    comments = [] if not sample_rate_hz else [f"sample_rate_hz: {float(sample_rate_hz)!r}"]
    _write_table(Path(path), columns, comments, overwrite)


def read_drive_csv(path: str | Path) -> DriveCsv:
    """Read a drive CSV (``time`` s, ``reference`` m, ``voltage`` V)."""
    path = Path(path)
    columns, metadata = read_csv_table(path, ("time", "reference", "voltage"))
    return DriveCsv(
        columns["time"],
        columns["reference"],
        columns["voltage"],
        _sample_rate(path, metadata, columns["time"]),
    )


def write_drive_csv(
    path: str | Path,
    time: np.ndarray,
    reference: np.ndarray,
    voltage: np.ndarray,
    *,
    sample_rate_hz: float | None = None,
    comments: Iterable[str] = (),
    overwrite: bool = False,
) -> None:
    """Write the feedforward output: one row per sample, ``time`` s, ``reference`` m,
    ``voltage`` V (the drive voltage to play through the lab's DAQ)."""
    columns = {
        "time": np.asarray(time, float),
        "reference": np.asarray(reference, float),
        "voltage": np.asarray(voltage, float),
    }
    head = ["piezo_openloop feedforward drive: time s, reference m, voltage V"]
    if sample_rate_hz:
        head.append(f"sample_rate_hz: {float(sample_rate_hz)!r}")
    _write_table(Path(path), columns, [*head, *comments], overwrite)
