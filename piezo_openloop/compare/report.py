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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.io import RunData

from .figures import FigureOptions, RunFigures, differences
from .scenario import Scenario

BASELINE_COLOR = "C3"
RUN_COLORS = ("C0", "C2", "C1", "C4", "C5", "C6")
MAX_PANELS = 6


@dataclass
class ComparedRun:
    """One run of the comparison: where it came from, what ran, its figures."""

    path: str
    run: RunData
    label: str
    chain: dict[str, str]
    figures: RunFigures

    @property
    def legend(self) -> str:
        return f"{Path(self.path).name} ({self.label})" if self.label else Path(self.path).name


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


# ---------------------------------------------------------------- plots


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _styled(items: Sequence[ComparedRun]) -> list[tuple[ComparedRun, str, str]]:
    out = [(items[0], BASELINE_COLOR, f"baseline: {items[0].legend}")]
    for i, item in enumerate(items[1:]):
        out.append((item, RUN_COLORS[i % len(RUN_COLORS)], item.legend))
    return out


def _save(fig, path: Path, paths: list[Path], legend_from=None) -> None:
    """Save a figure; with ``legend_from`` (an axes) one legend for all panels, below."""
    if legend_from is None:
        fig.tight_layout()
    else:
        handles, labels = legend_from.get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8)
        fig.tight_layout(rect=(0.0, 0.03 + 0.03 * math.ceil(len(labels) / 3), 1.0, 1.0))
    fig.savefig(path, dpi=110)
    paths.append(path)


def _plot_error_over_time(plt, styled, out: Path, paths: list[Path]) -> None:
    with_ref = [(it, c, lab) for it, c, lab in styled if it.run.reference is not None]
    fig, ax = plt.subplots(2 if with_ref else 1, 1, figsize=(10, 6), sharex=True, squeeze=False)
    ax = ax[:, 0]
    ref_drawn = False
    for item, color, label in styled:
        run = item.run
        ax[0].plot(run.time, 1e6 * run.displacement, color=color, lw=0.8, label=label)
        if run.reference is not None and not ref_drawn:
            ax[0].plot(run.time, 1e6 * run.reference, "k:", lw=0.8, label="reference")
            ref_drawn = True
    ax[0].set(ylabel="displacement (um)")
    for item, color, label in with_ref:
        run = item.run
        ax[1].plot(
            run.time, 1e6 * (run.displacement - run.reference), color=color, lw=0.8, label=label
        )
    if with_ref:
        ax[1].set(ylabel="tracking error y - y_r (um)")
    ax[-1].set(xlabel="time (s)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    _save(fig, out / "error_over_time.png", paths)
    plt.close(fig)


def _plot_hysteresis_loops(plt, styled, out: Path, paths: list[Path], skip_s: float) -> None:
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    lo, hi = np.inf, -np.inf
    for item, color, label in styled:
        run = item.run
        if run.reference is None:
            continue
        keep = run.time >= run.time[0] + skip_s
        r, y = 1e6 * run.reference[keep], 1e6 * run.displacement[keep]
        ax[0].plot(r, y, color=color, lw=0.8, label=label)
        ax[1].plot(r, y - r, color=color, lw=0.8, label=label)
        lo, hi = min(lo, float(np.min(r))), max(hi, float(np.max(r)))
    if np.isfinite(lo):
        ax[0].plot([lo, hi], [lo, hi], "k:", lw=0.8, label="ideal")
    ax[0].set(xlabel="reference (um)", ylabel="displacement (um)", title="hysteresis loop")
    ax[1].set(xlabel="reference (um)", ylabel="tracking error (um)", title="error per branch")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    _save(fig, out / "hysteresis_loops.png", paths)
    plt.close(fig)


def _step_windows(
    items: Sequence[ComparedRun], options: FigureOptions
) -> list[tuple[float, float]]:
    steps = items[0].figures.steps
    windows = []
    for j, st in enumerate(steps):
        hold = st["t_end_s"] - st["t_step_s"]
        settle = [
            it.figures.steps[j].get("settling_time_s") for it in items if j < len(it.figures.steps)
        ]
        finite = [s for s in settle if s is not None and math.isfinite(s)]
        # zoom on the fastest response (a creep-dominated settling time would hide it)
        span = max(0.1, 3.0 * min(finite)) if finite else options.step_window_s
        windows.append((st["t_step_s"], min(hold, options.step_window_s, span)))
    return windows


def _panels(plt, n: int, figsize_row: tuple[float, float]):
    n = min(n, MAX_PANELS)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, ax = plt.subplots(
        rows, cols, figsize=(figsize_row[0] * cols, figsize_row[1] * rows), squeeze=False
    )
    for a in ax.flat[n:]:
        a.set_visible(False)
    return fig, list(ax.flat[:n])


def _plot_step_responses(plt, styled, items, out: Path, paths: list[Path], options) -> None:
    windows = _step_windows(items, options)
    if not windows:
        return
    fig, axes = _panels(plt, len(windows), (4.5, 3.5))
    for j, (a, (t_step, span)) in enumerate(zip(axes, windows, strict=False)):
        for item, color, label in styled:
            run = item.run
            sel = (run.time >= t_step - 0.1 * span) & (run.time <= t_step + span)
            a.plot(
                1e3 * (run.time[sel] - t_step),
                1e6 * run.displacement[sel],
                color=color,
                lw=0.9,
                label=label,
            )
        base = items[0].run
        sel = (base.time >= t_step - 0.1 * span) & (base.time <= t_step + span)
        a.plot(
            1e3 * (base.time[sel] - t_step),
            1e6 * base.reference[sel],
            "k:",
            lw=0.8,
            label="reference",
        )
        a.set(xlabel="time after step (ms)", ylabel="displacement (um)", title=f"step {j + 1}")
        a.grid(alpha=0.3)
    _save(fig, out / "step_responses.png", paths, legend_from=axes[0])
    plt.close(fig)


def _plot_creep_curves(plt, styled, items, out: Path, paths: list[Path], options) -> None:
    t0 = options.creep_t0_s
    steps = items[0].figures.steps
    holds = [(st["t_step_s"], st["t_end_s"]) for st in steps] or [
        (float(items[0].run.time[0]), float(items[0].run.time[-1]))
    ]
    holds = [(a, b) for a, b in holds if b - a > 2 * t0]
    if not holds:
        return
    fig, axes = _panels(plt, len(holds), (4.5, 3.5))
    for j, (a, (t_step, t_end)) in enumerate(zip(axes, holds, strict=False)):
        for item, color, label in styled:
            run = item.run
            sel = (run.time >= t_step + t0) & (run.time <= t_end)
            if not np.any(sel):
                continue
            y, ts = run.displacement[sel], run.time[sel]
            start = ts <= ts[0] + min(0.01, 0.25 * t0)  # as metrics.creep_drift's window
            a.plot(ts - t_step, 1e6 * (y - np.mean(y[start])), color=color, lw=0.8, label=label)
        a.set(
            xlabel="time after step (s)",
            ylabel=f"y - y(t0 = {t0:g} s) (um)",
            title=f"creep, hold {j + 1}" if steps else "creep",
        )
        a.grid(alpha=0.3)
    _save(fig, out / "creep_curves.png", paths, legend_from=axes[0])
    plt.close(fig)


def _plot_harmonic(plt, styled, out: Path, paths: list[Path]) -> None:
    have = [(it, c, lab) for it, c, lab in styled if it.figures.harmonic]
    if not have:
        return
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for item, color, label in have:
        h = item.figures.harmonic
        f, g = np.asarray(h["freqs_hz"]), np.asarray(h["gain"])
        static = item.figures.summary.get("static_gain_m_per_m") or g[0]
        ax[0].semilogx(f, 20 * np.log10(g / static), "o-", color=color, ms=3, label=label)
        ax[1].semilogx(
            f, np.degrees(np.unwrap(h["phase_rad"])), "o-", color=color, ms=3, label=label
        )
    ax[0].set(ylabel="gain / static gain (dB)", title="harmonic response reference -> y")
    ax[1].set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    for a in ax:
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=8)
    _save(fig, out / "harmonic_response.png", paths)
    plt.close(fig)


def write_plots(
    out: str | Path,
    scenario: Scenario,
    baseline: ComparedRun,
    runs: Sequence[ComparedRun],
    options: FigureOptions,
) -> list[Path]:
    """PNG plots into folder ``out`` (created); returns the files written.

    Always ``error_over_time.png`` (displacement, reference and tracking error); per kind
    ``hysteresis_loops.png`` (periodic), ``step_responses.png`` and ``creep_curves.png``
    (step), ``creep_curves.png`` (hold), ``harmonic_response.png`` (sweep).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    items = [baseline, *runs]
    styled = _styled(items)
    paths: list[Path] = []
    _plot_error_over_time(plt, styled, out, paths)
    has_ref = all(it.run.reference is not None for it in items)
    if scenario.kind == "periodic" and has_ref:
        _plot_hysteresis_loops(plt, styled, out, paths, options.skip_s)
    elif scenario.kind == "step" and has_ref and baseline.figures.steps:
        _plot_step_responses(plt, styled, items, out, paths, options)
        _plot_creep_curves(plt, styled, items, out, paths, options)
    elif scenario.kind == "hold":
        _plot_creep_curves(plt, styled, items, out, paths, options)
    elif scenario.kind == "sweep":
        _plot_harmonic(plt, styled, out, paths)
    return paths
