"""calibrate's steps (no ROS import: the graph runs as node processes, graph/launcher.py).

Layout of DIR: ``plan/`` (the drive CSVs and manifest.yaml), ``bags/<drive>`` (one bag
per drive, ``bags/<drive>.done`` once it is complete: a later calibrate into the same
DIR plays it no more), ``bags/check`` (the check drive), ``model.yaml``,
``calibrated.yaml`` (LAB.yaml with the three stages on the model), ``report.md`` and
its PNGs.  Ctrl-C (SIGTERM, SIGHUP) during a drive: the graph stops and the bag is
finalized (graph/launcher.py); on hardware a ramp from the last drive voltage to rest
is played before calibrate exits.
"""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.calibrate.drives import (
    calibration_drives,
    check_drive,
    write_drive,
    write_drives,
)
from piezo_openloop.calibrate.lab import Lab, drive_run
from piezo_openloop.calibrate.safety import check_response
from piezo_openloop.errors import CommandError, GraphError, RunDataError
from piezo_openloop.graph.launcher import run_graph
from piezo_openloop.io import load_run
from piezo_openloop.io.run_data import RunData

#: a hardware record is complete with at least this share of its displacement samples
MIN_RECEIVED_SHARE = 0.98
#: hardware: a gap of lost samples up to this long (s) is interpolated
MAX_GAP_S = 0.05
#: hardware: rest (s) before every drive: while a best-effort sensor's path warms up
HARDWARE_LEAD_S = 1.0


def lead_s(lab: Lab) -> float:
    """More rest before every drive on hardware (drives.calibration_drives)."""
    return 0.0 if lab.simulated else HARDWARE_LEAD_S


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


@dataclass
class Recorded:
    """The planned records: name -> (part, RunData, held-out-from s or None)."""

    runs: dict[str, tuple[str, RunData, float | None]] = field(default_factory=dict)
    played_s: float = 0.0
    planned_s: float = 0.0


def play(lab: Lab, drive_csv: Path, bag: Path, name: str) -> RunData:
    """Play one drive through the graph into ``bag``; the recorded run."""
    run = drive_run(lab, drive_csv)
    try:
        run_graph(run, bag, scenario_name=f"calibrate:{name}", storage="mcap")
    except KeyboardInterrupt:
        if not lab.simulated:
            to_rest(lab, bag)
        raise
    return load_run(bag)


def to_rest(lab: Lab, bag: Path) -> None:
    """After an interrupted hardware drive: ramp from its last recorded drive voltage to
    rest at a tenth of the slew limit (the driver's limits in force), best effort."""
    try:
        last = load_run(bag).voltage
        v0 = float(last[np.isfinite(last)][-1]) if last is not None else lab.v_rest
    except (RunDataError, IndexError, ValueError):
        return
    if abs(v0 - lab.v_rest) < 1e-9:
        return
    from piezo_openloop.graph.runconfig import resolve_run

    slew = float(resolve_run(lab.path, None, None)["actuator_driver"]["limits.slew_rate_v_per_s"])
    rate = min(0.1 * slew, 0.5 * (lab.v_max - lab.v_min))  # V/s: 2 s per full range at most
    n = max(2, round(abs(v0 - lab.v_rest) / max(rate, 1e-9) * lab.fs))
    v = np.concatenate(
        [np.linspace(v0, lab.v_rest, n), np.full(max(2, round(0.2 * lab.fs)), lab.v_rest)]
    )
    path = bag.parent / f"{bag.name}_to_rest.csv"
    write_drive(path, v, lab.fs, "rest")
    rest_bag = bag.parent / f"{bag.name}_to_rest"
    shutil.rmtree(rest_bag, ignore_errors=True)
    _say(f"calibrate: interrupted; ramping {v0:.3g} V -> {lab.v_rest:g} V (rest)")
    try:
        run_graph(drive_run(lab, path), rest_bag, scenario_name="calibrate:to_rest")
    except (GraphError, KeyboardInterrupt):
        _say(
            "calibrate: the ramp to rest did not complete; the driver's watchdog holds the "
            "safe state"
        )


def checked(lab: Lab, out: Path, say: Callable[[str], None] = _say) -> float:
    """Play the check drive (bags/check, replayed every time) and judge it; its gain m/V."""
    v, rest, hold = check_drive(lab.v_min, lab.v_max, lab.fs, lead_s(lab))
    path = out / "plan" / "check.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_drive(path, v, lab.fs, "check")
    bag = out / "bags" / "check"
    shutil.rmtree(bag, ignore_errors=True)
    shutil.rmtree(bag.parent / "check_logs", ignore_errors=True)
    bag.parent.mkdir(parents=True, exist_ok=True)
    say(f"check drive: {np.max(np.abs(v - lab.v_rest)):.3g} V from rest, {v.size / lab.fs:.2f} s")
    try:
        run = play(lab, path, bag, "check")
    except (GraphError, RunDataError):
        log = bag.parent / "check_logs" / "reference_generator.log"
        text = log.read_text("utf-8", errors="replace") if log.is_file() else ""
        if "displacement has no publisher" in text:  # the generator waited for the sensor
            check_response(v, None, rest, hold, "displacement")  # the one-line verdict
        raise
    y = None if run.displacement is None else _on_grid(run, v.size)
    gain = check_response(v, y, rest, hold, "displacement")
    say(f"check drive: the sensor answers, {gain * 1e6:.4g} um/V")
    return gain


def _on_grid(run: RunData, n: int) -> np.ndarray:
    """The displacement on the drive's first n samples (NaN where lost)."""
    y = np.full(n, np.nan)
    m = min(n, len(run))
    y[:m] = run.displacement[:m]
    return y


def _complete(bag: Path, samples: int) -> RunData | None:
    """The recorded run when ``bag`` is complete (its .done marker, readable, the
    planned samples), else None."""
    marker = bag.parent / f"{bag.name}.done"
    if not (marker.is_file() and bag.exists()):
        return None
    try:
        info = json.loads(marker.read_text(encoding="utf-8"))
        run = load_run(bag)
    except (RunDataError, ValueError, OSError):
        return None
    return run if info.get("samples") == samples else None


def _gaps(lost: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of every run of True in ``lost``."""
    edges = np.diff(np.concatenate([[0], lost.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist(), strict=True))


def _trimmed(
    run: RunData, n: int, simulated: bool, name: str, say: Callable[[str], None] = _say
) -> RunData:
    """The planned n samples of a recorded drive (the watchdog's ramp after them cut).
    Hardware (a best-effort sensor): samples lost at the resting ends are dropped, gaps
    of at most ``MAX_GAP_S`` inside are filled by linear interpolation (said on stderr);
    a CommandError when longer gaps hold more than 1 - ``MIN_RECEIVED_SHARE`` of the
    samples.  On the simulator nothing may be lost."""
    run = run.select(slice(0, n))
    y = run.displacement
    if y is None or not np.any(np.isfinite(y)) or run.voltage is None:
        raise CommandError(f"drive {name}: no displacement recorded")
    lost = ~np.isfinite(y) | ~np.isfinite(run.voltage)
    if not lost.any():
        return run
    if simulated:
        raise CommandError(f"drive {name}: {int(lost.sum())} displacement samples missing")
    got = np.flatnonzero(~lost)
    v = run.voltage
    if np.all(v[: got[0]] == v[0]) and np.all(v[got[-1] + 1 :] == v[-1]):
        run = run.select(slice(got[0], got[-1] + 1))  # the resting ends
        lost = lost[got[0] : got[-1] + 1]
    short = max(1, round(MAX_GAP_S * run.sample_rate_hz))
    long_lost = sum(length for _, length in _gaps(lost) if length > short)
    if long_lost > (1.0 - MIN_RECEIVED_SHARE) * lost.size or not np.isfinite(run.voltage).all():
        share = 100 * (1.0 - lost.mean())
        raise CommandError(
            f"drive {name}: only {share:.1f} % of the displacement samples arrived, "
            f"{long_lost} of them lost in gaps longer than {MAX_GAP_S:g} s"
        )
    if lost.any():
        k = np.arange(lost.size)
        y = run.displacement.copy()
        y[lost] = np.interp(k[lost], k[~lost], y[~lost])
        run.displacement = y
        say(f"drive {name}: {int(lost.sum())} lost displacement samples interpolated")
    return run


def record_plan(
    lab: Lab, out: Path, time_scale: float = 1.0, say: Callable[[str], None] = _say
) -> Recorded:
    """Plan the drives, play each one not yet recorded; the records."""
    drives = calibration_drives(
        lab.v_min, lab.v_max, lab.fs, lab.max_amplitude_v, time_scale, lead_s(lab)
    )
    manifest = write_drives(drives, lab.fs, out / "plan", (lab.v_min, lab.v_max), time_scale)
    rec = Recorded()
    rec.planned_s = sum(v.size for _, v in drives.values()) / lab.fs
    say(f"plan: {len(drives)} drives, {rec.planned_s:.1f} s of actuator time ({manifest})")
    import yaml

    entries = {e["name"]: e for e in yaml.safe_load(manifest.read_text(encoding="utf-8"))["runs"]}
    for i, (name, (part, v)) in enumerate(drives.items(), 1):
        bag = out / "bags" / name
        head = f"drive {i}/{len(drives)} {name} ({part}, {v.size / lab.fs:.1f} s)"
        run = _complete(bag, v.size)
        if run is not None:
            say(f"{head}: recorded already ({bag})")
        else:
            for old in (bag, bag.parent / f"{name}_logs"):
                if old.exists():
                    aside = old.parent / f"{old.name}.incomplete"
                    shutil.rmtree(aside, ignore_errors=True)
                    old.rename(aside)
            say(f"{head}: playing")
            run = play(lab, out / "plan" / f"{name}.csv", bag, name)
            rec.played_s += v.size / lab.fs
            marker = bag.parent / f"{name}.done"
            marker.write_text(json.dumps({"samples": int(v.size)}), encoding="utf-8")
            say(f"{head}: recorded {bag}")
        rec.runs[name] = (
            part,
            _trimmed(run, v.size, lab.simulated, name, say),
            entries[name]["held_out_from_s"],
        )
    return rec


def identify_records(rec: Recorded, time_scale: float, say: Callable[[str], None] = _say) -> Any:
    """identify as ``identify --plan`` does, on the fitted parts of the records."""
    from piezo_openloop.identify import IdentificationError, identify_model
    from piezo_openloop.identify.plan import CREEP_HOLD_S

    runs = []
    for _name, (part, run, cut) in rec.runs.items():
        fitted = run if cut is None else run.select(run.time < cut)
        runs.append((part, fitted))
    parts = sorted({p for p, _ in runs}, key=("hysteresis", "creep", "dynamics").index)
    options: dict[str, Any] = {"hysteresis_model": "auto", "creep_form": "auto", "shaper": "auto"}
    if time_scale < 1:
        options["min_hold_s"] = 0.5 * CREEP_HOLD_S * time_scale
    try:
        return identify_model(runs, parts, options, progress=say)
    except IdentificationError as exc:
        if "dynamics" not in parts or "dynamics" not in str(exc):
            raise CommandError(f"identify: {exc}") from None
        # the mode is not identifiable here (e.g. near fs / 2): the rest still is
        say(f"identify: no dynamics ({exc}); identifying hysteresis and creep without them")
        rest = [(p, r) for p, r in runs if p != "dynamics"]
        try:
            model = identify_model(rest, [p for p in parts if p != "dynamics"], options, say)
        except IdentificationError as again:
            raise CommandError(f"identify: {again}") from None
        model.details.setdefault("notes", {}).setdefault("items", []).append(
            f"dynamics not identified: {exc}"
        )
        return model


__all__ = ["Recorded", "checked", "identify_records", "play", "record_plan"]
