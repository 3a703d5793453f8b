"""What the bimorph's compensated triangles need: the model type and the voltage range.

After a unipolar cycle the bimorph preset stays above 0 um at 0 V, so the inverse has to
drive below 0 V at the bottom of the falling branch, where the bimorph paper's 0..peak
identification triangles never went.  This study separates the two ingredients of the
+-1 % target from creep (the plant's creep is switched off, no creep compensator).  Two
model types, 12 partition thresholds each:

- ``modified_pi``: Kuhnen's modified PI (3 dead zones per side), bound to Masing's rule;
- ``shaped_pi``: the shaped PI (10 knots per operator shape), whose rising and falling
  branches are shaped independently;

each fitted to two record sets:

- ``paper``: the three 30/60/90 V triangles 0 -> peak -> 0 of the bimorph paper;
- ``extended``: those and three more, 0 -> peak -> -``negative_v`` -> 0, which cover
  the negative voltages the inverse asks for;

and each model compensates the three triangles (reference 0 -> open-loop peak -> 0,
driver -30..100 V).  Result: per-branch error range (% of stroke).  Plant records are
simulated with sensor noise (seeds 5000+); no ROS import.

Run: ``python -m piezo_openloop.workflows.studies.hysteresis_range``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.core.hysteresis import partition_thresholds
from piezo_openloop.graph.chain import build_plant
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.identify.hysteresis_fit import fit_modified_pi_records, fit_shaped_pi_records
from piezo_openloop.identify.workflow import _virgin_curve, linear_static_gain
from piezo_openloop.workflows.experiments import compensated_run, triangle

NO_CREEP = {"creep": {"enabled": False}}
PEAKS_V = (30.0, 60.0, 90.0)
DRIVE = {"v_min": -30.0, "v_max": 100.0}


def voltage_triangle(peak_v: float, negative_v: float = 0.0, fs: float = 1000.0) -> np.ndarray:
    """0 -> ``peak_v`` (5 s) -> -``negative_v`` -> 0 at the rising slope (V per sample)."""
    slope = peak_v / 5.0  # V/s
    up = np.arange(0.0, 5.0, 1.0 / fs) * slope
    down = peak_v - np.arange(0.0, 5.0, 1.0 / fs) * (peak_v + negative_v) / 5.0
    back = -negative_v + np.arange(0.0, negative_v / slope, 1.0 / fs) * slope
    return np.concatenate([up, down, back])


def _plant_record(v: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    overrides = {"plant_simulator": {"preset": "bimorph", "seed": seed, "plant": NO_CREEP}}
    plant = build_plant(resolve_run("default", None, overrides)["plant_simulator"])
    return v, plant.process(v)


MODELS = ("modified_pi", "shaped_pi")


def _fit(records: Sequence[tuple[np.ndarray, np.ndarray]], kind: str) -> dict[str, Any]:
    xv, yv = _virgin_curve(records)
    r = partition_thresholds(xv, yv, 12)
    if kind == "modified_pi":
        model, fit = fit_modified_pi_records(records, r, 3)
    else:
        model, fit = fit_shaped_pi_records(records, r, 10)
    x = np.concatenate([a for a, _ in records])
    y = np.concatenate([b for _, b in records])
    return {
        "hysteresis": model.to_params(),
        "static_gain_m_per_v": linear_static_gain(x, y),
        "fit_pct": fit,
    }


def hysteresis_range_study(negative_v: float = 15.0) -> dict[str, Any]:
    """Per-branch compensated error (% of stroke) for each model type and record set:
    ``out[kind][records]`` = {"fit_pct", "branches": {run: {branch: (lo, hi)}}}."""
    paper = [_plant_record(voltage_triangle(p), 5000 + i) for i, p in enumerate(PEAKS_V)]
    extra = [
        _plant_record(voltage_triangle(p, negative_v), 5100 + i) for i, p in enumerate(PEAKS_V)
    ]
    out: dict[str, Any] = {"negative_v": float(negative_v)}
    for kind in MODELS:
        out[kind] = {}
        for name, records in (("paper", paper), ("extended", paper + extra)):
            model = _fit(records, kind)
            rows = {}
            for i, (_, y) in enumerate(paper):
                peak = float(np.max(y))
                run = compensated_run(
                    model, triangle(peak), seed=5200 + i, stages=("hysteresis",),
                    driver_limits=DRIVE, plant=NO_CREEP,
                )  # fmt: skip
                err = metrics.branch_error_ranges(run.reference, run.displacement - run.reference)
                rows[f"{PEAKS_V[i]:g} V"] = {
                    k: (100 * a / peak, 100 * b / peak) for k, (a, b) in err.items()
                }
            out[kind][name] = {"fit_pct": model["fit_pct"], "branches": rows}
    return out


def render(study: dict[str, Any]) -> list[str]:
    """Markdown table lines of :func:`hysteresis_range_study`."""
    lines = [
        "| model | identified from | fit % | run | rising % | falling % |",
        "|---|---|---|---|---|---|",
    ]
    labels = {
        "paper": "0 -> peak -> 0 triangles",
        "extended": f"those + 0 -> peak -> -{study['negative_v']:g} V -> 0",
    }
    for kind in MODELS:
        for name in ("paper", "extended"):
            part = study[kind][name]
            for run, br in part["branches"].items():
                cells = " | ".join(
                    f"{a:+.2f} .. {b:+.2f}" for a, b in (br["rising"], br["falling"])
                )
                lines.append(
                    f"| {kind} | {labels[name]} | {part['fit_pct']:.2f} | {run} | {cells} |"
                )
    return lines


if __name__ == "__main__":  # pragma: no cover - manual run
    print("\n".join(render(hysteresis_range_study())))
