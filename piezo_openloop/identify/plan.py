"""Calibration plan: the drives a lab records so that ``identify`` can fit every part
(``piezo-openloop plan --config LAB.yaml --out DIR``; no ROS import).

The drives cover the voltage range the compensator may need: the driver limits of the
lab's configuration (``limits.v_min`` .. ``limits.v_max``, V), at its sample rate (Hz):

- ``hysteresis.csv``: from rest at ``v_rest`` (0 V clipped into the range), triangles
  between v_min and 1/3, 2/3 and all of the range, then minor loops of decreasing size
  about mid-range and back to rest (reversals of several amplitudes: loops of the
  shaped PI are identifiable, docs/models.md s.2); ramps at ``SWEEP_S`` per full range;
- ``creep.csv``: rest for 1 s, a step to mid-range held ``CREEP_HOLD_S`` (docs/models.md s.3);
- ``dynamics.csv`` (only at 1 kHz or more): a staircase of ``STAIR_LEVELS`` levels over
  20 .. 80 % of the range, ``STAIR_DWELL_S`` each (docs/models.md s.4, fitted on the whole
  record).

Each drive is a CSV ``time, voltage`` (s, V) with a ``# sample_rate_hz:`` line;
``manifest.yaml`` names the part each file is for.  ``identify --plan DIR/manifest.yaml
--data RUN ...`` labels a recorded run by the planned drive its file name starts with.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from piezo_openloop.identify.checks import MIN_SAMPLE_RATE_HZ

SWEEP_S = 5.0  # seconds per full-range ramp (a 0.1 Hz full-range triangle)
CREEP_HOLD_S = 120.0
STAIR_LEVELS = 7
STAIR_DWELL_S = 0.5


def _ramps(points: Sequence[float], span: float, fs: float) -> np.ndarray:
    """Piecewise-linear drive through ``points`` (V) at ``span / SWEEP_S`` V/s."""
    rate = span / SWEEP_S
    out = [np.array([points[0]])]
    for a, b in itertools.pairwise(points):
        n = max(1, round(abs(b - a) / rate * fs))
        out.append(a + (b - a) * np.arange(1, n + 1) / n)
    return np.concatenate(out)


def planned_drives(v_min: float, v_max: float, fs: float) -> dict[str, tuple[str, np.ndarray]]:
    """{name: (part, voltage samples V)} of the plan (module docstring)."""
    if not v_min < v_max:
        raise ValueError(f"limits: v_min {v_min!r} must be below v_max {v_max!r}")
    if not fs > 0:
        raise ValueError(f"sample_rate_hz: must be > 0, got {fs!r}")
    span = v_max - v_min
    rest = min(max(0.0, v_min), v_max)
    mid = v_min + 0.5 * span
    pts = [rest]
    for share in (1 / 3, 2 / 3, 1.0):
        pts += [v_min, v_min + share * span]
    for share in (0.4, 0.25, 0.1):
        pts += [mid - 0.5 * share * span, mid + 0.5 * share * span]
    pts.append(rest)
    drives = {"hysteresis": ("hysteresis", _ramps(pts, span, fs))}
    n_rest = max(1, round(fs))
    step_to = rest + 0.5 * (v_max - rest) if v_max > rest else mid
    drives["creep"] = (
        "creep",
        np.concatenate([np.full(n_rest, rest), np.full(round(CREEP_HOLD_S * fs), step_to)]),
    )
    if fs >= MIN_SAMPLE_RATE_HZ["dynamics"]:
        levels = v_min + span * np.linspace(0.2, 0.8, STAIR_LEVELS)
        drives["dynamics"] = ("dynamics", np.repeat(levels, round(STAIR_DWELL_S * fs)))
    return drives


def write_plan(v_min: float, v_max: float, fs: float, out: str | Path) -> Path:
    """Write the drive CSVs and ``manifest.yaml`` into ``out``; returns the manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for name, (part, v) in planned_drives(v_min, v_max, fs).items():
        path = out / f"{name}.csv"
        t = np.arange(v.size) / fs
        with path.open("w", encoding="utf-8") as fh:
            fh.write(f"# sample_rate_hz: {fs:g}\n# planned drive for {part} (V)\ntime,voltage\n")
            np.savetxt(fh, np.column_stack([t, v]), delimiter=",", fmt="%.9g")
        runs.append(
            {
                "name": name,
                "file": path.name,
                "part": part,
                "duration_s": float(v.size / fs),
                "voltage_range_v": [float(np.min(v)), float(np.max(v))],
            }
        )
    notes = []
    if fs < MIN_SAMPLE_RATE_HZ["dynamics"]:
        notes.append(
            f"no dynamics drive: the sample rate {fs:g} Hz is below "
            f"{MIN_SAMPLE_RATE_HZ['dynamics']:g} Hz"
        )
    manifest = {
        "sample_rate_hz": float(fs),
        "limits": {"v_min": float(v_min), "v_max": float(v_max)},
        "runs": runs,
        "notes": notes,
    }
    path = out / "manifest.yaml"
    path.write_text(yaml.safe_dump(manifest, sort_keys=False), encoding="utf-8")
    return path


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The manifest written by :func:`write_plan` (ValueError when it is not one)."""
    data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    if not isinstance(data, Mapping) or not isinstance(data.get("runs"), list):
        raise ValueError(f"{path}: not a calibration plan manifest (no 'runs' list)")
    return dict(data)


def label_from_plan(manifest: Mapping[str, Any], path: str | Path) -> str | None:
    """The part of the planned drive whose name the recorded file name starts with."""
    stem = Path(path).name
    best = None
    for run in manifest["runs"]:
        name = str(run["name"])
        if stem.startswith(name) and (best is None or len(name) > len(best[0])):
            best = (name, str(run["part"]))
    return best[1] if best else None
