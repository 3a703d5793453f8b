"""The diagnose report (docs/interfaces.md "Diagnose report"), the augmented model file, plots.

JSON: ``effects`` (most important first, [] when nothing is missing: name, score =
fraction of the held-out residual power the effect explains, where, parameters,
written_to), residual and held-out RMS before/after (m), per-window RMS, the
disagreement maps, the candidates tried per iteration, ``model_out``, the flagged
windows (``disagreement_windows``, ``unexplained``) and the ``rerun`` with the model as
written (:mod:`.disagreement`).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.diagnose.residual import window_edges
from piezo_openloop.diagnose.workflow import Diagnosis
from piezo_openloop.io.json_out import dumps_finite, finite_json
from piezo_openloop.params.files import dump_params, plain_values


def _windows(d: Diagnosis) -> list[dict[str, float]]:
    e = window_edges(d.time.size, d.n_windows)
    valid = d.train | d.holdout
    out = []
    for a, b in itertools.pairwise(e):
        sel = np.zeros_like(valid)
        sel[a:b] = True
        sel &= valid
        if not sel.any():
            continue
        rb = d.measured[sel] - d.predicted_before[sel]
        ra = d.measured[sel] - d.predicted_after[sel]
        out.append(
            {
                "t_start": float(d.time[a]),
                "t_end": float(d.time[b - 1]),
                "rms_before": float(np.sqrt(np.mean(rb**2))),
                "rms_after": float(np.sqrt(np.mean(ra**2))),
                "holdout": bool(d.holdout[a:b].any()),
            }
        )
    return out


def report_dict(d: Diagnosis, model_out: str | None = None) -> dict[str, Any]:
    """The JSON report of a diagnosis (plain Python values)."""
    its = [
        [
            {
                "name": c.name,
                "score": float(c.score),
                "criterion_holdout": float(c.criterion_holdout),
                "criterion_train": float(c.criterion_train),
                "holdout_rms": float(c.holdout_rms),
                "earns_place": bool(c.earns_place),
                "note": c.note,
                "evidence": plain_values(c.evidence),
            }
            for c in it
        ]
        for it in d.iterations
    ]
    out = {
        "effects": plain_values(d.effects),
        "residual_rms_before": d.residual_rms_before,
        "residual_rms_after": d.residual_rms_after,
        "holdout_rms_before": d.holdout_rms_before,
        "holdout_rms_after": d.holdout_rms_after,
        "model_out": str(model_out) if model_out else "",
        "noise_floor_m": float(d.noise_floor_m),
        "sensor_offset_m": float(d.sensor_offset_m),
        "validation": d.validation,
        "model_error": plain_values(d.model_error),
        "nuisance": plain_values(d.nuisance),
        "windows": _windows(d),
        "disagreement_before": plain_values(d.disagreement_before),
        "disagreement_after": plain_values(d.disagreement_after),
        "iterations": its,
        "disagreement_windows": plain_values(d.disagreement),
        "unexplained": list(d.unexplained),
        "rerun": plain_values(d.rerun),
    }
    return finite_json(out)  # numpy scalars -> float; NaN/inf -> null (valid JSON)


def write_json(d: Diagnosis, path: str | Path, model_out: str | None = None) -> Path:
    path = Path(path)
    path.write_text(dumps_finite(report_dict(d, model_out)) + "\n", encoding="utf-8")
    return path


def write_model_out(d: Diagnosis, path: str | Path) -> Path:
    """The augmented model as a ROS 2 params file (``/**``), readable as a model_file."""
    path = Path(path)
    dump_params(plain_values(d.model_out), path)
    names = ", ".join(d.names) or "none"
    head = f"# piezo_openloop model augmented by `piezo-openloop diagnose` (effects: {names})\n"
    path.write_text(head + path.read_text(encoding="utf-8"), encoding="utf-8")
    return path


def write_plots(d: Diagnosis, folder: str | Path) -> list[Path]:
    """residual.png (before/after over time), spectrum.png, loop.png, disagreement.png
    (the flagged windows, :mod:`.disagreement`); returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rb = (d.measured - d.predicted_before) * 1e6
    ra = (d.measured - d.predicted_after) * 1e6
    paths = []
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(d.time, rb, lw=0.8, label="nominal model")
    ax.plot(d.time, ra, lw=0.8, label="with " + (", ".join(d.names) or "no effect"))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("residual (um)")
    ax.legend()
    fig.tight_layout()
    paths.append(folder / "residual.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    nper = int(min(rb.size, 1024))
    for r, lab in ((rb, "nominal"), (ra, "augmented")):
        f, p = welch(r - r.mean(), fs=d.sample_rate_hz, nperseg=nper)
        ax.loglog(f[1:], p[1:], label=lab)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("residual PSD (um^2/Hz)")
    ax.legend()
    fig.tight_layout()
    paths.append(folder / "spectrum.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(d.voltage, d.measured * 1e6, lw=0.8, label="measured")
    ax.plot(d.voltage, d.predicted_before * 1e6, lw=0.8, label="nominal model")
    ax.plot(d.voltage, d.predicted_after * 1e6, lw=0.8, ls="--", label="augmented model")
    ax.set_xlabel("drive voltage (V)")
    ax.set_ylabel("displacement (um)")
    ax.legend()
    fig.tight_layout()
    paths.append(folder / "loop.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    paths.append(_disagreement_plot(d, folder / "disagreement.png", plt))
    return paths


def _disagreement_plot(d: Diagnosis, path: Path, plt) -> Path:
    """disagreement.png: the residual after the named effects over time, every flagged
    window shaded (red: unexplained, green: explained by a named effect) and labelled."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(d.time, (d.measured - d.predicted_after) * 1e6, lw=0.8, color="0.3")
    for w in d.disagreement:
        bad = w["explained_by"] is None
        ax.axvspan(w["t_start"], w["t_end"], color="tab:red" if bad else "tab:green", alpha=0.2)
        label = f"{w['times_the_rest']:.1f}x" if bad else str(w["explained_by"])
        ax.text(w["t_start"], ax.get_ylim()[1], label, va="top", fontsize=8)
    title = "; ".join(d.unexplained) or "no unexplained disagreement"
    ax.set_title(title if len(title) < 90 else title[:87] + "...", fontsize=9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("residual after the effects (um)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
