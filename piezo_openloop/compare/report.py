"""The comparison as a terminal table, a JSON document and PNG plots.

JSON document (``--json``)::

    {"scenario": {"kind": "periodic", "type": "triangle", "source": "config"},
     "baseline": RUN, "runs": [RUN + {"difference": {"summary": {...}, "steps": [...]}}],
     "plots": ["dir/hysteresis_loops.png", ...]}

    RUN = {"file": ..., "label": ..., "chain": {stage: "off"|"on"|shaper type},
           "samples": n, "duration_s": ..., "sample_rate_hz": ...,
           "summary": {figure: value}, "steps": [...], "harmonic": {...},
           "unavailable": {figure: reason}, "notes": [...]}

Figures are SI (m, s, Hz, m/m) or % / dB as their names say; a figure that could not be
computed, or is not finite (a settling time that never settles), is null.  Differences
are run - baseline.

This module: the JSON document and the terminal table; the plots are in :mod:`.plots`,
the compared run (:class:`ComparedRun`) in :mod:`.compared`.  It re-exports their names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .compared import ComparedRun
from .figures import FigureOptions, differences

# the names that moved to the sibling modules stay importable from here
from .plots import BASELINE_COLOR as BASELINE_COLOR
from .plots import MAX_PANELS as MAX_PANELS
from .plots import RUN_COLORS as RUN_COLORS
from .plots import write_plots as write_plots
from .scenario import Scenario


def _plain(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to float, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _run_entry(item: ComparedRun) -> dict[str, Any]:
    run, fig = item.run, item.figures
    return {
        "file": item.path,
        "label": item.label,
        "chain": dict(item.chain),
        "samples": len(run),
        "duration_s": float(run.time[-1] - run.time[0]) if len(run) else 0.0,
        "sample_rate_hz": float(run.sample_rate_hz or 0.0),
        "summary": dict(fig.summary),
        "steps": [dict(s) for s in fig.steps],
        "harmonic": dict(fig.harmonic),
        "unavailable": dict(fig.unavailable),
        "notes": list(fig.notes),
    }


def comparison_document(
    scenario: Scenario,
    baseline: ComparedRun,
    runs: Sequence[ComparedRun],
    options: FigureOptions,
    plots: Sequence[Path] = (),
) -> dict[str, Any]:
    """The JSON document (plain dicts, lists, floats, None) of the comparison."""
    entries = []
    for item in runs:
        entry = _run_entry(item)
        entry["difference"] = differences(item.figures, baseline.figures)
        entries.append(entry)
    doc = {
        "scenario": scenario.to_dict(),
        "options": {
            "skip_s": options.skip_s,
            "stroke_m": options.stroke_m,
            "band": options.band,
            "creep_t0_s": options.creep_t0_s,
            "step_window_s": options.step_window_s,
        },
        "baseline": _run_entry(baseline),
        "runs": entries,
        "plots": [str(p) for p in plots],
    }
    return _plain(doc)


# ---------------------------------------------------------------- terminal table

_UNITS = (  # suffix, display unit, scale
    ("_pct_stroke", "% stroke", 1.0),
    ("_pct_step", "% step", 1.0),
    ("_pct", "%", 1.0),
    ("_m_per_m", "m/m", 1.0),
    ("_db", "dB", 1.0),
    ("_hz", "Hz", 1.0),
    ("_m", "um", 1e6),
    ("_s", "ms", 1e3),
)


def display_name(key: str) -> tuple[str, float]:
    """("figure name (unit)", scale to the display unit) for a figure key."""
    for suffix, unit, scale in _UNITS:
        if key.endswith(suffix):
            return f"{key[: -len(suffix)].replace('_', ' ')} ({unit})", scale
    return key.replace("_", " "), 1.0


def _cell(value: Any, scale: float) -> str:
    if value is None:
        return "n/a"
    value = float(value)
    if math.isinf(value):
        return "never" if value > 0 else "-inf"
    return f"{value * scale:.4g}"


def _rows(items: Sequence[ComparedRun], with_change: bool) -> tuple[list[str], list[list[str]]]:
    keys: list[str] = []
    for item in items:
        keys += [k for k in item.figures.summary if k not in keys]
    base = items[0].figures
    rows = []
    for key in keys:
        name, scale = display_name(key)
        cells = [_cell(item.figures.summary.get(key), scale) for item in items]
        if with_change:
            change = differences(items[1].figures, base)["summary"].get(key)
            cells.append(_cell(change, scale))
        rows.append([name, *cells])
    n_steps = max(len(item.figures.steps) for item in items)
    for j in range(n_steps):
        ref = next(item.figures.steps[j] for item in items if j < len(item.figures.steps))
        title = f"step {j + 1} ({ref['from_m'] * 1e6:.4g} -> {ref['to_m'] * 1e6:.4g} um)"
        for key in ("overshoot_pct", "settling_time_s", "creep_drift_m", "final_error_m"):
            name, scale = display_name(key)
            cells = [
                _cell(item.figures.steps[j].get(key), scale)
                if j < len(item.figures.steps)
                else "n/a"
                for item in items
            ]
            if with_change:
                diff = differences(items[1].figures, base)["steps"]
                cells.append(_cell(diff[j].get(key) if j < len(diff) else None, scale))
            rows.append([f"{title} {name}", *cells])
    return keys, rows


def comparison_table(scenario: Scenario, baseline: ComparedRun, runs: Sequence[ComparedRun]) -> str:
    """Figures side by side: baseline, each run, and run - baseline for a single run."""
    items = [baseline, *runs]
    with_change = len(runs) == 1
    header = [
        "figure",
        "baseline",
        *(["run"] if with_change else [f"run {i + 1}" for i in range(len(runs))]),
    ]
    if with_change:
        header.append("change")
    _, rows = _rows(items, with_change)
    kind = scenario.kind + (f" ({scenario.type})" if scenario.type else "")
    lines = [f"scenario: {kind}, from {scenario.source}"]
    lines.append(f"  baseline: {baseline.legend}")
    for i, item in enumerate(runs):
        lines.append(f"  {'run' if with_change else f'run {i + 1}'}: {item.legend}")
    width = max(len(header[0]), *(len(r[0]) for r in rows)) if rows else len(header[0])
    lines.append(f"{header[0]:<{width}} " + " ".join(f"{h:>12}" for h in header[1:]))
    lines += [f"{r[0]:<{width}} " + " ".join(f"{c:>12}" for c in r[1:]) for r in rows]
    for tag, item in (("baseline", baseline), *((f"run {i + 1}", r) for i, r in enumerate(runs))):
        for what, why in item.figures.unavailable.items():
            lines.append(f"{tag}: {what}: {why}")
        for note in item.figures.notes:
            lines.append(f"{tag}: {note}")
    return "\n".join(lines)
