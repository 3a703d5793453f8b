"""Does identifying over the voltage range the inverse needs fix the bimorph falling branch?

On the bimorph preset the compensated 0.1 Hz triangles miss the +-1 % target at the
bottom of the falling branch, where the inverse asks for negative voltage that the
0..peak identification triangles never applied.  This study separates that effect
from creep (the plant's creep is switched off, no creep compensator): Kuhnen's modified
PI (12 partition thresholds, 3 dead zones per side) is fitted

- ``paper``: to the three 30/60/90 V triangles 0 -> peak -> 0 of the bimorph paper;
- ``extended``: to those and three more, 0 -> peak -> -``negative_v`` -> 0, which cover
  the negative voltages the inverse asks for;

and each model compensates the three triangles (reference 0 -> open-loop peak -> 0,
driver -30..100 V).  Result: per-branch error range (% of stroke).  Plant records are
simulated with sensor noise (seeds 5000+); no ROS import.

Run: ``python -m piezo_openloop.studies.hysteresis_range``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from piezo_openloop.chain import build_plant
from piezo_openloop.core import metrics
from piezo_openloop.core.hysteresis import partition_thresholds
from piezo_openloop.experiments import compensated_run, triangle
from piezo_openloop.identify.hysteresis_fit import fit_modified_pi_records
from piezo_openloop.identify.workflow import _virgin_curve, linear_static_gain
from piezo_openloop.runconfig import resolve_run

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


def _fit(records: Sequence[tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    xv, yv = _virgin_curve(records)
    model, fit = fit_modified_pi_records(records, partition_thresholds(xv, yv, 12), 3)
    x = np.concatenate([a for a, _ in records])
    y = np.concatenate([b for _, b in records])
    return {
        "hysteresis": model.to_params(),
        "static_gain_m_per_v": linear_static_gain(x, y),
        "fit_pct": fit,
    }


def hysteresis_range_study(negative_v: float = 15.0) -> dict[str, Any]:
    """Per-branch compensated error (% of stroke) for the ``paper`` and ``extended`` fits."""
    paper = [_plant_record(voltage_triangle(p), 5000 + i) for i, p in enumerate(PEAKS_V)]
    extra = [
        _plant_record(voltage_triangle(p, negative_v), 5100 + i) for i, p in enumerate(PEAKS_V)
    ]
    out: dict[str, Any] = {"negative_v": float(negative_v)}
    for name, records in (("paper", paper), ("extended", paper + extra)):
        model = _fit(records)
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
        out[name] = {"fit_pct": model["fit_pct"], "branches": rows}
    return out


def render(study: dict[str, Any]) -> list[str]:
    """Markdown table lines of :func:`hysteresis_range_study`."""
    lines = [
        "| identified from | fit % | run | rising % | falling % |",
        "|---|---|---|---|---|",
    ]
    labels = {
        "paper": "0 -> peak -> 0 triangles",
        "extended": f"those + 0 -> peak -> -{study['negative_v']:g} V -> 0",
    }
    for name in ("paper", "extended"):
        part = study[name]
        for run, br in part["branches"].items():
            cells = [f"{a:+.2f} .. {b:+.2f}" for a, b in (br["rising"], br["falling"])]
            lines.append(
                f"| {labels[name]} | {part['fit_pct']:.2f} | {run} | " + " | ".join(cells) + " |"
            )
    return lines


if __name__ == "__main__":  # pragma: no cover - manual run
    print("\n".join(render(hysteresis_range_study())))
