"""The reproduction report ``docs/results.md`` (``make results``; no ROS import).

Identify-then-compensate on the simulated presets, on the papers' own scenarios:
the identification experiments of :mod:`piezo_openloop.workflows.experiments` (with sensor noise)
are fitted by :func:`piezo_openloop.identify.identify_model`, and the identified chain
runs offline (:func:`piezo_openloop.graph.simulate.simulate_run`) against the same plant
with another noise seed.  Plant structure (Bouc-Wen hysteresis + output quadratic +
Kelvin-Voigt creep bank + modal mechanics behind a band-limited amplifier) differs from
the compensator models (modified PI + 6-element linear creep / log creep controller +
second-order mode), so no figure is an inverse crime.  Metrics: MODELS.md s.6
(:mod:`piezo_openloop.core.metrics`).  Units: um and % in the report, SI inside.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.identify import identify_model
from piezo_openloop.identify.workflow import identify_log_creep_controller
from piezo_openloop.workflows.experiments import (
    BIPOLAR_DRIVE,
    IDENTIFY_OPTIONS,
    NEGATIVE_DRIVE,
    bipolar_sine,
    closed_loop_hold_runs,
    compensated_run,
    hold_pid,
    identification_runs,
    open_loop_run,
    sine,
    step,
    triangle,
)
from piezo_openloop.workflows.studies.hysteresis_range import hysteresis_range_study
from piezo_openloop.workflows.studies.hysteresis_range import render as render_range_study

BIMORPH_OPTIONS = IDENTIFY_OPTIONS["bimorph"]
RATE_FREQUENCIES_HZ = (0.1, 10.0, 20.0)  # bimorph paper Table 2
RATE_PERIODS = 5  # the same number of periods at every frequency
#: step experiments: a driver slew limit (V/s) that passes a shaper's impulse steps in one
#: 10 kHz sample (100 V), about the rate the 1 kHz amplifier itself can follow
#: (150 V / (1 / 2 pi 1 kHz) = 9.4e5 V/s); the default 1e5 V/s ramps them over samples
STEP_DRIVE = {"slew_rate_v_per_s": 1.0e6}
DEFAULT_SLEW_V_PER_S = 1.0e5


def branch_errors_pct(run, stroke: float, t_from: float = 0.0) -> dict[str, tuple[float, float]]:
    """Tracking error y - y_r per branch of the reference, in % of ``stroke`` (m)."""
    sel = run.time >= t_from
    r, y = run.reference[sel], run.displacement[sel]
    br = metrics.branch_error_ranges(r, y - r)
    return {k: (100 * a / stroke, 100 * b / stroke) for k, (a, b) in br.items()}


def hysteresis_percent(run, t_from: float = 0.0) -> float:
    """Largest gap between the rising and falling branches of y over ptp(y) (%), from
    ``t_from`` (s) on."""
    sel = run.time >= t_from
    r, y = run.reference[sel], run.displacement[sel]
    d = metrics.branch_directions(r)
    grid = np.linspace(np.min(r) + 0.05 * np.ptp(r), np.max(r) - 0.05 * np.ptp(r), 200)
    gaps = []
    for sgn in (1.0, -1.0):
        sel = d == sgn
        order = np.argsort(r[sel])
        gaps.append(np.interp(grid, r[sel][order], y[sel][order]))
    return float(100 * np.max(np.abs(gaps[0] - gaps[1])) / np.ptp(y))


def _drift(run, t_step: float) -> float:
    return float(metrics.creep_drift(run.time, run.displacement, t_step, 0.05, window=0.02))


def _creep_percent(run, t_step: float) -> float:
    """Creep drift in % of the step the run made (y at t0 after the step minus y before)."""
    before = float(np.mean(run.displacement[run.time < t_step][-50:]))
    at_t0 = float(np.interp(t_step + 0.05, run.time, run.displacement))
    return 100 * _drift(run, t_step) / (at_t0 - before)


def _step_figures(run, t_step: float) -> tuple[float, float]:
    over = metrics.overshoot_percent(run.time, run.displacement, t_step)
    settle = metrics.settling_time(run.time, run.displacement, 0.02, t_step)
    return over, settle


def bimorph_results(quick: bool = False) -> dict[str, Any]:
    """Figures on the bimorph preset (MODELS.md s.2-4, bimorph paper)."""
    hold = 200.0 if quick else 1200.0
    runs = identification_runs(preset="bimorph", creep_hold_s=hold)
    model = identify_model(runs, options=BIMORPH_OPTIONS)
    p = model.params
    out: dict[str, Any] = {"report": model.report(), "hold_s": hold}
    # hysteresis: the 30/60/90 V triangles, compensated to the strokes they gave open loop
    hyst = {}
    for i, (_, run) in enumerate(runs[:3]):
        peak = float(np.max(run.displacement))
        base = open_loop_run(triangle(peak), seed=2100 + i)
        comp = compensated_run(
            p, triangle(peak), seed=2100 + i, stages=("creep", "hysteresis"),
            driver_limits=NEGATIVE_DRIVE,
        )  # fmt: skip
        comp0 = compensated_run(p, triangle(peak), seed=2100 + i, stages=("creep", "hysteresis"))
        hyst[f"{(30, 60, 90)[i]} V"] = {
            "stroke_um": 1e6 * peak,
            "baseline": branch_errors_pct(base, peak),
            "compensated": branch_errors_pct(comp, peak),
            "compensated_0V_floor": branch_errors_pct(comp0, peak),
            "min_drive_v": float(np.min(comp.drive_voltage)),
        }
    out["hysteresis"] = hyst
    out["hysteresis_range"] = hysteresis_range_study()
    # creep: a 30 um step held, both compensators
    d = 30e-6
    scen = step(d, hold, 1.0)
    creep = {"baseline": _drift(open_loop_run(scen, seed=2200), 1.0)}
    creep["linear"] = _drift(
        compensated_run(p, scen, seed=2200, stages=("creep", "hysteresis")), 1.0
    )
    few = (12e-6, 30e-6, 60e-6, 90e-6, 120e-6)
    holds = closed_loop_hold_runs(*((few,) if quick else ()), hold_s=hold)
    log_params, log_fit, _ = identify_log_creep_controller(holds, p)
    out["log_fit"] = log_fit
    creep["log"] = _drift(
        compensated_run(
            {**p, "creep": log_params}, scen, seed=2200, stages=("creep", "hysteresis")
        ),
        1.0,
    )
    # the same law from per-sample PID holds (fewer targets): why the holds use a slow loop
    pid_holds = closed_loop_hold_runs(few, hold_s=hold, controller=hold_pid)
    pid_params, pid_fit, _ = identify_log_creep_controller(pid_holds, p)
    creep["log_pid_holds"] = _drift(
        compensated_run(
            {**p, "creep": pid_params}, scen, seed=2200, stages=("creep", "hysteresis")
        ),
        1.0,
    )
    at_30, pid_30 = (
        next(h for h in runs if abs(h.reference[0] - d) < 1e-9) for runs in (holds, pid_holds)
    )
    after = int(10 * at_30.sample_rate_hz)
    out["hold_loops"] = {
        "log_fit_pid": pid_fit,
        "reversals": {
            "slowing": metrics.reversal_fraction(at_30.drive_voltage[after:]),
            "pid": metrics.reversal_fraction(pid_30.drive_voltage[after:]),
        },
        "volts_30um": {
            "slowing": (float(at_30.drive_voltage[after]), float(at_30.drive_voltage[-1])),
            "pid": (float(pid_30.drive_voltage[after]), float(pid_30.drive_voltage[-1])),
        },
    }
    out["creep_um"] = {k: 1e6 * v for k, v in creep.items()}
    # shaping: the full chain, 30 um step at 10 kHz, shaper none / ZV / ZVD / ZVD detuned
    fs = 10000.0
    st = step(d, 0.2, 0.01)
    shaping = {}
    variants = {
        "none": None,
        "zv": {"type": "zv"},
        "zvd": {"type": "zvd"},
        "zvd_wn+10%": {"type": "zvd", "wn": 1.1 * p["shaper"]["wn"]},
        "zvd_wn-10%": {"type": "zvd", "wn": 0.9 * p["shaper"]["wn"]},
    }
    for name, change in variants.items():
        stages = ("creep", "hysteresis") if change is None else ("shaper", "creep", "hysteresis")
        q = {**p, "shaper": {**p["shaper"], **(change or {})}}
        shaping[name] = _step_figures(
            compensated_run(
                q, st, seed=2300, sample_rate_hz=fs, stages=stages, driver_limits=STEP_DRIVE
            ),
            0.01,
        )
    out["shaping"] = shaping
    out["shaping_diagnosis"] = _shaping_diagnosis(p, st, fs)
    # rate dependence: 30 V (40 um) sines at 0.1, 10, 20 Hz, five periods each
    rate = {}
    for f in RATE_FREQUENCIES_HZ:
        sc = sine(40e-6, f, RATE_PERIODS)
        base = open_loop_run(sc, seed=2400)
        comp = compensated_run(
            p, sc, seed=2400, stages=("creep", "hysteresis"), driver_limits=NEGATIVE_DRIVE
        )
        rows: dict[str, Any] = {}
        for label, run in (("baseline", base), ("compensated", comp)):
            e = np.abs(run.displacement - run.reference) / 40e-6 * 100
            rows[label] = (float(np.mean(e)), float(np.max(e)))
        e = np.abs(comp.displacement - comp.reference) / 40e-6 * 100
        periods = np.array_split(np.arange(e.size), RATE_PERIODS)
        rows["period_mean"] = (float(np.mean(e[periods[0]])), float(np.mean(e[periods[-1]])))
        rows["period_peak_um"] = tuple(
            1e6 * float(np.max(comp.displacement[i])) for i in (periods[0], periods[-1])
        )
        rate[f] = rows
    out["rate"] = rate
    return out


def _shaping_diagnosis(p: Mapping[str, Any], scen: Mapping[str, Any], fs: float) -> dict:
    """The shaped step at the driver's default slew limit (bimorph, ``fs`` Hz).

    Overshoot % unshaped / ZV / ZVD with ``limits.slew_rate_v_per_s`` left at its default
    (1e5 V/s: 10 V per sample at 10 kHz), which spreads each impulse step of the shaped
    reference over several samples, so the impulses no longer cancel the mode.
    """
    over = {}
    for name in ("none", "zv", "zvd"):
        stages = ("creep", "hysteresis") if name == "none" else ("shaper", "creep", "hysteresis")
        q = {**p, "shaper": {**p["shaper"], "type": "zvd" if name == "none" else name}}
        run = compensated_run(
            q, scen, seed=2300, sample_rate_hz=fs, stages=stages,
            driver_limits={"slew_rate_v_per_s": DEFAULT_SLEW_V_PER_S},
        )  # fmt: skip
        over[name] = metrics.overshoot_percent(run.time, run.displacement, 0.01)
    return {"default_slew": over}


def cantilever_results(quick: bool = False) -> dict[str, Any]:
    """Figures on the cantilever preset (MODELS.md s.2-4, cantilever paper)."""
    hold = 120.0 if quick else 600.0
    runs = identification_runs(
        preset="cantilever", creep_hold_s=hold, hysteresis_peaks_v=(40.0,),
        step_v=40.0, hysteresis_scenario="bipolar_sine",
    )  # fmt: skip
    model = identify_model(runs, options={"creep_elements": 6, "shaper": "zv"})
    p = model.params
    out: dict[str, Any] = {"report": model.report(), "hold_s": hold}
    amp = float(np.max(runs[0][1].displacement))
    # the paper's 40 V sine (about 20 um), two periods, scored on the second; baseline:
    # every stage bypassed, V = y_r / the identified static gain
    sc = bipolar_sine(amp, 0.1, 2)
    base = compensated_run(
        p, sc, preset="cantilever", seed=3100, stages=(), driver_limits=BIPOLAR_DRIVE
    )
    comp = compensated_run(
        p, sc, preset="cantilever", seed=3100, stages=("creep", "hysteresis"),
        driver_limits=BIPOLAR_DRIVE,
    )  # fmt: skip
    out["hysteresis_pct"] = (hysteresis_percent(base, 10.0), hysteresis_percent(comp, 10.0))
    d = 10e-6
    scen = step(d, hold, 1.0)
    base = compensated_run(p, scen, preset="cantilever", seed=3200, stages=())
    comp = compensated_run(p, scen, preset="cantilever", seed=3200, stages=("creep", "hysteresis"))
    out["creep_pct"] = (_creep_percent(base, 1.0), _creep_percent(comp, 1.0))
    fs = 10000.0
    st = step(d, 0.3, 0.01)
    shaping, peaks = {}, {}
    freqs = np.array([20.0, 100.0, 200.0, 300.0, 400.0, 440.0, 477.0, 520.0, 600.0, 800.0])
    for name, kind in (("none", None), ("2 impulses (zv)", "zv"), ("3 impulses (zvd)", "zvd")):
        stages = ("creep", "hysteresis") if kind is None else ("shaper", "creep", "hysteresis")
        q = {**p, "shaper": {**p["shaper"], "type": kind or "zv"}}
        run = compensated_run(
            q, st, preset="cantilever", seed=3300, sample_rate_hz=fs, stages=stages,
            driver_limits=STEP_DRIVE,
        )  # fmt: skip
        shaping[name] = _step_figures(run, 0.01)
        gains = []
        for f in freqs:
            sc = {**sine(2e-6, f, max(20.0, 0.12 * f)), "offset_m": 5e-6}
            r = compensated_run(
                q, sc, preset="cantilever", seed=3301, sample_rate_hz=fs, stages=stages,
                driver_limits=STEP_DRIVE,
            )  # fmt: skip
            g, _ = metrics.harmonic_response(r.time, r.reference, r.displacement, [f])
            gains.append(float(g[0]))
        peaks[name] = metrics.resonance_peak_db(freqs, np.array(gains), gains[0])
    out["shaping"] = shaping
    out["resonance_db"] = peaks
    return out


def _rng(pair: tuple[float, float]) -> str:
    return f"{pair[0]:+.2f} .. {pair[1]:+.2f}"


def render_markdown(b: Mapping[str, Any], c: Mapping[str, Any], thesis: str = "") -> str:
    """docs/results.md from the figures of :func:`bimorph_results`, :func:`cantilever_results`.

    ``thesis``: the thesis PI study section (:func:`thesis_section`), appended as is.
    """
    ok = lambda cond: "met" if cond else "**missed**"  # noqa: E731
    lines = [
        "# Reproduction report (generated by `make results`; do not edit)",
        "",
        "Identify-then-compensate on the simulated presets: the papers' identification",
        "experiments run on the plant with sensor noise, the models are fitted, and the",
        "compensated chain runs offline against the same plant (another noise seed).",
        "",
        "**Plant vs compensator (not an inverse crime).** Plant: Bouc-Wen hysteresis, an",
        "output quadratic (branch asymmetry), a 12-element Kelvin-Voigt creep bank tuned to",
        "the log law, one lightly damped mode behind a band-limited amplifier, DAC and sensor",
        "quantisation/noise. Compensator: a shaped PI (bimorph: play operators through",
        "piecewise-linear shape functions, a Preisach model in play form) or a plain PI",
        "(cantilever) identified on separate records from rest, a 6-element linear creep",
        "model (cantilever-form compensator) or the bimorph log creep controller fitted from",
        "closed-loop holds, and a ZV/ZVD shaper from a second-order fit.",
        "",
        "## Bimorph preset (bimorph paper)",
        "",
        "```",
        b["report"],
        "```",
        "",
        "### Hysteresis: 0.1 Hz triangles (error y - y_r, % of stroke, per branch)",
        "",
        "Paper: -9.07..9.46 um uncompensated, -1.22..1.78 um compensated at 120 um",
        "(about +-1.5 %). Target: within +-1 % per branch. The shaped PI is identified from",
        "the paper's 30/60/90 V triangles and the same triangles continued to -15 V: after",
        "a unipolar cycle this plant stays above 0 um at 0 V, so the compensated triangles",
        "drive below 0 V at the bottom of the falling branch (lowest drive in the last",
        "column). Compensated with the driver floor at -30 V (the amplifier's; with a 0 V",
        "floor the falling branch cannot get back to 0 um, second last column).",
        "",
        "| run | stroke um | branch | baseline % | compensated % | target | 0 V floor % "
        "| lowest drive V |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, h in b["hysteresis"].items():
        for br in ("rising", "falling"):
            comp = h["compensated"][br]
            lines.append(
                f"| {name} | {h['stroke_um']:.1f} | {br} | {_rng(h['baseline'][br])} | "
                f"{_rng(comp)} | {ok(max(abs(comp[0]), abs(comp[1])) <= 1.0)} | "
                f"{_rng(h['compensated_0V_floor'][br])} | "
                f"{h.get('min_drive_v', float('nan')):.1f} |"
            )
    lines += [
        "",
        "Why both the model type and the records below 0 V: the table below (plant creep "
        "off, no creep compensator; `python -m piezo_openloop.workflows.studies.hysteresis_range`) "
        "fits Kuhnen's modified PI and the shaped PI to the paper's triangles alone and "
        "with the -15 V records.  Without those records both models extrapolate at the "
        "bottom of the falling branch.  With them the modified PI trades the falling "
        "branch for the rising one from rest: it obeys Masing's rule (every branch after a "
        "reversal has the shape of the doubled loading curve, bent by one memoryless "
        "output map), and this plant's rising and falling strokes do not.  The shaped PI "
        "gives each stroke its own shape, as the bimorph paper's separate models of its "
        "lift and return strokes do.",
    ]
    if "hysteresis_range" in b:
        lines += ["", *render_range_study(b["hysteresis_range"])]
    cr = b["creep_um"]
    lines += [
        "",
        f"### Creep: 30 um step held {b['hold_s']:.0f} s (drift from t0 = 0.05 s, um)",
        "",
        "Paper: 5.5 um -> 0.3 um. Target: at most 0.3 um.",
        "",
        "| compensator | drift um | target |",
        "|---|---|---|",
        f"| none | {cr['baseline']:+.3f} | |",
        f"| linear (cantilever form) | {cr['linear']:+.3f} | {ok(abs(cr['linear']) <= 0.3)} |",
        f"| log controller (bimorph form, from slowing-integral holds; mean log fit "
        f"{b['log_fit']:.1f} %) | {cr['log']:+.3f} | {ok(abs(cr['log']) <= 0.3)} |",
    ]
    loops = b.get("hold_loops")
    if loops and "log_pid_holds" in cr:
        rev, volts = loops["reversals"], loops["volts_30um"]
        lines += [
            f"| log controller from per-sample PID holds (5 targets; mean log fit "
            f"{loops['log_fit_pid']:.1f} %) | {cr['log_pid_holds']:+.3f} | "
            "(comparison) |",
            "",
            "The calibration holds (MODELS.md s.3: the displacement held at 6, 12, ..., "
            "120 um, the drive recorded, 100 Hz) use an integral loop whose time constant "
            "grows with the time since the step, max(20 ms, t / 10) "
            "(`SlowingIntegralController`): creep slows as 1/t, so the loop may too.  A "
            "per-sample PID holds the displacement as closely, but its drive chatters on "
            f"the sensor noise (on the 30 um hold after 10 s the drive turns back on "
            f"{100 * rev['pid']:.0f} % of its steps, against {100 * rev['slowing']:.0f} % "
            "for the slowing loop), and this plant's Bouc-Wen loops do not close: every "
            "small up-and-down lowers its state, so the chatter ratchets the displacement "
            "up and the PID pulls the drive down to hold it "
            f"({volts['pid'][0]:.2f} -> {volts['pid'][1]:.2f} V from 10 s to the end, "
            f"against {volts['slowing'][0]:.2f} -> {volts['slowing'][1]:.2f} V).  That "
            "fall is not creep, and a smooth law played open loop cannot reproduce it "
            "(last row).  The law is fitted from 0.2 s on, after the hold loop has "
            "settled; u0 stays its value at t0 = 0.05 s.",
        ]
    lines += [
        "",
        "### Vibration: full chain, 30 um step at 10 kHz (driver slew limit 1e6 V/s)",
        "",
        "Paper: ZV 2.9 %, ZVD 0.6 % of the unshaped overshoot. Target: ZVD <= 0.6 %, and",
        "<= 5 % with the natural frequency off by 10 %.",
        "",
        "| shaper | overshoot % | % of unshaped | settling ms | target |",
        "|---|---|---|---|---|",
    ]
    o0 = b["shaping"]["none"][0]
    for name, (o, s) in b["shaping"].items():
        rel = 100 * max(o, 0.0) / o0
        tgt = {"zvd": rel <= 0.6, "zvd_wn+10%": rel <= 5, "zvd_wn-10%": rel <= 5}.get(name)
        lines.append(
            f"| {name} | {o:.3f} | {rel:.2f} | {1e3 * s:.2f} | {'' if tgt is None else ok(tgt)} |"
        )
    diag = b.get("shaping_diagnosis")
    if diag:
        slow = diag["default_slew"]
        lines += [
            "",
            "Driver slew limit: the rows above run the driver at "
            f"{STEP_DRIVE['slew_rate_v_per_s']:.0e} V/s, which passes each impulse step of "
            "the shaped reference within one sample (about what the 1 kHz amplifier itself "
            "follows).  At the default `limits.slew_rate_v_per_s` "
            f"({DEFAULT_SLEW_V_PER_S:.0e} V/s, 10 V per sample at 10 kHz) the driver "
            "spreads the larger steps over two or three samples, the impulses no longer "
            "cancel the mode, and the shaped overshoot grows to "
            + ", ".join(
                f"{k} {v:.3f} % ({100 * max(v, 0.0) / slow['none']:.2f} % of unshaped)"
                for k, v in slow.items()
                if k != "none"
            )
            + f" against {slow['none']:.2f} % unshaped.  A shaped chain needs a slew "
            "limit of at least its largest impulse step times the sample rate.",
        ]
    lines += [
        "",
        f"### Rate dependence: 40 um (30 V) sines, {RATE_PERIODS} periods each "
        "(relative error %: mean / max)",
        "",
        "Paper Table 2 compares its static PI with and without a rate-dependent (ARX) part",
        "at 0.1, 10 and 20 Hz.  Here: the static shaped PI with the linear creep",
        "compensator, driver floor -30 V as for the triangles, the same number of periods",
        "at every frequency.  The last two columns split the compensated run by period.",
        "",
        "| frequency Hz | baseline mean / max % | compensated mean / max % | "
        "compensated mean %, period 1 -> last | peak um, period 1 -> last |",
        "|---|---|---|---|---|",
    ]
    for f, rows in b["rate"].items():
        pm, pk = rows.get("period_mean"), rows.get("period_peak_um")
        lines.append(
            f"| {f:g} | {rows['baseline'][0]:.2f} / {rows['baseline'][1]:.2f} | "
            f"{rows['compensated'][0]:.2f} / {rows['compensated'][1]:.2f} | "
            + (f"{pm[0]:.2f} -> {pm[1]:.2f} | {pk[0]:.2f} -> {pk[1]:.2f} |" if pm else "| |")
        )
    first = {f: rows["period_mean"][0] for f, rows in b["rate"].items() if "period_mean" in rows}
    if first:
        lo, hi = min(first), max(first)
        lines += [
            "",
            f"Two effects.  In the first period the compensated error goes from "
            f"{first[lo]:.2f} % at {lo:g} Hz to {first[hi]:.2f} % at {hi:g} Hz: "
            "dynamics at the 50 ms scale that neither the static model nor the creep "
            "compensator (fitted from t0 = 0.05 s on) captures; the paper's rate-dependent "
            "(ARX) part is meant for this, and the workflow does not identify one yet.  "
            "Over the periods the error grows at "
            "every frequency, the larger effect: the plant's Bouc-Wen loops do not close "
            "(from rest each cycle ends a little higher than the last, until a periodic "
            "loop is reached; peak column), while every rate-independent model with closed "
            "minor loops (PI, modified PI, shaped PI, any Preisach model) repeats its "
            "first cycle.  No rate-dependent part removes that.",
        ]
    hb, hc = c["hysteresis_pct"]
    cb, cc = c["creep_pct"]
    lines += [
        "",
        "## Cantilever preset (cantilever paper)",
        "",
        "```",
        c["report"],
        "```",
        "",
        "| figure | paper | ours: uncompensated | ours: compensated |",
        "|---|---|---|---|",
        f"| hysteresis % (40 V amplitude sine, 0.1 Hz, second period) | ~20 -> < 2.5 | "
        f"{hb:.2f} | {hc:.2f} |",
        f"| creep % of a 10 um step over {c['hold_s']:.0f} s (of the step made at t0) | "
        f"~40 -> < 2.5 | {cb:.2f} | "
        f"{cc:.2f} |",
    ]
    for name, (o, s) in c["shaping"].items():
        lines.append(
            f"| overshoot % / settling ms, {name} | 62.5 / > 65 (unshaped) | | "
            f"{o:.2f} / {1e3 * s:.1f} |"
        )
    for name, db in c["resonance_db"].items():
        lines.append(f"| resonance peak dB, {name} | > 20 / < 2 / removed | | {db:.2f} |")
    tgt = c["resonance_db"].get("3 impulses (zvd)", np.inf) < 2.0
    lines += ["", f"Resonance peak below 2 dB with 3 impulses: {ok(tgt)}.", ""]
    if thesis:
        lines += [thesis.rstrip(), ""]
    return "\n".join(lines)


PLOTS_DIR = "results"  # the thesis study's plots, beside the report (docs/results/)


def thesis_section(report_path: str | Path) -> str:
    """The thesis PI study (:mod:`piezo_openloop.workflows.studies.thesis_pi`, about 100 s).

    Its plots go to ``<report dir>/results/`` and are linked relative to the report.
    """
    from piezo_openloop.workflows.studies import thesis_pi

    result = thesis_pi.run_study()
    plot_dir = Path(report_path).parent / PLOTS_DIR
    plots = thesis_pi.write_plots(result, plot_dir)
    return thesis_pi.markdown_section(result.rows, [f"{PLOTS_DIR}/{p.name}" for p in plots])


def generate(out: str | Path, quick: bool = False) -> Path:
    """Compute every figure and write the markdown report to ``out``.

    ``quick``: short holds, fewer hold targets and no thesis study (tests).
    """
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    thesis = "" if quick else thesis_section(path)
    text = render_markdown(bimorph_results(quick), cantilever_results(quick), thesis)
    path.write_text(text, encoding="utf-8")
    return path


def register(parser: argparse.ArgumentParser) -> None:
    """CLI ``results --out docs/results.md [--quick]``."""
    parser.add_argument("--out", default="docs/results.md", help="markdown file to write")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="short holds, fewer hold targets, no thesis study (tests)",
    )


def handler(args: argparse.Namespace) -> int:
    path = generate(args.out, quick=bool(args.quick))
    print(f"wrote {path}")
    return 0
