"""The dynamics part of the sequential identification (docs/models.md s.4; no ROS
import): the mode from one step or a whole record, the shaper design.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.creep import (
    creep_model_output,
)
from piezo_openloop.core.dynamics import identify_second_order
from piezo_openloop.core.hysteresis import (
    static_model,
)
from piezo_openloop.core.metrics import overshoot_percent
from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.identify.checks import (
    MIN_SAMPLES_PER_PERIOD,
    IdentificationError,
    StepInfo,
    check_creep_run,
    check_dynamics_run,
    check_sample_rate,
    check_signals,
)
from piezo_openloop.identify.excitation import (
    MAX_REL_SIGMA_WN,
    MIN_EXCITATION_SHARE,
    MIN_RSS_RATIO,
    fit_mode,
    mode_sigmas,
)
from piezo_openloop.identify.hysteresis_part import linear_static_gain
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.io.run_data import RunData


# ---------------------------------------------------------------------------- dynamics
def identify_dynamics(
    named_runs: Sequence[tuple[str, RunData]],
    params: Mapping[str, Any],
    opts: IdentifyOptions,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Fit the lightly damped mode and design the shaper; returns (params, fit %, details).

    Input = displacement predicted by the static (and, if identified, creep) model for
    the applied voltage.  A run with one step from rest (the highest sample rate wins)
    is fitted as before: window from 10 % of ``dynamics_window_s`` before the step to
    ``dynamics_window_s`` after it.  Otherwise (a step train, staircase, chirp, PRBS or
    multisine, starting anywhere) the longest run at the highest rate is fitted whole
    (:func:`~piezo_openloop.identify.excitation.fit_mode`).  Both report wn and zeta
    with their 1-sigma (``details["sigma_wn"]``, ``details["sigma_zeta"]``).
    """
    steps, others, reasons = [], [], []
    for name, run in named_runs:
        try:
            steps.append((name, run, *check_dynamics_run(run, name)))
        except IdentificationError as exc:
            if "no voltage step" not in str(exc):
                raise
            t, x, y = check_signals(run, name)
            check_sample_rate(run, name, "dynamics")
            others.append((name, run, t, x, y))
            reasons.append(str(exc))
    if steps:
        name, run, t, x, y, step = max(steps, key=lambda c: c[1].sample_rate_hz)
        t_lo = step.t_step - 0.1 * opts.dynamics_window_s
        sel = (t >= t_lo) & (t <= step.t_step + opts.dynamics_window_s)
    else:
        name, run, t, x, y = max(others, key=lambda c: (c[1].sample_rate_hz, c[2].size))
        sel, step = np.ones(t.size, dtype=bool), None
    ts = 1.0 / float(run.sample_rate_hz)
    u = static_model(params).process(x)
    if "creep" in params:
        u = creep_model_output(params["creep"], u - u[0], ts) + u[0]
    try:
        if step is not None:
            model, fit = identify_second_order(t[sel], u[sel], y[sel])
            sig = mode_sigmas(model, u[sel], y[sel], ts)
        else:
            model, fit, sig = fit_mode(u[sel], y[sel], ts)
    except ValueError as exc:
        raise IdentificationError(f"{name}: second-order fit failed ({exc})") from None
    if step is None and not (
        sig["rel_wn"] <= MAX_REL_SIGMA_WN
        and sig["rss_ratio"] >= MIN_RSS_RATIO
        and sig["excitation_share"] >= MIN_EXCITATION_SHARE
    ):
        raise IdentificationError(
            f"{reasons[0] if reasons else name}; and the record is not informative for "
            "dynamics: the voltage puts "
            f"{100 * sig['excitation_share']:.3g} % of its power near the fitted "
            f"{model.wn / (2 * np.pi):.4g} Hz mode (need >= {100 * MIN_EXCITATION_SHARE:g} %), "
            f"frequency uncertain by {100 * sig['rel_wn']:.3g} % (need <= "
            f"{100 * MAX_REL_SIGMA_WN:.3g} %), residual reduced {sig['rss_ratio']:.3g}x "
            f"(need >= {MIN_RSS_RATIO:g}x); record a fast voltage step or step train, a chirp "
            "through the mode, PRBS or multisine"
        )
    fs = 1.0 / ts
    fd = model.damped_frequency / (2 * np.pi)
    if model.zeta >= 1 or fd == 0:
        raise IdentificationError(
            f"{name}: no lightly damped mode in the step response (zeta = {model.zeta:.3g}); "
            "an input shaper is not needed"
        )
    if fs < MIN_SAMPLES_PER_PERIOD * fd:
        raise IdentificationError(
            f"{name}: sample rate {fs:.6g} Hz is too low for the {fd:.4g} Hz mode (need "
            f"at least {MIN_SAMPLES_PER_PERIOD} samples per period: "
            f"{MIN_SAMPLES_PER_PERIOD * fd:.4g} Hz)"
        )
    from piezo_openloop.identify.joint_workflow import shaper_type

    kind = shaper_type(opts.shaper, {"rel_wn": sig["rel_wn"], "zeta": sig["zeta"]}, model.zeta)
    shaper = {"type": kind, "wn": float(model.wn), "zeta": float(model.zeta)}
    try:
        shaper_from_params(shaper)
    except ValueError as exc:
        raise IdentificationError(f"{name}: shaper design failed ({exc})") from None
    details = {
        "runs": [name],
        "gain": float(model.gain),
        "sigma_wn": float(sig["wn"]),
        "sigma_zeta": float(sig["zeta"]),
        "excitation": "one step" if step is not None else "whole record",
    }
    if step is not None:
        details["overshoot_pct"] = _overshoot(t[sel], y[sel], step)
    return shaper, float(fit), details


def _overshoot(t: np.ndarray, y: np.ndarray, step: StepInfo) -> float:
    try:
        return overshoot_percent(t, y, step.t_step)
    except ValueError:
        return float("nan")


def _step_static_gain(named_runs: Iterable[tuple[str, RunData]], part: str) -> float:
    """Displacement change per volt of a step (m/V): the fallback static gain; for a run
    that is not one step (a staircase, a sweep), the least-squares slope of the record."""
    for name, run in named_runs:
        checker = check_creep_run if part == "creep" else check_dynamics_run
        args = (run, name, 0.0) if part == "creep" else (run, name)
        try:
            t, _, y, step = checker(*args)
        except IdentificationError as exc:
            if "no voltage step" not in str(exc):
                raise
            _, x, y = check_signals(run, name)
            return linear_static_gain(x, y)
        k = step.index
        after = t >= step.t_step + min(0.05, 0.5 * step.hold_s)
        return float((np.mean(y[after][:50]) - np.mean(y[:k])) / step.size)
    raise IdentificationError(f"no run for {part}")  # pragma: no cover - checked before
