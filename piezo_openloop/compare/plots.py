"""The comparison's PNG plots (matplotlib, Agg): error over time for every run, and per
scenario kind the hysteresis loops (periodic), the step responses and creep curves
(step), the creep curves (hold) or the harmonic response (sweep).  Displacements in um,
times in s or ms as the axes say.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .compared import ComparedRun
from .figures import FigureOptions
from .scenario import Scenario

BASELINE_COLOR = "C3"
RUN_COLORS = ("C0", "C2", "C1", "C4", "C5", "C6")
MAX_PANELS = 6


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
