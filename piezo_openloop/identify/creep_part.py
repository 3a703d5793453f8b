"""The creep part of the sequential identification (docs/models.md s.3; no ROS import):
the hold, linear or log creep, the refinement passes with the hysteresis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from piezo_openloop.core.creep import (
    KelvinVoigtCreep,
    LinearCreepCompensator,
    LogCreepKernel,
    creep_model_output,
    fit_log_creep_compensator,
    identify_linear_creep,
    identify_log_creep,
)
from piezo_openloop.core.hysteresis import (
    static_model,
)
from piezo_openloop.core.metrics import creep_drift, fit_percent
from piezo_openloop.identify.checks import (
    IdentificationError,
    StepInfo,
    check_creep_run,
    check_sample_rate,
    check_signals,
    run_name,
)
from piezo_openloop.identify.excitation import (
    longest_hold,
)
from piezo_openloop.identify.hysteresis_part import identify_hysteresis
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.selection import (
    Candidate,
)
from piezo_openloop.io.run_data import RunData

# ---------------------------------------------------------------------------- creep
CREEP_T0_S = 0.05  # bimorph paper t0: the hysteresis model is the displacement t0 after a step
CREEP_FIT_RATE_HZ = 50.0  # the creep fit runs on the hold subsampled to about this rate


def _boxcar(y: np.ndarray, width: int) -> np.ndarray:
    """Centred moving mean of ``width`` (even) samples, the ends left as they are.

    Anti-aliasing before the creep fit takes every m-th sample: a lightly damped mode
    still ringing after the step (e.g. near the Nyquist frequency of a 1 kHz record)
    aliases into a slow offset when sampled every m-th sample, and the fit then takes
    it for fast creep; an even window cancels an oscillation at the Nyquist frequency.
    """
    if width < 2 or y.size <= width:
        return y
    out = y.copy()
    mean = np.convolve(y, np.ones(width) / width, mode="valid")  # window [i, i + width)
    h = width // 2
    out[h : h + mean.size] = mean
    return out


def identify_creep(
    named_runs: Sequence[tuple[str, RunData]],
    params: Mapping[str, Any],
    opts: IdentifyOptions,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """:func:`identify_creep_form` for ``opts.creep_form``; "auto" chooses the form on
    the held-out end of the hold (IdentifyOptions.creep_form), the table in
    ``details["held_out"]`` (form, fit train %, fit held-out %, chosen)."""
    if opts.creep_form != "auto":
        return identify_creep_form(named_runs, params, opts)
    name, run, t, x, y, step = max(
        (_creep_window(n, r, opts.min_hold_s) for n, r in named_runs),
        key=lambda c: c[5].hold_s,
    )
    frac = float(opts.holdout_fraction)
    t_cut = step.t_step + (1.0 - frac) * step.hold_s
    train = run.select(t <= t_cut)
    ts = 1.0 / float(run.sample_rate_hz)
    u = static_model(params).process(x)
    k = step.index
    u_rel = u - float(np.mean(u[:k]))
    y_rel = y - float(np.mean(y[:k]))
    tail = t > t_cut
    rows = []
    for form in ("linear", "log"):
        fopts = replace(opts, creep_form=form, min_hold_s=(1.0 - frac) * opts.min_hold_s)
        try:
            c, fit_tr, d = identify_creep_form([(name, train)], params, fopts)
        except IdentificationError:
            continue
        y_hat = d["hysteresis_scale"] * creep_model_output(c, u_rel, ts)
        rows.append(
            {
                "form": form,
                "fit_train_pct": float(fit_tr),
                "fit_held_out_pct": fit_percent(y_rel[tail], y_hat[tail]),
                "chosen": False,
            }
        )
    if not rows:
        raise IdentificationError(f"{name}: creep fit failed for both forms")
    best = max(rows, key=lambda r: r["fit_held_out_pct"])
    best["chosen"] = True
    out, fit, details = identify_creep_form(
        [(name, run)], params, replace(opts, creep_form=best["form"])
    )
    details["held_out"] = rows
    return out, fit, details


def identify_creep_form(
    named_runs: Sequence[tuple[str, RunData]],
    params: Mapping[str, Any],
    opts: IdentifyOptions,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Fit the creep model of (hysteresis inverse + actuator); returns (params, fit %, details).

    Uses the run with the longest hold.  Input u = static model of the applied voltage
    (m), output y = measured displacement (m), both relative to their rest values before
    the step; the ``creep_skip_s`` after the step are left out of the fit.

    Normalisation: the slow runs only fix the product of hysteresis and creep gains, so
    the split is fixed as in the bimorph paper, whose hysteresis model is the
    displacement ``t0`` = 0.05 s after a step (d0): the creep model is divided by its
    step response at t0, and ``details["hysteresis_scale"]`` is that response g (the
    measured step at t0 over the static model's prediction of it).  Without hysteresis
    records the caller multiplies the static gain by g; with them the hysteresis keeps
    the gain its records give it (:func:`_fit_creep_part`).  The fitted model is then
    y = (a + Gcr) u with unit gain at t0.  The displacement is smoothed by a centred
    mean over the subsampling step before the fit (:func:`_boxcar`).
    """
    checked = [_creep_window(name, run, opts.min_hold_s) for name, run in named_runs]
    name, run, t, x, y, step = max(checked, key=lambda c: c[5].hold_s)
    ts = 1.0 / float(run.sample_rate_hz)
    u = static_model(params).process(x)
    k = step.index
    u_rel = u - float(np.mean(u[:k]))
    y_rel = y - float(np.mean(y[:k]))
    du = float(np.mean(u_rel[k:]))
    if du == 0:
        raise IdentificationError(f"{name}: the step does not change the modelled displacement")
    t_norm = max(CREEP_T0_S, ts)
    # every m-th sample, the step sample kept: the drift is slow, and the separable
    # least squares costs one filter pass per element and iteration over the record
    m = max(1, int(float(run.sample_rate_hz) // CREEP_FIT_RATE_HZ))
    sub = np.arange(k % m, t.size, m)
    y_fit = _boxcar(y_rel, 2 * ((m + 1) // 2))
    try:
        if opts.creep_form == "linear":
            model, fit = identify_linear_creep(
                t[sub],
                u_rel[sub],
                y_fit[sub],
                n_elements=int(opts.creep_elements),
                fit_from=step.t_step + max(opts.creep_skip_s, 1.5 * m * ts),
                fit_offset=False,
                min_time_constant=max(opts.creep_skip_s, 1.5 * m * ts),
            )
            g = float(model.step_response(t_norm))
            model = KelvinVoigtCreep(
                model.static_gain / g, model.weights / g, model.time_constants, ts
            )
            summary = {"dc_gain": float(model.dc_gain())}
        else:
            d0, lam, fit = identify_log_creep(
                t, y_rel, step.t_step, t0=t_norm, subtract_baseline=False
            )
            g = d0 / du
            model = LogCreepKernel(1.0, lam, ts, t0=t_norm)
            summary = {"gain": 1.0, "lam": float(lam)}
        out = LinearCreepCompensator.from_model(model).to_params()
    except ValueError as exc:
        raise IdentificationError(f"{name}: creep fit failed ({exc})") from None
    if not (np.isfinite(g) and g > 0):
        raise IdentificationError(
            f"{name}: the displacement {t_norm:.3g} s after the step has the wrong sign "
            "for the hysteresis model (check the sign of the displacement signal)"
        )
    drift = creep_drift(t, y, step.t_step, t0=t_norm)
    details = {
        "runs": [name],
        **summary,
        "hysteresis_scale": float(g),
        "measured_drift_m": float(drift),
        "hold_s": step.hold_s,
    }
    return out, float(fit), details


def _creep_window(
    name: str, run: RunData, min_hold_s: float
) -> tuple[str, RunData, np.ndarray, np.ndarray, np.ndarray, StepInfo]:
    """The run's step and hold (:func:`check_creep_run`); when the run is not one step
    from rest, its longest hold anywhere (:func:`~piezo_openloop.identify.excitation.
    longest_hold`) with the level before it, named ``RUN (hold from t = ... s)``."""
    try:
        return (name, run, *check_creep_run(run, name, min_hold_s))
    except IdentificationError as exc:
        if "no voltage step" not in str(exc):
            raise
        t, x, _ = check_signals(run, name)
        hold = longest_hold(t, x)
        if hold is None:
            raise IdentificationError(
                f"{name}: no voltage hold for creep identification (need a level held for "
                f"at least {min_hold_s:.4g} s after a change of the voltage)"
            ) from None
        c, a, b = hold
        sub = run.select(slice(c, b + 1))
        label = f"{name} (hold from t = {t[a]:.4g} s)"
        try:
            return (label, sub, *check_creep_run(sub, label, min_hold_s))
        except IdentificationError as inner:
            raise IdentificationError(
                f"{exc}; nor a hold after a fast change (need a level held for at least "
                f"{min_hold_s:.4g} s; the longest one: {inner})"
            ) from None


def identify_log_creep_controller(
    hold_runs: Sequence[RunData],
    params: Mapping[str, Any],
    t0: float = CREEP_T0_S,
    degree: int = 2,
    fit_from_s: float = 0.2,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Bimorph creep controller from closed-loop hold runs (docs/models.md s.3, eq. (17)).

    Each run holds a displacement d (its ``reference``, m; else the median measured
    displacement) from its first sample on; its drive voltage (V) is mapped through the
    identified forward hysteresis model (from rest) to the hysteresis-inverse input
    u (m) that held d, and :func:`~piezo_openloop.core.creep.fit_log_creep_compensator`
    fits u = u0(d) (1 - lam_u(d) log10(t/t0)) per run, on t >= ``fit_from_s`` (s; the
    hold loop is still settling at t0), and u0, lam_u by polynomials of ``degree``.
    Returns (``type: log`` compensator params, mean fit %, details).
    """
    if len(hold_runs) <= degree:
        raise IdentificationError(
            f"creep controller: {len(hold_runs)} hold runs, need more than degree={degree}"
        )
    if not (math.isfinite(fit_from_s) and fit_from_s >= 0):
        raise ValueError(f"fit_from_s: must be finite and >= 0 (s), got {fit_from_s!r}")
    targets, records = [], []
    for i, run in enumerate(hold_runs):
        name = run_name(run, i)
        t, x, y = check_signals(run, name)
        check_sample_rate(run, name, "creep")
        d = float(run.reference[0]) if run.reference is not None else float(np.median(y))
        if not d > 0:
            raise IdentificationError(f"{name}: hold target {d:.4g} m is not positive")
        u = static_model(params).process(x)
        tr = t - t[0]
        keep = tr >= fit_from_s - 1e-9
        if np.count_nonzero(keep) < 10:
            raise IdentificationError(
                f"{name}: fewer than 10 samples after {fit_from_s:g} s to fit the hold law"
            )
        targets.append(d)
        records.append((tr[keep], u[keep]))
    ts = 1.0 / float(hold_runs[0].sample_rate_hz)
    try:
        comp, table = fit_log_creep_compensator(
            targets, records, ts, t0, u0_degree=degree, lam_u_degree=degree
        )
    except ValueError as exc:
        raise IdentificationError(f"creep controller fit failed ({exc})") from None
    details = {
        "runs": [run_name(r, i) for i, r in enumerate(hold_runs)],
        "targets_m": [float(v) for v in table[:, 0]],
        "u0_m": [float(v) for v in table[:, 1]],
        "lam_u": [float(v) for v in table[:, 2]],
        "fits": [float(v) for v in table[:, 3]],
    }
    return comp.to_params(), float(np.mean(table[:, 3])), details


def _fit_creep_part(
    assigned: Mapping[str, Sequence[tuple[str, RunData]]],
    params: dict[str, Any],
    fits: dict[str, float],
    details: dict[str, dict[str, Any]],
    opts: IdentifyOptions,
) -> None:
    """Creep on (hysteresis inverse + actuator), then the refinement passes (in place).

    Each pass refits the hysteresis on the creep-compensated slow runs (operator count
    kept) and the creep again, normalised at t0 (:func:`identify_creep`); the passes
    stop early once the step gain g (measured displacement t0 after the step over the
    hysteresis model's prediction) moves by less than 0.1 %.  With hysteresis records
    the hysteresis model keeps the gain those records give it (refitted on the
    creep-compensated records, which fixes the product of the two gains there): the
    step only shapes the creep.  A hysteresis model that mispredicts a voltage jump (a
    Duhem actuator discretised per sample responds to a jump unlike to a ramp) would
    otherwise rescale the whole loop by g (e.g. 2.3 on test/identify/foreign_plant.py);
    ``details["creep"]["step_gain"]`` reports g.  Without hysteresis records the static
    gain is multiplied by g as before.  With
    ``hysteresis_model`` "auto" the first fit was a plain PI (the slow runs still hold
    creep, whose drift after a reversal looks like rate dependence), and the held-out
    selection runs in the first pass, on the creep-compensated runs; the later passes
    keep its choice.
    """
    have_h = "hysteresis" in params

    def creep_pass() -> float:
        params["creep"], fits["creep"], details["creep"] = identify_creep(
            assigned["creep"], params, opts
        )
        g = details["creep"]["hysteresis_scale"]
        details["creep"]["step_gain"] = g
        if not have_h:
            params["static_gain_m_per_v"] *= g
        return g

    g = creep_pass()
    if not have_h:
        return
    passes = 0
    # the operator-count search happened in the first fit; the refits keep its count
    search = details["hysteresis"].get("operator_errors", {})
    table = details["hysteresis"].get("held_out")
    select_now = opts.hysteresis_model == "auto"
    while passes < max(int(opts.refine_passes), int(select_now)):
        # the rest reading: H's rest output (reference frame) + the records' sensor offset
        offsets = details["hysteresis"].get("sensor_offsets_m") or {"": 0.0}
        rest = float(static_model(params).process(np.zeros(1))[0])
        rest += float(np.mean(list(offsets.values())))
        if select_now:
            params["hysteresis"], fits["hysteresis"], details["hysteresis"] = identify_hysteresis(
                assigned["hysteresis"], opts, params["creep"], rest
            )
            table, search, select_now = details["hysteresis"].get("held_out"), {}, False
        else:
            fixed = replace(opts, n_operators=details["hysteresis"]["n_operators"])
            params["hysteresis"], fits["hysteresis"], details["hysteresis"] = identify_hysteresis(
                assigned["hysteresis"],
                fixed,
                params["creep"],
                rest,
                fixed=Candidate(**details["hysteresis"]["candidate"]),
            )
        g_before, g = g, creep_pass()
        passes += 1
        if abs(g - g_before) <= 1e-3 * abs(g_before):
            break
    details["hysteresis"]["operator_errors"] = search
    if table:
        details["hysteresis"]["held_out"] = table
    details["hysteresis"]["refine_passes"] = passes
    details["hysteresis"]["final_scale"] = g
