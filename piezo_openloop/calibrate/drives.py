"""The drives calibrate plays (no ROS import): the calibration plan of
:mod:`piezo_openloop.identify.plan` for the lab's range and rate, optionally shortened,
the small-amplitude check drive played before it, and where each planned record is cut
into its fitted and its held-out part.

``time_scale`` S (0 < S <= 1, default 1: the plan as planned) compresses the slow
drives in time (``hysteresis``: its ramps S times as long; ``creep``: its hold S times
as long); the triangle rates and the dynamics drives stay as planned (their content is
rate: a compressed one would move it up).  For tests and a first look, not for a model
a lab keeps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from piezo_openloop.identify.plan import REST_S, planned_drives

#: the check drive's step: this share of the range from rest (V), ramped, held, back
CHECK_SHARE = 0.05
CHECK_RAMP_S = 0.2
CHECK_HOLD_S = 0.4
#: drives compressed by time_scale (the others are rate content)
SCALED = ("hysteresis", "creep")
#: the last steps of step_train held out of the fit (of its seven)
HELD_OUT_STEPS = 3


def _scaled(v: np.ndarray, scale: float) -> np.ndarray:
    """The piecewise-linear ``v`` with every segment ``scale`` times as long: its corners
    (and jumps) kept exactly, linear in between."""
    d2 = np.abs(np.diff(v, 2))
    tol = 1e-9 * max(1.0, float(np.ptp(v)))
    corners = np.unique(np.concatenate([[0, v.size - 1], np.flatnonzero(d2 > tol) + 1]))
    at = np.round(corners * scale).astype(int)
    for i in range(1, at.size):  # a jump stays a jump: one sample apart
        at[i] = max(at[i], at[i - 1] + 1)
    return np.interp(np.arange(at[-1] + 1), at, v[corners])


def calibration_drives(
    v_min: float,
    v_max: float,
    fs: float,
    max_amplitude_v: float | None = None,
    time_scale: float = 1.0,
    lead_s: float = 0.0,
) -> dict[str, tuple[str, np.ndarray]]:
    """{name: (part, voltage V)}: the plan (identify/plan.py), ``time_scale`` applied,
    ``lead_s`` (s) more rest before each drive (hardware: the first samples of a
    best-effort sensor may be lost while its path warms up)."""
    if not 0 < time_scale <= 1:
        raise ValueError(f"time_scale: must be in (0, 1], got {time_scale!r}")
    drives = planned_drives(v_min, v_max, fs, max_amplitude_v)
    out = {}
    extra = round(lead_s * fs)
    for name, (part, v) in drives.items():
        if name in SCALED and time_scale != 1:
            lead = max(1, round(REST_S * fs))
            v = np.concatenate([v[:lead], _scaled(v[lead:], time_scale)])
        out[name] = (part, np.concatenate([np.full(extra, v[0]), v]))
    return out


def check_drive(
    v_min: float, v_max: float, fs: float, lead_s: float = 0.0
) -> tuple[np.ndarray, slice, slice]:
    """The check drive (V): rest (``REST_S`` plus ``lead_s``), a ramp of ``CHECK_SHARE``
    of the range towards the larger side, held, and back; with the rest window (the
    last ``REST_S`` of the lead) and the hold window (the hold's second half)."""
    rest = min(max(0.0, v_min), v_max)
    span = v_max - v_min
    target = (
        rest + CHECK_SHARE * span if v_max - rest >= rest - v_min else rest - CHECK_SHARE * span
    )
    tail, ramp, hold = (max(2, round(s * fs)) for s in (REST_S, CHECK_RAMP_S, CHECK_HOLD_S))
    lead = tail + round(lead_s * fs)
    up = rest + (target - rest) * np.arange(1, ramp + 1) / ramp
    v = np.concatenate(
        [np.full(lead, rest), up, np.full(hold, target), up[::-1], np.full(tail, rest)]
    )
    return v, slice(lead - tail, lead), slice(lead + ramp + hold // 2, lead + ramp + hold)


def held_out_from(name: str, v: np.ndarray) -> int | None:
    """Index from which the planned record ``name`` (drive ``v``) is held out of the fit,
    None when it is fitted whole: ``hysteresis`` from its first arrival at the top of
    the range (the minor loops: reversals no triangle had), ``step_train`` from its
    fifth step (the last ``HELD_OUT_STEPS`` and the rest after them)."""
    if name == "hysteresis":
        top = np.flatnonzero(v >= np.max(v) - 1e-9 * max(1.0, float(np.ptp(v))))
        return int(top[0]) + 1 if top.size and top[0] + 1 < v.size else None
    if name == "step_train":
        jumps = np.flatnonzero(np.abs(np.diff(v)) > 0) + 1
        k = jumps.size - HELD_OUT_STEPS - 1  # the last jump is back to rest
        return int(jumps[k]) if k > 0 else None
    return None


def write_drive(path: Path, v: np.ndarray, fs: float, part: str) -> None:
    """A drive CSV as ``plan`` writes it: ``time, voltage`` (s, V)."""
    t = np.arange(v.size) / fs
    with path.open("w", encoding="utf-8") as fh:
        fh.write(f"# sample_rate_hz: {fs:g}\n# planned drive for {part} (V)\ntime,voltage\n")
        np.savetxt(fh, np.column_stack([t, v]), delimiter=",", fmt="%.9g")


def write_drives(
    drives: dict[str, tuple[str, np.ndarray]],
    fs: float,
    out: Path,
    limits: tuple[float, float],
    time_scale: float,
) -> Path:
    """Every drive CSV and ``manifest.yaml`` (the plan's format, ``identify --plan``
    reads it) into ``out``; returns the manifest's path."""
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for name, (part, v) in drives.items():
        write_drive(out / f"{name}.csv", v, fs, part)
        cut = held_out_from(name, v)
        runs.append(
            {
                "name": name,
                "file": f"{name}.csv",
                "part": part,
                "duration_s": float(v.size / fs),
                "samples": int(v.size),
                "voltage_range_v": [float(np.min(v)), float(np.max(v))],
                "held_out_from_s": None if cut is None else float(cut / fs),
            }
        )
    manifest = {
        "sample_rate_hz": float(fs),
        "limits": {"v_min": float(limits[0]), "v_max": float(limits[1])},
        "time_scale": float(time_scale),
        "runs": runs,
        "notes": [],
    }
    path = out / "manifest.yaml"
    path.write_text(yaml.safe_dump(manifest, sort_keys=False), encoding="utf-8")
    return path


__all__ = ["calibration_drives", "check_drive", "held_out_from", "write_drive", "write_drives"]
