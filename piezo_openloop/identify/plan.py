"""Calibration plan: the drives a lab records so that ``identify`` can fit every part
(``piezo-openloop plan --config LAB.yaml --out DIR``; no ROS import).

The drives cover the voltage range the compensator may need: the driver limits of the
lab's configuration (``limits.v_min`` .. ``limits.v_max``, V), at its sample rate (Hz).
Every drive starts and ends at rest (``v_rest``: 0 V clipped into the range), held
``REST_S`` first, so that each record starts from the relaxed actuator
(docs/models.md s.1 "Reference frame"):

- ``hysteresis.csv``: triangles between v_min and 1/3, 2/3 and all of the range, then
  minor loops of decreasing size about mid-range and back to rest (reversals of several
  amplitudes: loops of the shaped PI are identifiable, docs/models.md s.2); ramps at
  ``SWEEP_S`` per full range (0.1 Hz);
- ``rates.csv``: full-range triangles at the rates of ``RATES_HZ`` (``RATE_PERIODS``
  periods each), capped at a tenth of the first mode when it is known
  (``first_mode_hz``): the loops at several rates that tell rate dependence from the
  linear dynamics (issue 23);
- ``creep.csv``: rest, a step to mid-range held ``CREEP_HOLD_S`` (docs/models.md s.3);
- only at 1 kHz or more: ``step_train.csv``, steps of mixed sizes up and down
  (``STEP_LEVELS``, ``STEP_DWELL_S`` each), and ``small_signal.csv``, a PRBS of
  ``SMALL_SIGNAL_SHARE`` of the range (below the driver's ``max_amplitude_v`` when its
  frequency guard is on) about mid-range: the records the linear dynamics (dead time,
  amplifier lag, modes) are identified from first (docs/models.md s.4).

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
REST_S = 0.2  # rest held at the start of every drive (s)
RATES_HZ = (1.0, 4.0, 10.0)  # triangle rates of rates.csv (Hz)
RATE_PERIODS = 3
STEP_LEVELS = (0.5, 0.8, 0.3, 0.65, 0.15, 0.9, 0.45)  # share of the range
STEP_DWELL_S = 0.3
SMALL_SIGNAL_SHARE = 0.03  # PRBS amplitude (share of the range)
SMALL_SIGNAL_S = 2.0
PRBS_SAMPLES = 2  # samples per PRBS bit: power up to about fs / 4


def _ramps(
    points: Sequence[float], span: float, fs: float, rate: float | None = None
) -> np.ndarray:
    """Piecewise-linear drive through ``points`` (V) at ``rate`` V/s (default
    ``span / SWEEP_S``)."""
    rate = span / SWEEP_S if rate is None else rate
    out = [np.array([points[0]])]
    for a, b in itertools.pairwise(points):
        n = max(1, round(abs(b - a) / rate * fs))
        out.append(a + (b - a) * np.arange(1, n + 1) / n)
    return np.concatenate(out)


def _rest(v_rest: float, fs: float, seconds: float = REST_S) -> np.ndarray:
    return np.full(max(1, round(seconds * fs)), v_rest)


def planned_drives(
    v_min: float,
    v_max: float,
    fs: float,
    max_amplitude_v: float | None = None,
    first_mode_hz: float | None = None,
) -> dict[str, tuple[str, np.ndarray]]:
    """{name: (part, voltage samples V)} of the plan (module docstring).

    ``max_amplitude_v``: the driver's frequency-guard amplitude (V), None when the guard
    is off; ``first_mode_hz``: the lab's first mode (Hz) when known, which caps the
    triangle rates at a tenth of it."""
    if not v_min < v_max:
        raise ValueError(f"limits: v_min {v_min!r} must be below v_max {v_max!r}")
    if not fs > 0:
        raise ValueError(f"sample_rate_hz: must be > 0, got {fs!r}")
    if first_mode_hz is not None and not first_mode_hz > 0:
        raise ValueError(f"first_mode_hz: must be > 0 (Hz), got {first_mode_hz!r}")
    span = v_max - v_min
    rest = min(max(0.0, v_min), v_max)
    mid = v_min + 0.5 * span
    pts = [rest]
    for share in (1 / 3, 2 / 3, 1.0):
        pts += [v_min, v_min + share * span]
    for share in (0.4, 0.25, 0.1):
        pts += [mid - 0.5 * share * span, mid + 0.5 * share * span]
    pts.append(rest)
    lead = _rest(rest, fs)
    drives = {"hysteresis": ("hysteresis", np.concatenate([lead, _ramps(pts, span, fs)]))}
    cap = fs / 20.0 if first_mode_hz is None else min(fs / 20.0, 0.1 * first_mode_hz)
    rates = [f for f in RATES_HZ if f <= cap]
    if rates:
        parts = [lead, _ramps([rest, v_min], span, fs)]
        for f in rates:
            tri = [v_min]
            for _ in range(RATE_PERIODS):
                tri += [v_max, v_min]
            parts.append(_ramps(tri, span, fs, rate=2 * span * f)[1:])
        parts.append(_ramps([v_min, rest], span, fs)[1:])
        drives["rates"] = ("hysteresis", np.concatenate(parts))
    step_to = rest + 0.5 * (v_max - rest) if v_max > rest else mid
    drives["creep"] = (
        "creep",
        np.concatenate([_rest(rest, fs, 1.0), np.full(round(CREEP_HOLD_S * fs), step_to)]),
    )
    if fs >= MIN_SAMPLE_RATE_HZ["dynamics"]:
        levels = [v_min + span * s for s in STEP_LEVELS]
        dwell = max(1, round(STEP_DWELL_S * fs))
        drives["step_train"] = (
            "dynamics",
            np.concatenate([lead, *(np.full(dwell, lv) for lv in levels), lead]),
        )
        amp = SMALL_SIGNAL_SHARE * span
        if max_amplitude_v:
            amp = min(amp, 0.8 * float(max_amplitude_v))
        bits = np.random.default_rng(23).integers(0, 2, round(SMALL_SIGNAL_S * fs / PRBS_SAMPLES))
        prbs = mid + amp * (2.0 * np.repeat(bits, PRBS_SAMPLES) - 1.0)
        ramp_rate = 2.0 * span  # V/s: 0.5 s per full range
        drives["small_signal"] = (
            "dynamics",
            np.concatenate(
                [
                    lead,
                    _ramps([rest, mid], span, fs, ramp_rate)[1:],
                    _rest(mid, fs, 0.3),
                    prbs,
                    _rest(mid, fs, 0.3),
                    _ramps([mid, rest], span, fs, ramp_rate)[1:],
                    lead,
                ]
            ),
        )
    return drives


def write_plan(
    v_min: float,
    v_max: float,
    fs: float,
    out: str | Path,
    max_amplitude_v: float | None = None,
    first_mode_hz: float | None = None,
) -> Path:
    """Write the drive CSVs and ``manifest.yaml`` into ``out``; returns the manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    drives = planned_drives(v_min, v_max, fs, max_amplitude_v, first_mode_hz)
    for name, (part, v) in drives.items():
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
