"""Out-of-sample section of the report: compensation scored on trajectories the models
were not identified on, beside the in-sample figures (issue 14; no ROS import).

The default configuration (the shipped ``config/models/bimorph.yaml``, driver at the
preset amplifier's -30..150 V) runs offline (:func:`piezo_openloop.graph.simulate.
simulate_run`) on:

- in sample: the 0.1 Hz triangle of 80 um (``triangle_60v``: the shape, rate and range
  of the identification triangles, two periods);
- out of sample (none of these is an identification record; the identification runs are
  :func:`piezo_openloop.workflows.experiments.identification_runs`: one period of
  0 -> 30/60/90 V -> 0 and of 0 -> 30/60/90 V -> -15 V -> 0 at 0.1 Hz, a 30 V step held
  300 s, a 30 V step at 10 kHz): a 100 um triangle, three periods of a 60 um triangle,
  a 1 Hz triangle, minor loops (a piecewise-linear 20 -> 80 -> 40 -> 70 -> 30 um) and
  a 0.05 Hz triangle of 40 um (the same rows with ``quick`` or not: the tests score every
  row the report has); creep on holds of 60 s after a 45
  um step from rest and after a 20 -> 70 um step; step overshoot on a step train of 10,
  40, 25, 60 um (0.3 s per level) at 10 kHz, the rate that resolves the 500 Hz mode,
  with the driver slew limit at 1e6 V/s (as the vibration rows of the report: a shaped
  chain needs a slew limit of at least its largest impulse step times the sample rate),
  and beside it with the default 1e5 V/s (binding at 10 kHz, not at the default 1 kHz).

Scoring convention (the same for every row, in and out of sample): the tracking error
e = y - y_r per branch of the reference (rising: y_r increased into the sample), in %
of the reference stroke ptp(y_r), over the whole run from rest (t = 0: the first rise
included, every period), the shaped chain scored against the unshaped reference.  The
papers score a periodic triangle per branch the same way; scoring from rest is the
stricter of the two (on this plant the first cycle from rest differs from the periodic
loop, :mod:`piezo_openloop.core.hysteresis.bouc_wen`).  Creep: y(end) - y(t_step +
0.05 s) (um, docs/models.md s.6, 20 ms means); overshoot: per step of the train, 100
(peak - final) / (final - initial) with initial and final the means over the last 20 %
of the levels before and after.  Also the share of drive samples at a driver limit.
With the measured records of ``../shared/data/yan9a`` present beside the repository,
the real-data fit in sample (``model.csv``) and out of sample (``test.csv``) too.

``results`` (``make results``) appends ``render(compute(quick=False))`` to docs/results.md;
``python -m piezo_openloop.workflows.studies.out_of_sample``
prints it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.errors import ParamsError
from piezo_openloop.graph.runconfig import resolve_run
from piezo_openloop.graph.simulate import simulate_run
from piezo_openloop.params.resources import resolve_file
from piezo_openloop.registry import STAGES
from piezo_openloop.workflows.studies.step_train import (
    STEP_DWELL_S,
    STEP_RATE_HZ,
    STEP_TRAIN_UM,
    step_overshoots,
    step_residual_vibration,
    step_train,
)

OFF = {s: {"enabled": False} for s in STAGES}
#: targets out of sample (issue 14)
TRIANGLE_TARGET_PCT = 1.0
CREEP_TARGET_UM = 0.1
OVERSHOOT_TARGET_PCT = 2.0
STEP_SLEW_V_PER_S = 1.0e6  # >= the largest shaper impulse step (about 30 V) x 10 kHz
CREEP_HOLD_S = 60.0


def _triangle(amp_um: float, f_hz: float, periods: float, offset_um: float = 0.0) -> dict:
    return {
        "type": "triangle",
        "amplitude_m": amp_um * 1e-6,
        "offset_m": offset_um * 1e-6,
        "frequency_hz": f_hz,
        "start_time_s": 0.0,
        "duration_s": periods / f_hz,
    }


def trajectories(quick: bool = True) -> list[tuple[str, str, Any]]:
    """(name, "in sample" | "out of sample", scenario name or mapping); the same rows
    whatever ``quick`` (kept for the callers)."""
    out: list[tuple[str, str, Any]] = [
        ("triangle 80 um 0.1 Hz, 2 periods", "in sample", "triangle_60v"),
        ("triangle 100 um 0.1 Hz", "out of sample", _triangle(100.0, 0.1, 1.0)),
        ("triangle 60 um, 3 periods", "out of sample", _triangle(60.0, 0.1, 3.0)),
        ("triangle 60 um 1 Hz, 3 periods", "out of sample", _triangle(60.0, 1.0, 3.0)),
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
        ("triangle 40 um 0.05 Hz", "out of sample", _triangle(40.0, 0.05, 1.0)),
    ]
    return out


def creep_holds() -> list[tuple[str, dict[str, Any], float]]:
    """(name, scenario, step time s): holds of a size / from a level not identified on."""
    hold = CREEP_HOLD_S
    return [
        (
            "45 um step from rest",
            {
                "type": "piecewise_linear",
                "levels_m": [0.0, 0.0, 45e-6, 45e-6],
                "times_s": [0.0, 1.0, 1.001, 1.0 + hold],
                "start_time_s": 0.0,
                "duration_s": 1.0 + hold,
            },
            1.0,
        ),
        (
            "20 -> 70 um step (20 um held 10 s)",
            {
                "type": "piecewise_linear",
                "levels_m": [0.0, 20e-6, 20e-6, 70e-6, 70e-6],
                "times_s": [0.0, 0.001, 10.0, 10.001, 10.0 + hold],
                "start_time_s": 0.0,
                "duration_s": 10.0 + hold,
            },
            10.0,
        ),
    ]


def _worst(ref: np.ndarray, err: np.ndarray, stroke: float) -> float:
    br = metrics.branch_error_ranges(ref, err)
    return max(abs(100.0 * v / stroke) for lo_hi in br.values() for v in lo_hi if np.isfinite(v))


def _score(data, period_s: float | None = None) -> dict[str, float]:
    """Branch error ranges (% of stroke) over the whole run; with ``period_s`` (s) also
    the worst in the first period and in the later ones (the periodic loop)."""
    ref, y = data.reference, data.displacement
    stroke = float(np.ptp(ref))
    br = metrics.branch_error_ranges(ref, y - ref)
    out = {f"{k}_{i}": 100.0 * v[j] / stroke for k, v in br.items() for j, i in enumerate("lh")}
    out["worst_pct"] = max(abs(v) for v in out.values() if np.isfinite(v))
    if period_s is not None and data.time[-1] > 1.5 * period_s:
        first = data.time < period_s
        out["first_period_pct"] = _worst(ref[first], (y - ref)[first], stroke)
        out["later_periods_pct"] = _worst(ref[~first], (y - ref)[~first], stroke)
    return out


def _period(run) -> float | None:
    ref = run["reference_generator"]
    if ref["scenario.type"] != "triangle":
        return None
    return 1.0 / float(ref["scenario.frequency_hz"])


#: the same identification records with the hysteresis class forced to shaped_pi
#: (``make models``): a structure the Bouc-Wen plant does not have, scored beside the
#: shipped model, whose class (chosen on held-out data) is the plant's own
OTHER_CLASS_MODEL = "package://piezo_openloop/config/models/bimorph_shaped_pi.yaml"
OTHER_CLASS = {
    s: {"model_file": OTHER_CLASS_MODEL}
    for s in ("input_shaper", "creep_compensator", "hysteresis_inverse")
}


def _other_class_worst(named, over, period) -> float | None:
    """Worst per-branch error (%) with the shaped_pi model file, or None without it."""
    try:
        resolve_file(OTHER_CLASS_MODEL)
    except ParamsError:  # the file is optional (make models writes it)
        return None
    data = simulate_run(resolve_run("default", named, {**over, **OTHER_CLASS}))
    return _score(data, period)["worst_pct"]


def _runs(named, over):
    run = resolve_run("default", named, over)
    base = resolve_run("default", named, {**over, **OFF})
    return run, simulate_run(run), simulate_run(base)


def _at_limits(run, data) -> float:
    lim = run["actuator_driver"]
    sat = metrics.saturation_shares(data.voltage, lim["limits.v_min"], lim["limits.v_max"])
    return 100.0 * (sat["v_min"] + sat["v_max"])


def compute(quick: bool = True) -> dict[str, Any]:
    """Figures of every trajectory, compensated and baseline, and the real-data fits."""
    rows = []
    for name, kind, scenario in trajectories(quick):
        named = scenario if isinstance(scenario, str) else None
        over = {} if named else {"reference_generator": {"scenario": scenario}}
        run, comp, bl = _runs(named, over)
        rows.append(
            {
                "name": name,
                "kind": kind,
                "compensated": _score(comp, _period(run)),
                "other_class_worst_pct": _other_class_worst(named, over, _period(run)),
                "baseline": _score(bl),
                "at_limits_pct": _at_limits(run, comp),
            }
        )
    creep = []
    for name, scenario, t_step in creep_holds():
        run, comp, bl = _runs(None, {"reference_generator": {"scenario": scenario}})
        drift = [
            1e6 * metrics.creep_drift(d.time, d.displacement, t_step, 0.05, window=0.02)
            for d in (comp, bl)
        ]
        creep.append(
            {
                "name": name,
                "compensated_um": drift[0],
                "baseline_um": drift[1],
                "at_limits_pct": _at_limits(run, comp),
            }
        )
    scen = step_train()
    over = {"reference_generator": {"scenario": scen}, "*": {"sample_rate_hz": STEP_RATE_HZ}}
    run, comp, bl = _runs(None, over)
    fast = {**over, "actuator_driver": {"limits": {"slew_rate_v_per_s": STEP_SLEW_V_PER_S}}}
    run_f, comp_f, bl_f = _runs(None, fast)
    steps = {
        "levels_um": list(STEP_TRAIN_UM),
        "compensated_pct": step_overshoots(comp_f, scen),
        "baseline_pct": step_overshoots(bl_f, scen),
        "default_slew_pct": step_overshoots(comp, scen),
        "residual_pct": step_residual_vibration(comp_f, bl_f, scen),
        "default_slew_residual_pct": step_residual_vibration(comp, bl, scen),
        "default_slew_v_per_s": float(run["actuator_driver"]["limits.slew_rate_v_per_s"]),
        "at_limits_pct": _at_limits(run_f, comp_f),
    }
    return {"rows": rows, "creep": creep, "steps": steps, "real_data": _real_data()}


#: the measured records (yan9a/DiscreteBacklashOperator, MIT) beside the repository
REAL_DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "yan9a"


def _real_data() -> dict[str, Any]:
    """The real-data fits, or ``{"missing": folder}`` when the records are absent."""
    from piezo_openloop.identify import identify_model
    from piezo_openloop.identify.predict import predict_run
    from piezo_openloop.io import load_run

    root = REAL_DATA
    if not (root / "model.csv").is_file():
        return {"missing": str(root)}
    model_run = load_run(root / "model.csv")
    model = identify_model(
        [("hysteresis", model_run)], ["hysteresis"], {"hysteresis_model": "auto"}
    )
    h = model.params["hysteresis"]
    # the class chosen (e.g. rate_dependent_modified_pi), not the file's type key
    # (rate_dependent_pi, whose static part is then a modified PI)
    chosen = model.details.get("hysteresis", {}).get("candidate", {}).get("model", h["type"])
    return {
        "model": chosen,
        "fit_in_sample_pct": predict_run(h, model_run).fit_pct,
        "fit_out_of_sample_pct": predict_run(h, load_run(root / "test.csv")).fit_pct,
    }


def _met(ok: bool) -> str:
    return "met" if ok else "not met"


def render(figures: dict[str, Any]) -> str:
    """The Markdown section."""
    lines = [
        "## Out of sample",
        "",
        "Default configuration (shipped model, driver -30..150 V), offline.  Error y - y_r "
        "per branch of the reference in % of its stroke (rising low/high, falling "
        "low/high), over the whole run from rest (every period, the first rise included; "
        "the shaped chain against the unshaped reference), compensated beside the baseline "
        "(all stages bypassed); target out of sample: +-1 % per branch.  No scoring "
        "trajectory is an identification record (the study's docstring lists both).",
        "",
        "Two model structures, the same identification records: *shaped_pi* "
        "(`config/models/bimorph_shaped_pi.yaml`, the class forced to `shaped_pi`), a "
        "structure the Bouc-Wen plant does not have: the headline, the figure for an "
        "actuator of unknown structure; and the shipped model (`config/models/bimorph.yaml`), "
        "whose class, chosen on held-out data (`hysteresis_model=auto`), is `bouc_wen`, "
        "the plant's own structure: the best case, labelled *own structure*.  The tests "
        "(test/studies/test_out_of_sample.py) check the +-1 % target on every row for the "
        "own structure, and for *shaped_pi* the lower bar its figures meet: its worst "
        "error below 0.35 x the baseline's.",
        "",
        "| trajectory | sample | shaped_pi worst (%) | shaped_pi target | own structure "
        "(bouc_wen): rising (%) | falling (%) | worst (%) | target | worst period 1 / "
        "later (%) | baseline worst (%) | at driver limits (%) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in figures["rows"]:
        c = r["compensated"]
        ok = c["worst_pct"] <= TRIANGLE_TARGET_PCT
        per = (
            f"{c['first_period_pct']:.2f} / {c['later_periods_pct']:.2f}"
            if "first_period_pct" in c
            else ""
        )
        other = r.get("other_class_worst_pct")
        other_s = "(no model file)" if other is None else f"{other:.2f}"
        other_ok = "" if other is None else _met(other <= TRIANGLE_TARGET_PCT)
        lines.append(
            f"| {r['name']} | {r['kind']} | {other_s} | {other_ok} | "
            f"{c['rising_l']:+.2f} .. {c['rising_h']:+.2f} | "
            f"{c['falling_l']:+.2f} .. {c['falling_h']:+.2f} | {c['worst_pct']:.2f} | "
            f"{_met(ok)} | {per} | {r['baseline']['worst_pct']:.2f} | "
            f"{r['at_limits_pct']:.3g} |"
        )
    if figures.get("creep"):
        lines += [
            "",
            f"Creep out of sample: drift over a {CREEP_HOLD_S:g} s hold, y(end) - "
            f"y(t_step + 0.05 s) (um); target |drift| <= {CREEP_TARGET_UM:g} um.",
            "",
            "| hold | compensated (um) | target | baseline (um) | at driver limits (%) |",
            "|---|---|---|---|---|",
        ]
        for c in figures["creep"]:
            ok = abs(c["compensated_um"]) <= CREEP_TARGET_UM
            lines.append(
                f"| {c['name']} | {c['compensated_um']:+.3f} | {_met(ok)} | "
                f"{c['baseline_um']:+.3f} | {c['at_limits_pct']:.3g} |"
            )
    s = figures.get("steps")
    if s:
        worst = max(s["compensated_pct"])
        lines += [
            "",
            f"Step train out of sample ({', '.join(f'{v:g}' for v in s['levels_um'])} um, "
            f"{STEP_DWELL_S:g} s per level, {STEP_RATE_HZ:g} Hz, driver slew limit "
            f"{STEP_SLEW_V_PER_S:g} V/s): overshoot per step (%); target <= "
            f"{OVERSHOOT_TARGET_PCT:g} %; and the residual vibration per step, target <= "
            f"{OVERSHOOT_TARGET_PCT:g} % (the "
            "amplitude at the plant's mode after the shaper's span + 2 ms, over 3 damped "
            "periods, in % of the baseline's over the same window; as the section "
            '"Shaper robustness").  Own structure (the shipped `bouc_wen` model).  '
            "Rows with the default slew limit "
            f"({s['default_slew_v_per_s']:g} V/s, 10 V per sample at 10 kHz): it spreads the "
            "shaper's impulse steps over samples and the impulses no longer cancel the mode.",
            "",
            "| | "
            + " | ".join(f"step to {v:g} um" for v in s["levels_um"])
            + " | worst | target |",
            "|---|" + "---|" * (len(s["levels_um"]) + 2),
            "| compensated | "
            + " | ".join(f"{v:.2f}" for v in s["compensated_pct"])
            + f" | {worst:.2f} | {_met(worst <= OVERSHOOT_TARGET_PCT)} |",
            "| baseline | "
            + " | ".join(f"{v:.2f}" for v in s["baseline_pct"])
            + f" | {max(s['baseline_pct']):.2f} | |",
            f"| compensated, slew {s['default_slew_v_per_s']:g} V/s | "
            + " | ".join(f"{v:.2f}" for v in s["default_slew_pct"])
            + f" | {max(s['default_slew_pct']):.2f} | |",
        ]
        if "residual_pct" in s:
            lines += [
                "| residual vibration %, compensated | "
                + " | ".join(f"{v:.2f}" for v in s["residual_pct"])
                + f" | {max(s['residual_pct']):.2f} | "
                f"{_met(max(s['residual_pct']) <= OVERSHOOT_TARGET_PCT)} |",
                f"| residual vibration %, slew {s['default_slew_v_per_s']:g} V/s | "
                + " | ".join(f"{v:.2f}" for v in s["default_slew_residual_pct"])
                + f" | {max(s['default_slew_residual_pct']):.2f} | |",
            ]
    real = figures.get("real_data")
    if real and "missing" in real:
        lines += [
            "",
            "Measured data (yan9a/DiscreteBacklashOperator, MIT): **not measured in this "
            f"report**: the data was missing (no model.csv at `{real['missing']}`).",
        ]
    elif real:
        lines += [
            "",
            f"Measured data (yan9a/DiscreteBacklashOperator, MIT): {real['model']} identified "
            f"on model.csv, fit {real['fit_in_sample_pct']:.2f} % in sample, "
            f"{real['fit_out_of_sample_pct']:.2f} % on test.csv (sensor offset estimated).",
        ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(render(compute(quick=True)))
