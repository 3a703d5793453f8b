"""Out-of-sample section of the report: compensation scored on trajectories the models
were not identified on, beside the in-sample figures (issue 14; no ROS import).

The default configuration (the shipped ``config/models/bimorph.yaml``, driver at the
preset amplifier's -30..150 V) runs offline (:func:`piezo_openloop.graph.simulate.
simulate_run`) on:

- in sample: the 0.1 Hz triangle of 80 um (``triangle_60v``, the shape and range of
  the identification triangles);
- out of sample: a 100 um triangle, two periods of a 60 um triangle, a 1 Hz triangle,
  minor loops (a piecewise-linear 20 -> 80 -> 40 -> 70 -> 30 um) and, with
  ``quick=False``, a 0.05 Hz triangle of 40 um.

Figures per run: error range per branch (% of stroke, whole trajectory) and the
share of drive samples at a driver limit.  With the measured records of
``../shared/data/yan9a`` present beside the repository, the real-data fit in sample
(``model.csv``) and out of sample (``test.csv``) too.

``results`` (``make results``) appends ``render(compute(quick=False))`` to docs/results.md;
``python -m piezo_openloop.workflows.studies.out_of_sample``
prints it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.registry import STAGES

OFF = {s: {"enabled": False} for s in STAGES}


def _triangle(amp_um: float, f_hz: float, periods: float, offset_um: float = 0.0) -> dict:
    return {
        "type": "triangle",
        "amplitude_m": amp_um * 1e-6,
        "offset_m": offset_um * 1e-6,
        "frequency_hz": f_hz,
        "start_time_s": 0.0,
        "duration_s": periods / f_hz,
    }


def trajectories(quick: bool) -> list[tuple[str, str, Any]]:
    """(name, "in sample" | "out of sample", scenario name or mapping)."""
    out: list[tuple[str, str, Any]] = [
        ("triangle 80 um 0.1 Hz", "in sample", "triangle_60v"),
        ("triangle 100 um 0.1 Hz", "out of sample", _triangle(100.0, 0.1, 1.0)),
        ("triangle 60 um, 2 periods", "out of sample", _triangle(60.0, 0.1, 2.0)),
        ("triangle 60 um 1 Hz", "out of sample", _triangle(60.0, 1.0, 3.0)),
        (
            "minor loops 20-80-40-70-30 um",
            "out of sample",
            {
                "type": "piecewise_linear",
                "levels_m": [0.0, 20e-6, 80e-6, 40e-6, 70e-6, 30e-6],
                "times_s": [0.0, 2.0, 8.0, 12.0, 15.0, 19.0],
                "start_time_s": 0.0,
                "duration_s": 20.0,
            },
        ),
    ]
    if not quick:
        out.append(("triangle 40 um 0.05 Hz", "out of sample", _triangle(40.0, 0.05, 1.0)))
    return out


def _score(data, skip_s: float) -> dict[str, float]:
    keep = data.time >= skip_s
    ref, y = data.reference[keep], data.displacement[keep]
    stroke = float(np.ptp(data.reference))
    br = metrics.branch_error_ranges(ref, y - ref)
    out = {f"{k}_{i}": 100.0 * v[j] / stroke for k, v in br.items() for j, i in enumerate("lh")}
    out["worst_pct"] = max(abs(v) for v in out.values() if np.isfinite(v))
    return out


def compute(quick: bool = True) -> dict[str, Any]:
    """Figures of every trajectory, compensated and baseline, and the real-data fits."""
    rows = []
    for name, kind, scenario in trajectories(quick):
        named = scenario if isinstance(scenario, str) else None
        over = {} if named else {"reference_generator": {"scenario": scenario}}
        run = resolve_run("default", named, over)
        base = resolve_run("default", named, {**over, **OFF})
        comp, bl = simulate_run(run), simulate_run(base)
        skip = 0.0  # the whole trajectory, the first rise from rest included
        lim = run["actuator_driver"]
        sat = metrics.saturation_shares(comp.voltage, lim["limits.v_min"], lim["limits.v_max"])
        rows.append(
            {
                "name": name,
                "kind": kind,
                "compensated": _score(comp, skip),
                "baseline": _score(bl, skip),
                "at_limits_pct": 100.0 * (sat["v_min"] + sat["v_max"]),
            }
        )
    return {"rows": rows, "real_data": _real_data()}


def _real_data() -> dict[str, float] | None:
    from piezo_openloop.identify import identify_model
    from piezo_openloop.identify.predict import predict_run
    from piezo_openloop.io import load_run

    root = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "yan9a"
    if not (root / "model.csv").is_file():
        return None
    model_run = load_run(root / "model.csv")
    model = identify_model(
        [("hysteresis", model_run)], ["hysteresis"], {"hysteresis_model": "auto"}
    )
    h = model.params["hysteresis"]
    return {
        "model": h["type"],
        "fit_in_sample_pct": predict_run(h, model_run).fit_pct,
        "fit_out_of_sample_pct": predict_run(h, load_run(root / "test.csv")).fit_pct,
    }


def render(figures: dict[str, Any]) -> str:
    """The Markdown section."""
    lines = [
        "## Out of sample",
        "",
        "Default configuration (shipped model, driver -30..150 V), offline. Error range per "
        "branch in % of stroke (rising low/high, falling low/high), compensated beside the "
        "baseline (all stages bypassed); target out of sample: +-1 % per branch.",
        "",
        "| trajectory | sample | rising (%) | falling (%) | worst (%) | baseline worst (%) "
        "| at driver limits (%) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in figures["rows"]:
        c = r["compensated"]
        lines.append(
            f"| {r['name']} | {r['kind']} | {c['rising_l']:+.2f} .. {c['rising_h']:+.2f} | "
            f"{c['falling_l']:+.2f} .. {c['falling_h']:+.2f} | {c['worst_pct']:.2f} | "
            f"{r['baseline']['worst_pct']:.2f} | {r['at_limits_pct']:.3g} |"
        )
    real = figures.get("real_data")
    if real:
        lines += [
            "",
            f"Measured data (yan9a/DiscreteBacklashOperator, MIT): {real['model']} identified "
            f"on model.csv, fit {real['fit_in_sample_pct']:.2f} % in sample, "
            f"{real['fit_out_of_sample_pct']:.2f} % on test.csv (sensor offset estimated).",
        ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(render(compute(quick=True)))
