"""The thesis PI study's output (:mod:`.thesis_pi`): the terminal table, the best
system per case, the PNG plots per preset and the docs/results.md section.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.workflows.studies.thesis_pi_study import (
    COLUMNS,
    STEP_START_S,
    SYSTEMS,
    StudyResult,
)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "inf"
        return f"{v:.2f}"
    return str(v)


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Plain-text table of the rows (for the terminal)."""
    head = ("preset", "system", "case", *COLUMNS)
    width = {"preset": 10, "system": 9, "case": 20}
    lines = [" ".join(f"{h:>{width.get(h, 14)}s}" for h in head)]
    for row in rows:
        lines.append(" ".join(f"{_fmt(row[h]):>{width.get(h, 14)}s}" for h in head))
    return "\n".join(lines)


def winners(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Per preset and case, the best system by each criterion, one line each: steps by
    least |overshoot| and by shortest settling, sines by highest fit %."""
    out = []
    keyed: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        keyed.setdefault((row["preset"], row["case"]), []).append(row)
    for (preset, case), group in keyed.items():
        if group[0]["kind"] == "step":
            calm = min(group, key=lambda r: (abs(r["overshoot_pct"]), r["settling_ms"]))
            fast = min(group, key=lambda r: (r["settling_ms"], abs(r["overshoot_pct"])))
            out.append(
                f"{preset}, {case}: least overshoot **{calm['system']}** "
                f"({_fmt(calm['overshoot_pct'])} %, settles in {_fmt(calm['settling_ms'])} ms); "
                f"fastest settling **{fast['system']}** ({_fmt(fast['settling_ms'])} ms, "
                f"overshoot {_fmt(fast['overshoot_pct'])} %)"
            )
        else:
            best = max(group, key=lambda r: r["fit_pct"])
            out.append(
                f"{preset}, {case}: best fit **{best['system']}** ({_fmt(best['fit_pct'])} %, "
                f"max error {_fmt(best['error_max_um'])} um)"
            )
    return out


def write_plots(result: StudyResult, out: str | Path) -> list[Path]:
    """PNG per preset: ``<preset>_steps.png`` (responses) and ``<preset>_sines.png``
    (time traces of the scored window and y against r).  Returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    presets = list(dict.fromkeys(k[0] for k in result.runs))
    systems = list(dict.fromkeys(k[1] for k in result.runs))
    colours = {"open_loop": "C3", "chain": "C2", "pi1": "C1", "pi2": "C0", "pi2_noff": "C4"}
    for preset in presets:
        for kind in ("step", "sine"):
            cases = [c for c in result.cases if c.kind == kind]
            if not cases:
                continue
            rows = 1 if kind == "step" else 2
            fig, axes = plt.subplots(rows, len(cases), figsize=(3.6 * len(cases), 3.3 * rows))
            axes = np.atleast_2d(axes).reshape(rows, len(cases))
            for j, case in enumerate(cases):
                ax = axes[0, j]
                ref = None
                for system in systems:
                    run = result.runs.get((preset, system, case.name))
                    if run is None or (
                        kind == "step" and system == "pi2_noff" and "pi2" in systems
                    ):
                        continue  # on steps pi2 has no feedforward: the same curve
                    sel = run.time >= (0.0 if kind == "step" else case.t_eval)
                    if kind == "step":
                        sel &= run.time <= STEP_START_S + 0.05
                    t_ms = 1e3 * run.time[sel]
                    c = colours.get(system)
                    ax.plot(t_ms, 1e6 * run.displacement[sel], color=c, lw=0.9, label=system)
                    ref = (t_ms, 1e6 * run.reference[sel])
                    if kind == "sine":
                        axes[1, j].plot(
                            1e6 * run.reference[sel], 1e6 * run.displacement[sel], color=c, lw=0.8
                        )
                if ref is not None:
                    ax.plot(*ref, "k:", lw=1.0, label="reference")
                ax.set(title=case.name, xlabel="time (ms)", ylabel="displacement (um)")
                ax.grid(alpha=0.3)
                if kind == "sine":
                    a = 1e6 * case.amplitude_m
                    axes[1, j].plot([0, a], [0, a], "k:", lw=0.8)
                    axes[1, j].set(xlabel="reference (um)", ylabel="displacement (um)")
                    axes[1, j].grid(alpha=0.3)
            axes[0, 0].legend(fontsize=7)
            fig.suptitle(f"{preset}: {'steps' if kind == 'step' else 'sines'}")
            fig.tight_layout()
            path = out / f"{preset}_{kind}s.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            paths.append(path)
    return paths


def markdown_section(
    rows: Sequence[Mapping[str, Any]], plots: Sequence[str | Path] = (), heading: str = "##"
) -> str:
    """A docs/results.md section: set-up, one table per preset, the winners per case,
    and the plots (paths as given, relative to the markdown file)."""
    lines = [
        f"{heading} Closed-loop PI baseline (thesis) vs the open-loop chain",
        "",
        "Offline, `piezo-openloop thesis-pi` (piezo_openloop/studies/thesis_pi.py), 10 kHz, "
        "+-150 V drive, the loop closed sample by sample with a one-sample measurement "
        "delay.  Systems: " + "; ".join(f"`{k}` {v}" for k, v in SYSTEMS.items()) + ".",
        "Steps: overshoot and 2 % settling relative to the reference level (inf: not within "
        "2 % of it by the end of the 0.2 s record), fit % over the record; sines are scored "
        "after the first period.  Errors are y - r in um, `error_pct` is max |y - r| in % "
        "of the peak reference, `drive_max_v` the peak drive.",
        "",
    ]
    head = ("system", "case", *COLUMNS)
    for preset in dict.fromkeys(r["preset"] for r in rows):
        lines += [f"**{preset}**", "", "| " + " | ".join(head) + " |"]
        lines.append("|" + "---|" * len(head))
        for row in rows:
            if row["preset"] == preset:
                lines.append("| " + " | ".join(_fmt(row[h]) for h in head) + " |")
        lines.append("")
    lines += ["Best per case:", ""]
    lines += [f"- {w}" for w in winners(rows)]
    lines.append("")
    for p in plots:
        lines.append(f"![{Path(p).stem}]({p})")
    if plots:
        lines.append("")
    return "\n".join(lines)
