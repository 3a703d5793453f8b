"""Shaper robustness: residual vibration of a shaped step when the mode is not where the
shaper was designed for (docs/models.md s.4; cantilever paper s.V).

For each preset (bimorph, cantilever) and each shaper (ZV, ZVD) the shaper is designed
for the preset's *nominal* mode (``mechanics.natural_frequency_hz[0]`` and
``damping_ratio[0]`` of ``config/plants/<preset>.yaml``: the study measures robustness,
not identification error), and a step of :data:`STEP_M` runs through the full chain
(shaper, the shipped model's creep compensator and hysteresis inverse,
``config/models/<preset>.yaml``) into the plant whose mode frequency is detuned by
:data:`DETUNINGS` (-20 .. +20 %, every other plant effect as in the preset: hysteresis,
creep, amplifier bandwidth, DAC and sensor quantisation and noise), at
:data:`SAMPLE_RATE_HZ` with a driver slew limit that passes the impulse steps within a
sample (:data:`DRIVE`).  The same step unshaped (creep and hysteresis stages only) is the
reference.

Residual vibration, as in the input-shaping literature (Singer & Seering 1990; Singhose,
Seering & Singer 1997): the percentage residual vibration

    V(w) = 100 * A_res(shaped) / A_res(unshaped)  (%)

where A_res is the amplitude of the oscillation about the settled value *after the
shaper's duration* T_s (the time of its last tap).  Measured here: over a window of
:data:`WINDOW_PERIODS` damped periods of the detuned mode that starts :data:`SETTLE_S`
after t_step + T_s (the amplifier's own transient of the last impulse has decayed by
then), the displacement is fitted by least squares with
``c0 + c1 (t - tw) + exp(-zeta w (t - tw)) (a cos wd (t - tw) + b sin wd (t - tw))``
(w, zeta: the detuned plant's mode; the constant and the slope take the settled value
and the creep), and A_res = sqrt(a^2 + b^2) (um), the envelope at the window start tw.
Shaped and unshaped are measured over the same window, so the mode's decay cancels in
the ratio and V is comparable with the analytic curve
:func:`piezo_openloop.core.shaping.residual_vibration`, given for the continuous design
(``analytic``) and for the discrete taps the shaper actually applies at the sample rate
(``taps``; what the ZOH-sampled mode sees).  The fit's standard error of A_res (from the
fit residuals) is reported as ``a_res_se_um``.  SI inside; um and % in the result.  No ROS
import.

Run: ``python -m piezo_openloop.workflows.studies.shaper_robustness``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from piezo_openloop.core import metrics
from piezo_openloop.core.shaping import InputShaper, residual_vibration, shaper_from_params
from piezo_openloop.identify.model_io import read_model
from piezo_openloop.params.files import load_params
from piezo_openloop.params.resources import config_dir
from piezo_openloop.plant.presets import preset_path
from piezo_openloop.workflows.experiments import compensated_run, step

PRESETS = ("bimorph", "cantilever")
SHAPERS = ("zv", "zvd")
#: relative detuning of the plant's mode frequency from the shaper's design (-)
DETUNINGS = (-0.2, -0.1, 0.0, 0.1, 0.2)
SAMPLE_RATE_HZ = 10000.0
#: step size per preset (m): about 30 V on the bimorph, 20 V on the cantilever
STEP_M = {"bimorph": 30e-6, "cantilever": 10e-6}
STEP_START_S = 0.01
#: after the shaper's last tap, before the measurement window (s): 2 ms is 12 time
#: constants of the bimorph's 1 kHz amplifier and 6 of the cantilever's 470 Hz one
SETTLE_S = 2e-3
WINDOW_PERIODS = 3
#: a slew limit (V/s) that passes every impulse step of the shaped reference within one
#: 10 kHz sample (as the step figures of docs/results.md)
DRIVE = {"slew_rate_v_per_s": 1.0e6}
SEED = 2500


def nominal_mode(preset: str) -> tuple[float, float]:
    """(wn rad/s, zeta) of the preset plant's first mode (config/plants/<preset>.yaml)."""
    mech = load_params(preset_path(preset))["plant"]["mechanics"]
    return 2 * np.pi * float(mech["natural_frequency_hz"][0]), float(mech["damping_ratio"][0])


def shipped_model(preset: str) -> dict[str, Any]:
    """The shipped model params of ``preset`` (config/models/<preset>.yaml)."""
    return dict(read_model(config_dir() / "models" / f"{preset}.yaml").params)


def residual_amplitude(
    t: np.ndarray, y: np.ndarray, t_from: float, wn: float, zeta: float
) -> tuple[float, float]:
    """(A_res, its standard error) in m: the damped-sine envelope at ``t_from`` (s),
    over :data:`WINDOW_PERIODS` damped periods of the mode (``wn`` rad/s, ``zeta``)
    (:func:`piezo_openloop.core.metrics.residual_vibration_amplitude`)."""
    return metrics.residual_vibration_amplitude(t, y, t_from, wn, zeta, WINDOW_PERIODS)


def preset_study(
    preset: str,
    shapers: Sequence[str] = SHAPERS,
    detunings: Sequence[float] = DETUNINGS,
    seed: int = SEED,
) -> dict[str, Any]:
    """Residual vibration of ``shapers`` on ``preset`` with the mode detuned.

    Returns ``{"f_hz", "zeta", "step_um", "rows": [...]}``, one row per (shaper,
    detuning): shaper, detuning (-), duration_ms (T_s), a_res_um, a_res_se_um,
    unshaped_um (A_res of the unshaped step over the same window), v_pct (measured V),
    analytic_pct, taps_pct.
    """
    wn, zeta = nominal_mode(preset)
    model = shipped_model(preset)
    size = STEP_M[preset]
    scen = step(size, 0.1, STEP_START_S)
    ts = 1.0 / SAMPLE_RATE_HZ
    designs = {}
    for kind in shapers:
        params = {"type": kind, "wn": wn, "zeta": zeta}
        amps, times = shaper_from_params(params)
        designs[kind] = (params, amps, times, InputShaper.from_params(params, ts))
    rows = []
    for k, d in enumerate(detunings):
        w = wn * (1.0 + d)
        plant = {"mechanics": {"natural_frequency_hz": [w / (2 * np.pi)]}}
        common = dict(
            preset=preset, seed=seed + k, sample_rate_hz=SAMPLE_RATE_HZ,
            driver_limits=DRIVE, plant=plant,
        )  # fmt: skip
        unshaped = compensated_run(model, scen, stages=("creep", "hysteresis"), **common)
        for kind, (params, amps, times, shaper) in designs.items():
            shaped = compensated_run(
                {**model, "shaper": params}, scen, stages=("shaper", "creep", "hysteresis"),
                **common,
            )  # fmt: skip
            t_from = STEP_START_S + shaper.duration + SETTLE_S
            a_res, se = residual_amplitude(shaped.time, shaped.displacement, t_from, w, zeta)
            a_un, _ = residual_amplitude(unshaped.time, unshaped.displacement, t_from, w, zeta)
            rows.append(
                {
                    "shaper": kind,
                    "detuning": float(d),
                    "duration_ms": 1e3 * shaper.duration,
                    "a_res_um": 1e6 * a_res,
                    "a_res_se_um": 1e6 * se,
                    "unshaped_um": 1e6 * a_un,
                    "v_pct": 100 * a_res / a_un,
                    "analytic_pct": 100 * float(residual_vibration(amps, times, w, zeta)),
                    "taps_pct": 100
                    * float(residual_vibration(shaper.coefficients, shaper.tap_times, w, zeta)),
                }
            )
    return {"f_hz": wn / (2 * np.pi), "zeta": zeta, "step_um": 1e6 * size, "rows": rows}


def compute(
    presets: Sequence[str] = PRESETS,
    shapers: Sequence[str] = SHAPERS,
    detunings: Sequence[float] = DETUNINGS,
) -> dict[str, dict[str, Any]]:
    """:func:`preset_study` for each preset (a few seconds in all)."""
    return {p: preset_study(p, shapers, detunings) for p in presets}


def render(result: dict[str, dict[str, Any]]) -> list[str]:
    """Markdown lines: one table per preset."""
    lines = [
        "## Shaper robustness: residual vibration with the mode detuned (both presets)",
        "",
        "`python -m piezo_openloop.workflows.studies.shaper_robustness`.  The shaper is "
        "designed for the preset's nominal mode, the plant's mode frequency is detuned "
        f"by the first column; a step through the full chain at {SAMPLE_RATE_HZ / 1e3:g} "
        "kHz (shipped creep and hysteresis models).  Residual vibration V = the "
        "amplitude of the oscillation after the shaper's duration (a damped sine at the "
        f"plant's mode fitted over {WINDOW_PERIODS} periods from "
        f"{1e3 * SETTLE_S:g} ms after the last tap), in um and in % of the unshaped "
        "step's over the same window; beside it the analytic V(w) of the continuous "
        "design and of the discrete taps the shaper applies.  Target: residual "
        "vibration measured as amplitude, not overshoot, at +-10 and +-20 %.",
    ]
    for preset, res in result.items():
        lines += [
            "",
            f"{preset}: mode {res['f_hz']:.1f} Hz, zeta {res['zeta']:.3f}, "
            f"{res['step_um']:.0f} um step.",
            "",
            "| shaper | mode detuning | residual um | V measured % | V analytic % "
            "| V taps % | unshaped um |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in res["rows"]:
            lines.append(
                f"| {r['shaper'].upper()} | {100 * r['detuning']:+.0f} % | "
                f"{r['a_res_um']:.3f} +- {r['a_res_se_um']:.3f} | {r['v_pct']:.2f} | "
                f"{r['analytic_pct']:.2f} | {r['taps_pct']:.2f} | {r['unshaped_um']:.2f} |"
            )
    lines += [
        "",
        "At 0 % the residual is what the rest of the chain leaves (the shipped hysteresis "
        "inverse and creep compensator are not exact, so the staircase the plant sees is "
        "not exactly the shaped one; sensor noise).  Checked by "
        "test/studies/test_shaper_robustness.py: at +-20 % ZVD's measured V is below "
        "ZV's and below the geometric mean of the two analytic (taps) curves, ZV's above "
        "it: each shaper has its own curve's robustness.",
    ]
    return lines


def main() -> None:  # pragma: no cover - the report's own command
    print("\n".join(render(compute())))


if __name__ == "__main__":  # pragma: no cover
    main()
