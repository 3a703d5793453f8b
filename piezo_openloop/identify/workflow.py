"""Offline identification of the compensator models from measured runs (no ROS import).

docs/models.md s.1: each compensator is designed for the system to its right, so the parts
are fitted in chain order from the actuator outwards:

1. hysteresis (s.2): a PI (or modified PI) model voltage (V) -> displacement (m) from
   slow periodic runs with reversals (0.1 Hz triangles of 30/60/90 V in the bimorph
   paper); the operator count is selected as in the bimorph paper's Fig. 6.
2. creep (s.3): from a long step hold, expressed for (hysteresis inverse + actuator):
   input = the displacement the static model predicts for the applied voltage (the PI
   model output), output = the measured displacement, so the model's static gain is
   about 1 m/m.  Linear form: y = (a + Gcr) u (cantilever paper); log form:
   d0 (1 + lam log10(t/t0)) (bimorph paper), written as a streaming log kernel.
3. dynamics (s.4): a second-order fit of a fast step response, whose input is the
   displacement predicted by the static and creep models, so that only the lightly
   damped mode remains; the input shaper is designed for its wn, zeta.

Without a hysteresis part the static model is the straight line of slope
``static_gain_m_per_v`` (what the bypassed hysteresis stage inverts).

The result's ``params`` is a nested dict for a ROS 2 params file: ``hysteresis`` (the
forward model, :func:`~piezo_openloop.core.hysteresis.hysteresis_from_params`), ``creep``
(the creep model with its ``type``: ``kelvin_voigt`` or ``log_kernel``), ``shaper``
(``type``, ``wn`` rad/s, ``zeta``: :func:`~piezo_openloop.core.shaping.shaper_from_params`)
and ``static_gain_m_per_v``.  Parts not asked for are absent.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from piezo_openloop.core.creep import (
    KelvinVoigtCreep,
    LinearCreepCompensator,
    LogCreepKernel,
    at_sample_period,
    creep_compensator_from_params,
    creep_model_output,
    fit_log_creep_compensator,
    identify_linear_creep,
    identify_log_creep,
)
from piezo_openloop.core.dynamics import identify_second_order
from piezo_openloop.core.hysteresis import (
    static_model,
)
from piezo_openloop.core.metrics import creep_drift, fit_percent, overshoot_percent
from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.identify.checks import (
    MIN_SAMPLES_PER_PERIOD,
    PARTS,
    IdentificationError,
    StepInfo,
    check_creep_run,
    check_dynamics_run,
    check_hysteresis_run,
    check_sample_rate,
    check_signals,
    classify_run,
    run_name,
)
from piezo_openloop.identify.excitation import (
    MAX_REL_SIGMA_WN,
    MIN_EXCITATION_SHARE,
    MIN_RSS_RATIO,
    fit_mode,
    longest_hold,
    mode_sigmas,
)
from piezo_openloop.identify.hysteresis_fit import simulate_records
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.selection import (
    Candidate,
    fit_candidate,
    format_table,
    select_hysteresis,
)
from piezo_openloop.io.run_data import RunData

LabelledRun = tuple[str | None, RunData]

_NEEDS = {
    "hysteresis": "a slow (about 0.1 Hz) triangle or sine of the voltage with reversals",
    "creep": "one voltage step held for at least min_hold_s",
    "dynamics": "one fast voltage step sampled at 1 kHz or more",
}


@dataclass
class IdentifiedModel:
    """Identified compensator models.

    params: nested dict for a ROS 2 params file (see the module docstring).
    fits: fit % (docs/models.md s.6) per identified part: hysteresis, creep, dynamics.
    details: per-part figures for the report (runs used, operator errors, ...).
    """

    params: dict[str, Any]
    fits: dict[str, float] = field(default_factory=dict)
    details: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def parts(self) -> tuple[str, ...]:
        """Identified parts, in chain order from the actuator."""
        keys = {"hysteresis": "hysteresis", "creep": "creep", "dynamics": "shaper"}
        return tuple(p for p in PARTS if keys[p] in self.params)

    def report(self) -> str:
        """Human-readable summary: runs used, fit %, key parameters (SI units)."""
        lines = ["identified model"]
        k = self.params.get("static_gain_m_per_v")
        if k is not None:
            lines.append(f"  static gain: {k:.6g} m/V ({k * 1e6:.4g} um/V)")
        for part in self.parts:
            d = self.details.get(part, {})
            fit = self.fits.get(part)
            head = f"  {part}:"
            if fit is not None:
                head += f" fit {fit:.2f} %"
            if d.get("runs"):
                head += f"  from {', '.join(d['runs'])}"
            lines.append(head)
            lines.extend(f"    {line}" for line in _part_summary(part, self.params, d))
        for note in self.details.get("notes", {}).get("items", []):
            lines.append(f"  note: {note}")
        return "\n".join(lines)


def _part_summary(part: str, params: Mapping[str, Any], d: Mapping[str, Any]) -> list[str]:
    out: list[str] = []
    if part == "hysteresis":
        h = params["hysteresis"]
        if h["type"] == "bouc_wen":
            out.append(
                f"model bouc_wen, b {h['b_per_v']:.4g} /V, g {h['g_per_v']:.4g} /V, "
                "quadratic output map"
            )
        else:
            pi = h.get("pi", h)
            n_ops = len(pi["thresholds"])
            line = f"model {h['type']}, {n_ops} operators"
            if h["type"] == "shaped_pi":
                line += f" x {len(h['knots']) // n_ops} knots"
            out.append(line)
        if d.get("operator_errors"):
            errs = ", ".join(f"{n}: {e * 1e6:.3g}" for n, e in d["operator_errors"].items())
            out.append(f"mean |error| (um) per operator count: {errs}")
        if "error_range_m" in d:
            lo, hi = d["error_range_m"]
            out.append(f"model error {lo * 1e6:.3g} .. {hi * 1e6:.3g} um")
        if d.get("record_start"):
            out.append(f"records start from: {d['record_start']}")
        if d.get("lag"):
            lag = d["lag"]
            out.append(
                f"rate-dependent lag: {lag['delay_samples']} samples, pole {lag['pole']:.3g}"
            )
        if d.get("held_out"):
            out.append("held-out selection (last samples of every record not fitted):")
            out.extend(f"  {line}" for line in format_table(d["held_out"]))
        if d.get("joint"):
            out.append("fitted jointly with creep and the linear part; held-out records, "
                       "largest error in % of stroke:")  # fmt: skip
            rows = sorted(d["joint"]["candidates"], key=lambda r: r["held_out_max_error_pct"])
            for row in rows[:10] + [r for r in rows[10:] if r["chosen"]]:
                mark = "  <- chosen" if row["chosen"] else ""
                out.append(f"  {row['label']:<44} {row['held_out_max_error_pct']:8.3f}{mark}")
        if d.get("sensor_offsets_m"):
            offs = ", ".join(f"{k}: {v * 1e6:.4g}" for k, v in d["sensor_offsets_m"].items())
            out.append(f"sensor offset (tare) per record, um: {offs}")
    elif part == "creep":
        c = params["creep"]
        gcr = c.get("gcr", {})
        if "lam" in d:
            out.append(f"log creep: gain {d['gain']:.4g} m/m, lam {d['lam']:.4g} per decade")
        elif "time_constants" in gcr:
            taus = ", ".join(f"{v:.3g}" for v in gcr["time_constants"])
            out.append(f"linear creep: a = {c['static_gain']:.4g} m/m, tau = {taus} s")
        if "dc_gain" in d:
            out.append(f"static gain of (hysteresis inverse + actuator): {d['dc_gain']:.4g} m/m")
        for r in d.get("held_out", []):
            mark = "  <- chosen" if r["chosen"] else ""
            out.append(
                f"held out ({r['form']}): fit train {r['fit_train_pct']:.3f} %, end of the "
                f"hold {r['fit_held_out_pct']:.3f} %{mark}"
            )
        if "measured_drift_m" in d:
            out.append(
                f"measured drift {d['measured_drift_m'] * 1e6:.4g} um over {d['hold_s']:.4g} s hold"
            )
    elif part == "dynamics":
        s = params["shaper"]
        if "modes" in d:
            modes = ", ".join(
                f"{m['f_hz']:.5g} Hz zeta {m['zeta']:.3g} share {sh:.2f}"
                + ("" if m["below_fs_over_8"] else " (above fs/8: left to the shaper's robustness)")
                for m, sh in zip(d["modes"], d["mode_shares"], strict=True)
            )
            out.append(
                f"linear part: dead time {d['delay_samples']} samples, lag "
                f"{d['lag_time_constant_s'] * 1e3:.3g} ms, modes {modes}"
            )
            if d.get("note"):
                out.append(f"note: {d['note']}")
        out.append(
            f"mode {s['wn'] / (2 * np.pi):.5g} Hz (wn {s['wn']:.5g} rad/s), zeta "
            f"{s['zeta']:.4g}; shaper {s['type']}"
        )
        if "sigma_wn" in d:
            out.append(
                f"1-sigma: {d['sigma_wn'] / (2 * np.pi):.3g} Hz, zeta {d['sigma_zeta']:.3g} "
                f"(fitted on {d.get('excitation', 'one step')})"
            )
        if "overshoot_pct" in d:
            out.append(f"gain {d['gain']:.4g} m/m, measured overshoot {d['overshoot_pct']:.3g} %")
    return out


# ---------------------------------------------------------------------------- assignment
def assign_runs(
    runs: Sequence[LabelledRun], parts: Sequence[str], min_hold_s: float
) -> tuple[dict[str, list[tuple[str, RunData]]], list[str]]:
    """Which runs inform which requested part; returns ({part: [(name, run)]}, notes).

    Labelled runs go to their part only; unlabelled ones to every requested part
    :func:`~piezo_openloop.identify.checks.classify_run` says they inform.
    """
    out: dict[str, list[tuple[str, RunData]]] = {p: [] for p in parts}
    notes: list[str] = []
    for i, item in enumerate(runs):
        if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], RunData)):
            raise ValueError(f"runs[{i}]: expected a (part label or None, RunData) pair")
        label, run = item
        name = run_name(run, i)
        check_signals(run, name)
        if label is not None:
            if label not in PARTS:
                raise IdentificationError(
                    f"{name}: unknown part label {label!r} (one of {', '.join(PARTS)})"
                )
            if label in out:
                out[label].append((name, run))
            else:
                notes.append(f"{name} labelled {label}, which was not asked for: not used")
            continue
        informs = classify_run(run, name, min_hold_s)
        if not informs:
            raise IdentificationError(
                f"{name}: cannot tell what this run informs (neither a slow periodic "
                "voltage with reversals nor a single held step); label it PART=RUN"
            )
        used = [p for p in informs if p in out]
        for p in used:
            out[p].append((name, run))
        if not used:
            notes.append(f"{name} informs {', '.join(informs)}, not asked for: not used")
    for p in parts:
        if not out[p]:
            raise IdentificationError(
                f"no run for {p}: need {_NEEDS[p]} (label it {p}=RUN if it was given)"
            )
    return out, notes


# ---------------------------------------------------------------------------- hysteresis
CONTINUITY_SAMPLES = 1.5  # a run continues the previous one within this many periods


def hysteresis_records(
    named_runs: Sequence[tuple[str, RunData]],
) -> list[tuple[list[str], float, np.ndarray, np.ndarray]]:
    """Group the hysteresis runs into records: (names, sample rate Hz, x V, y m).

    A run continues the previous one (same record, play and creep states carried over)
    when it has the same sample rate and its first stamp follows the previous run's last
    stamp by at most ``CONTINUITY_SAMPLES`` sample periods (a long recording cut into
    files).  Any other run is a record of its own, taken to start from rest (the
    demagnetised state at its first voltage sample, no creep history), as the runs of
    :func:`piezo_openloop.workflows.experiments.identification_runs` and separate lab recordings do.
    """
    out: list[tuple[list[str], float, np.ndarray, np.ndarray]] = []
    last_stamp: int | None = None
    for name, run in named_runs:
        _, x, y = check_hysteresis_run(run, name)
        fs = float(run.sample_rate_hz)
        stamps = run.stamp_ns
        gap = None if last_stamp is None else int(stamps[0]) - last_stamp
        if (
            out
            and out[-1][1] == fs
            and gap is not None
            and 0 < gap <= CONTINUITY_SAMPLES * 1e9 / fs
        ):
            names, _, x0, y0 = out[-1]
            out[-1] = ([*names, name], fs, np.concatenate([x0, x]), np.concatenate([y0, y]))
        else:
            out.append(([name], fs, x, y))
        last_stamp = int(stamps[-1])
    return out


def _virgin_curve(
    records: Sequence[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """Samples where x reaches a new maximum of its record: the initial loading curve.

    By the wiping-out property a PI output returns to its initial loading curve whenever
    the input exceeds its past maximum, so with growing amplitudes (30/60/90 V) in one
    record the whole loading curve up to the largest peak is recovered, not just the
    first rise; records from rest each start on it.
    """
    xs, ys = [], []
    for x, y in records:
        prev_max = np.maximum.accumulate(np.concatenate([[-np.inf], x[:-1]]))
        new = x > prev_max
        xs.append(x[new])
        ys.append(y[new])
    return np.concatenate(xs), np.concatenate(ys)


def _fit_hysteresis(
    records: Sequence[tuple[np.ndarray, np.ndarray]],
    n: int,
    opts: IdentifyOptions,
    xv: np.ndarray,
    yv: np.ndarray,
    rest: float | None = None,
) -> tuple[Any, float]:
    cand = Candidate(opts.hysteresis_model, n)
    return fit_candidate(cand, records, opts, (xv, yv), 1.0, rest)


def _record_start(
    records: Sequence[tuple[np.ndarray, np.ndarray]],
    opts: IdentifyOptions,
    xv: np.ndarray,
    yv: np.ndarray,
) -> float | None:
    """Start state of the records (IdentifyOptions.record_start): None (first sample) or
    the rest voltage (V); "auto" compares the in-sample fit of a 6-operator PI."""
    rest = float(opts.rest_voltage_v)
    if opts.record_start == "first_sample":
        return None
    if opts.record_start == "rest":
        return rest
    if all(float(x[0]) == rest for x, _ in records):
        return None  # the same state
    probe = replace(opts, hysteresis_model="pi")
    fits = {}
    for start in (None, rest):
        try:
            fits[start] = _fit_hysteresis(records, 6, probe, xv, yv, start)[1]
        except ValueError:
            fits[start] = -np.inf
    return rest if fits[rest] > fits[None] else None


def _select_operator_count(
    records: Sequence[tuple[np.ndarray, np.ndarray]],
    opts: IdentifyOptions,
    xv: np.ndarray,
    yv: np.ndarray,
    rest: float | None,
    names: str,
) -> tuple[int, dict[int, tuple[Any, float]], dict[int, float]]:
    """The bimorph paper's Fig. 6 rule (IdentifyOptions.n_operators)."""
    counts = (
        [int(opts.n_operators)]
        if opts.n_operators is not None
        else list(range(1, int(opts.max_operators) + 1))
    )
    y_all = np.concatenate([y for _, y in records])
    fitted: dict[int, tuple[Any, float]] = {}
    errors: dict[int, float] = {}
    for n in counts:
        try:
            model, fit = _fit_hysteresis(records, n, opts, xv, yv, rest)
        except ValueError as exc:
            if fitted:  # too few loading samples for more thresholds: stop the search
                break
            raise IdentificationError(f"{names}: hysteresis fit failed ({exc})") from None
        y_hat = np.concatenate(simulate_records(model, records))
        fitted[n] = (model, fit)
        errors[n] = float(np.mean(np.abs(y_all - y_hat)))
    chosen = max(fitted)
    done = sorted(fitted)
    for i, n in enumerate(done):
        if errors[n] <= (1.0 + opts.operator_rel_tol) * min(errors[m] for m in done[i:]):
            chosen = n
            break
    return chosen, fitted, errors


def identify_hysteresis(
    named_runs: Sequence[tuple[str, RunData]],
    opts: IdentifyOptions,
    creep: Mapping[str, Any] | None = None,
    rest_m: float = 0.0,
    progress: Any = None,
    fixed: Candidate | None = None,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Fit the forward hysteresis model V -> m; returns (params, fit %, details).

    The runs are grouped into records by :func:`hysteresis_records` (consecutive files
    of one recording are joined, separate runs each start from rest) and fitted at once
    (:mod:`piezo_openloop.identify.hysteresis_fit`), each from the start state of
    ``opts.record_start``.  Model class and size: ``opts.hysteresis_model`` "auto" or
    "rate_dependent_pi" choose on held-out data (:mod:`piezo_openloop.identify.selection`,
    the table in ``details["held_out"]``); the other classes take ``opts.n_operators``
    or the bimorph paper's selection (see IdentifyOptions).

    With ``creep`` (creep compensator params, refinement pass) each record's
    displacement is first mapped through the creep compensator about ``rest_m`` (the
    static model's rest displacement, m), which removes the creep the slow runs still
    contain, so the PI model sees the creep-free loop: PI[V] = C[y] when
    y = (a + Gcr)[PI[V]].  A refinement pass keeps the chosen class and size:
    ``fixed`` (a :class:`~piezo_openloop.identify.selection.Candidate`) is fitted as is.
    """
    grouped = hysteresis_records(named_runs)
    records = []
    for _, fs, x, y in grouped:
        if creep is not None:
            comp = creep_compensator_from_params(at_sample_period(creep, 1.0 / fs))
            y = comp.process(y - rest_m) + rest_m
        records.append((x, y))
    rates = {fs for _, fs, _, _ in grouped}
    ts = 1.0 / rates.pop() if len(rates) == 1 else None
    xv, yv = _virgin_curve(records)
    names = ", ".join(n for n, _ in named_runs)
    rest = _record_start(records, opts, xv, yv)
    y_all = np.concatenate([y for _, y in records])
    table: list[dict[str, Any]] = []
    errors: dict[int, float] = {}
    lag: dict[str, float] = {}
    if fixed is not None or opts.hysteresis_model in ("auto", "rate_dependent_pi", "bouc_wen"):
        try:
            if fixed is not None:
                cand = fixed
            else:
                cand, table = select_hysteresis(records, opts, (xv, yv), ts, rest, progress)
            model, fit = fit_candidate(cand, records, opts, (xv, yv), ts or 1.0, rest)
        except ValueError as exc:
            raise IdentificationError(f"{names}: hysteresis fit failed ({exc})") from None
        chosen = cand.n_operators
        if cand.model == "rate_dependent_pi":
            lag = {"delay_samples": cand.delay, "pole": cand.pole}
    else:
        chosen, fitted, errors = _select_operator_count(records, opts, xv, yv, rest, names)
        model, fit = fitted[chosen]
    err = y_all - np.concatenate(simulate_records(model, records))
    details = {
        "runs": [n for n, _ in named_runs],
        "records": len(records),
        "n_operators": chosen,
        "model": model.to_params()["type"],
        "operator_errors": errors if len(errors) > 1 else {},
        "error_range_m": (float(np.min(err)), float(np.max(err))),
        "stroke_m": float(np.ptp(y_all)),
        "record_start": "first sample" if rest is None else f"rest at {rest:g} V",
        "candidate": vars(
            cand if (fixed is not None or table) else Candidate(opts.hysteresis_model, chosen)
        ).copy(),
        **({"held_out": table} if table else {}),
        **({"lag": lag} if lag else {}),
    }
    return model.to_params(), float(fit), details


def linear_static_gain(x: np.ndarray, y: np.ndarray) -> float:
    """Slope (m/V) of the least-squares straight line y = k x + c: the open-loop gain."""
    a = np.column_stack([x, np.ones_like(x)])
    (k, _), *_ = np.linalg.lstsq(a, y, rcond=None)
    return float(k)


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
        rest = float(static_model(params).process(np.zeros(1))[0])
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


# ---------------------------------------------------------------------------- entry
def identify_model(
    runs: Sequence[LabelledRun],
    parts: Iterable[str] = PARTS,
    options: IdentifyOptions | Mapping[str, Any] | None = None,
    progress: Any = None,
) -> IdentifiedModel:
    """Identify the requested compensator models from measured runs (docs/models.md s.1-s.4).

    ``runs``: (part label or None, RunData) pairs; a label (hysteresis, creep, dynamics)
    says what the run is for, an unlabelled run is used for every requested part it can
    inform (rules: :mod:`piezo_openloop.identify.checks`).  ``parts``: which models to
    fit; the others are left out of the result.  ``options``: :class:`IdentifyOptions`
    or a mapping of its fields.  ``progress``: optional callable(str), told each stage
    with the elapsed time (s) as it starts.

    Raises ``IdentificationError`` naming the run and what is missing when the data
    cannot give a requested part; ``ValueError`` for bad arguments.
    """
    opts = IdentifyOptions.from_any(options)
    wanted = [parts] if isinstance(parts, str) else list(parts)
    bad = [p for p in wanted if p not in PARTS]
    if bad or not wanted:
        raise ValueError(f"parts: must be a non-empty subset of {PARTS}, got {wanted!r}")
    ordered = [p for p in PARTS if p in wanted]
    if not runs:
        raise IdentificationError("no runs given: nothing to identify")
    assigned, notes = assign_runs(runs, ordered, opts.min_hold_s)
    started = time.monotonic()

    def stage(text: str) -> None:
        if progress is not None:
            progress(f"[{time.monotonic() - started:7.1f} s] {text}")

    params: dict[str, Any] = {}
    fits: dict[str, float] = {}
    details: dict[str, dict[str, Any]] = {}
    if (
        opts.hysteresis_model == "auto"
        and "hysteresis" in assigned
        and ("creep" in assigned or "dynamics" in assigned)
    ):
        # one forward model, identified as one (docs/models.md s.1); hysteresis records
        # alone have nothing to leak into, and keep the held-out selection below
        from piezo_openloop.identify.joint_workflow import identify_joint

        params, fits, details = identify_joint(assigned, opts, stage)
        if notes:
            details["notes"] = {"items": notes}
        stage("done")
        return IdentifiedModel(params=params, fits=fits, details=details)
    if "hysteresis" in assigned:
        stage(f"hysteresis ({opts.hysteresis_model}) from {len(assigned['hysteresis'])} run(s)")
        # with creep to come, "auto" selects on the creep-compensated runs (_fit_creep_part)
        first = (
            replace(opts, hysteresis_model="pi")
            if opts.hysteresis_model == "auto" and "creep" in assigned
            else opts
        )
        params["hysteresis"], fits["hysteresis"], details["hysteresis"] = identify_hysteresis(
            assigned["hysteresis"], first, progress=stage
        )
        xs = [check_hysteresis_run(r, n)[1:] for n, r in assigned["hysteresis"]]
        params["static_gain_m_per_v"] = linear_static_gain(
            np.concatenate([a for a, _ in xs]), np.concatenate([b for _, b in xs])
        )
    else:
        part = "creep" if "creep" in assigned else "dynamics"
        params["static_gain_m_per_v"] = _step_static_gain(assigned[part], part)
    if not params["static_gain_m_per_v"] > 0:
        raise IdentificationError(
            f"static gain {params['static_gain_m_per_v']:.4g} m/V is not positive: "
            "check the sign of the displacement signal"
        )
    if "creep" in assigned:
        stage("creep (and hysteresis refinement passes)")
        _fit_creep_part(assigned, params, fits, details, opts)
    if "dynamics" in assigned:
        stage("dynamics")
        params["shaper"], fits["dynamics"], details["dynamics"] = identify_dynamics(
            assigned["dynamics"], params, opts
        )
    if notes:
        details["notes"] = {"items": notes}
    stage("done")
    return IdentifiedModel(params=params, fits=fits, details=details)


__all__ = [
    "IdentifiedModel",
    "IdentifyOptions",
    "assign_runs",
    "identify_creep",
    "identify_dynamics",
    "identify_hysteresis",
    "identify_log_creep_controller",
    "identify_model",
    "linear_static_gain",
]
