"""calibrate's validation, report (DIR/report.md with PNG plots) and the lines that use
the model (no ROS import).

Validation: every planned record with a held-out part (``held_out_from_s`` in the
manifest: the hysteresis record's minor loops, the step train's last steps) is scored
there (:func:`piezo_openloop.identify.validation.score_run`, the model run from the
record's start), beside the linear baseline V = y / k; the records fitted whole are
scored in sample, marked so.  Errors in % of each scored part's stroke, no tare (the
simulator and a zeroed lab sensor start at rest).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.calibrate.session import Recorded
from piezo_openloop.identify.validation import (
    Score,
    baseline_params,
    forward_prediction,
    recorded,
    score_run,
    score_table,
)
from piezo_openloop.registry import STAGES


def validate_records(params: dict[str, Any], rec: Recorded) -> tuple[list[Score], list[Score]]:
    """(model scores, baseline scores): held-out parts first, then in-sample records."""
    base = baseline_params(params)
    rows: list[tuple[str, Any, float]] = []
    for name, (_part, run, cut) in rec.runs.items():
        if cut is not None:
            rows.append((f"{name} from {cut:.3g} s (held out)", run, cut))
    for name, (_part, run, cut) in rec.runs.items():
        rows.append((f"{name} (fitted{' in part' if cut is not None else ''})", run, 0.0))
    model = [score_run(params, run, False, t, name=label) for label, run, t in rows]
    linear = [score_run(base, run, False, t, name=label) for label, run, t in rows]
    return model, linear


def _plots(params: dict[str, Any], rec: Recorded, out: Path) -> list[tuple[str, str]]:
    """The PNGs (file, caption) of the report."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made: list[tuple[str, str]] = []
    pred = {}
    for name, (_p, run, _c) in rec.runs.items():
        v, y, fs = recorded(run)
        pred[name] = (v, y, fs, forward_prediction(params, v, 1.0 / fs))

    def save(fig, file: str, caption: str) -> None:
        fig.tight_layout()
        fig.savefig(out / file, dpi=90)
        plt.close(fig)
        made.append((file, caption))

    for name in ("hysteresis", "rates"):
        if name in pred:
            v, y, fs, m = pred[name]
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.plot(v, y * 1e6, lw=0.8, label="measured")
            ax.plot(v, m * 1e6, lw=0.8, ls="--", label="model")
            ax.set(xlabel="drive (V)", ylabel="displacement (um)", title=f"loops: {name}")
            ax.legend()
            save(fig, f"loops_{name}.png", f"Loops of the {name} record, measured and model")
    if "creep" in pred:
        v, y, fs, m = pred["creep"]
        t = np.arange(v.size) / fs
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(t, y * 1e6, lw=0.8, label="measured")
        ax.plot(t, m * 1e6, lw=0.8, ls="--", label="model")
        ax.set(xlabel="time (s)", ylabel="displacement (um)", title="creep: the hold")
        ax.legend()
        save(fig, "creep.png", "The creep hold, measured and model")
    if "step_train" in pred:
        v, y, fs, m = pred["step_train"]
        jumps = np.flatnonzero(np.abs(np.diff(v)) > 0) + 1
        k0 = int(jumps[0]) if jumps.size else 0
        k1 = min(v.size, k0 + max(20, round(0.05 * fs)))
        t = (np.arange(k0 - 5, k1) - k0) / fs * 1e3
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(t, y[k0 - 5 : k1] * 1e6, lw=0.8, label="measured")
        ax.plot(t, m[k0 - 5 : k1] * 1e6, lw=0.8, ls="--", label="model")
        ax.set(xlabel="time after the first step (ms)", ylabel="displacement (um)",
               title="the step and its ringing")  # fmt: skip
        ax.legend()
        save(fig, "step.png", "The first step of the step train and its ringing")
    if "small_signal" in pred:
        from scipy.signal import csd, welch

        v, y, fs, m = pred["small_signal"]
        nper = min(1024, v.size // 4)
        f, pvv = welch(v - v.mean(), fs, nperseg=nper)
        _, pvy = csd(v - v.mean(), y - y.mean(), fs, nperseg=nper)
        _, pvm = csd(v - v.mean(), m - m.mean(), fs, nperseg=nper)
        keep = (f > 0) & (pvv > 1e-6 * pvv.max())
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.loglog(f[keep], np.abs(pvy[keep] / pvv[keep]) * 1e6, lw=0.8, label="measured")
        ax.loglog(f[keep], np.abs(pvm[keep] / pvv[keep]) * 1e6, lw=0.8, ls="--", label="model")
        shaper = params.get("shaper") or {}
        if "wn" in shaper:
            ax.axvline(shaper["wn"] / (2 * np.pi), color="k", lw=0.6, ls=":",
                       label=f"fitted mode {shaper['wn'] / (2 * np.pi):.4g} Hz")  # fmt: skip
        ax.set(xlabel="frequency (Hz)", ylabel="|Y/V| (um/V)", title="frequency response (PRBS)")
        ax.legend()
        save(fig, "frequency_response.png", "Frequency response from the PRBS, fitted mode")
    fig, axes = plt.subplots(len(pred), 1, figsize=(6, 1.6 * len(pred) + 0.6), squeeze=False)
    for ax, (name, (v, y, fs, m)) in zip(axes[:, 0], pred.items(), strict=True):
        ax.plot(np.arange(v.size) / fs, (y - m) * 1e6, lw=0.6)
        cut = rec.runs[name][2]
        if cut is not None:
            ax.axvline(cut, color="r", lw=0.8, ls="--")
        ax.set_ylabel(f"{name}\n(um)", fontsize=8)
    axes[-1, 0].set_xlabel("time (s); red: held out from here")
    save(fig, "residuals.png", "Residual y - model per record (held-out part right of red)")
    return made


def usage_lines(out: Path, lab_path: Path, simulated: bool = True) -> tuple[str, str]:
    """(the ros2 run / ros2 launch lines, the params snippet) that use DIR/model.yaml.
    On hardware (``simulated`` false) every node of the graph but the simulator, each
    with ``ros2 run`` (the launch file starts ``plant_simulator``)."""
    from piezo_openloop.registry import OPEN_LOOP, start_order

    model = (out / "model.yaml").resolve()
    calibrated = (out / "calibrated.yaml").resolve()
    snippet = "\n".join(
        f"/**/{stage}:\n  ros__parameters:\n    enabled: true\n    model_file: {model}"
        for stage in STAGES
    )
    nodes = STAGES if simulated else [n for n in start_order(OPEN_LOOP) if n != "plant_simulator"]
    lines = [f"ros2 run piezo_openloop {node} --ros-args --params-file {calibrated}"
             for node in nodes]  # fmt: skip
    if simulated:
        lines.append(f"ros2 launch piezo_openloop openloop.launch.py config:={calibrated}")
        lines.append(f"piezo-openloop run --config {calibrated} --scenario SCENARIO")
    return "\n".join(lines), snippet


def write_calibrated(out: Path, lab_path: Path) -> Path:
    """LAB.yaml with the three stages on DIR/model.yaml: DIR/calibrated.yaml."""
    from piezo_openloop.params import rcl_yaml
    from piezo_openloop.params.files import parse_sections

    sections = parse_sections(lab_path.read_text(encoding="utf-8"), str(lab_path))
    model = str((out / "model.yaml").resolve())
    for key in list(sections):  # a stage section of the lab's gives way to the model's
        if key.rstrip("/").rpartition("/")[2] in STAGES:
            del sections[key]
    doc = {}
    for stage in STAGES:
        doc[f"/**/{stage}"] = {"ros__parameters": {"enabled": True, "model_file": model}}
    for key, params in sections.items():
        doc[key] = {"ros__parameters": params}
    if "/**" in doc:  # the /** section last, as rcl wants it (config/default.yaml)
        doc["/**"] = doc.pop("/**")
    path = out / "calibrated.yaml"
    path.write_text(
        f"# written by piezo-openloop calibrate from {lab_path}\n" + rcl_yaml.dump(doc),
        encoding="utf-8",
    )
    return path


def write_report(
    out: Path,
    lab_path: Path,
    model: Any,
    rec: Recorded,
    scores: tuple[list[Score], list[Score]],
    wall_s: float,
    simulated: bool = True,
) -> Path:
    """DIR/report.md with its plots."""
    plots = _plots(model.params, rec, out)
    run_lines, snippet = usage_lines(out, lab_path, simulated)
    text = [
        "# Calibration report",
        "",
        f"LAB.yaml: `{lab_path}`; model: `{out / 'model.yaml'}`; planned actuator time "
        f"{rec.planned_s:.1f} s (played this time {rec.played_s:.1f} s); calibrate wall "
        f"time {wall_s:.1f} s.",
        "",
        "## Validation (model beside the linear baseline V = y / k)",
        "",
        score_table(*scores),
        "",
        "Errors in % of the scored part's stroke; hysteresis / creep / dynamics: the largest "
        "residual in the drive's moving, holding and just-jumped windows "
        "(identify/validation.py).",
        "",
        "## Identified model",
        "",
        "```",
        model.report(),
        "```",
        "",
        "## Plots",
        "",
    ]
    for file, caption in plots:
        text += [f"![{caption}]({file})", "", caption, ""]
    text += ["## Using the model", "", "```", run_lines, "```", "", "Params snippet:", "",
             "```yaml", snippet, "```", ""]  # fmt: skip
    path = out / "report.md"
    path.write_text("\n".join(text), encoding="utf-8")
    return path


__all__ = ["usage_lines", "validate_records", "write_calibrated", "write_report"]
