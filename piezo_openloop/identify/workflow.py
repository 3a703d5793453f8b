"""Offline identification of the compensator models from measured runs (no ROS import).

MODELS.md s.1: each compensator is designed for the system to its right, so the parts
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

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from piezo_openloop.core.creep import (
    LinearCreepCompensator,
    LogCreepKernel,
    creep_compensator_from_params,
    creep_model_from_params,
    identify_linear_creep,
    identify_log_creep,
)
from piezo_openloop.core.dynamics import identify_second_order
from piezo_openloop.core.hysteresis import (
    hysteresis_from_params,
    identify_modified_pi,
    identify_pi,
    partition_thresholds,
    uniform_thresholds,
)
from piezo_openloop.core.metrics import creep_drift, overshoot_percent
from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.identify.checks import (
    MIN_SAMPLES_PER_PERIOD,
    PARTS,
    IdentificationError,
    StepInfo,
    check_creep_run,
    check_dynamics_run,
    check_hysteresis_run,
    check_signals,
    classify_run,
    run_name,
)
from piezo_openloop.identify.options import IdentifyOptions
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
    fits: fit % (MODELS.md s.6) per identified part: hysteresis, creep, dynamics.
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
        pi = h.get("pi", h)
        out.append(f"model {h['type']}, {len(pi['thresholds'])} operators")
        if "operator_errors" in d:
            errs = ", ".join(f"{n}: {e * 1e6:.3g}" for n, e in d["operator_errors"].items())
            out.append(f"mean |error| (um) per operator count: {errs}")
        if "error_range_m" in d:
            lo, hi = d["error_range_m"]
            out.append(f"model error {lo * 1e6:.3g} .. {hi * 1e6:.3g} um")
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
        if "measured_drift_m" in d:
            out.append(
                f"measured drift {d['measured_drift_m'] * 1e6:.4g} um over {d['hold_s']:.4g} s hold"
            )
    elif part == "dynamics":
        s = params["shaper"]
        out.append(
            f"mode {s['wn'] / (2 * np.pi):.5g} Hz (wn {s['wn']:.5g} rad/s), zeta "
            f"{s['zeta']:.4g}; shaper {s['type']}"
        )
        if "gain" in d:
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
def _virgin_curve(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples where x reaches a new maximum: the initial loading curve of a PI model.

    By the wiping-out property a PI output returns to its initial loading curve whenever
    the input exceeds its past maximum, so with growing amplitudes (30/60/90 V) the
    whole loading curve up to the largest peak is recovered, not just the first rise.
    """
    prev_max = np.maximum.accumulate(np.concatenate([[-np.inf], x[:-1]]))
    new = x > prev_max
    return x[new], y[new]


def _fit_hysteresis(
    x: np.ndarray, y: np.ndarray, n: int, opts: IdentifyOptions, xv: np.ndarray, yv: np.ndarray
) -> tuple[Any, float]:
    x0 = float(x[0])
    if opts.threshold_method == "partition":
        r = partition_thresholds(xv, yv, n)
    else:
        r = uniform_thresholds(float(np.max(np.abs(x - x0))), n)
    if opts.asymmetric:
        return identify_modified_pi(x, y, r, n_dead_zones=opts.n_dead_zones, initial_state=x0)
    return identify_pi(x, y, r, initial_state=x0)


def identify_hysteresis(
    named_runs: Sequence[tuple[str, RunData]],
    opts: IdentifyOptions,
    creep: Mapping[str, Any] | None = None,
    rest_m: float = 0.0,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Fit the forward hysteresis model V -> m; returns (params, fit %, details).

    The runs are checked and joined in the order given, as one record: they are taken to
    be recorded one after the other on the same actuator (the model's hysteresis and
    creep states carry from one into the next; each should start where the previous
    ended, e.g. at 0 V).  The model starts from the demagnetised state at the first
    voltage sample.  Operator
    count: ``opts.n_operators`` or the bimorph paper's selection (see IdentifyOptions).

    With ``creep`` (creep compensator params, refinement pass) each run's displacement
    is first mapped through the creep compensator about ``rest_m`` (the static model's
    rest displacement, m), which removes the creep the slow runs still contain, so the
    PI model sees the creep-free loop: PI[V] = C[y] when y = (a + Gcr)[PI[V]].
    """
    xs, ys = [], []
    for name, run in named_runs:
        _, x, y = check_hysteresis_run(run, name)
        xs.append(x)
        ys.append(y)
    rates = {float(run.sample_rate_hz) for _, run in named_runs}
    if creep is not None and len(rates) == 1:  # one consecutive record
        comp = creep_compensator_from_params(at_sample_period(creep, 1.0 / rates.pop()))
        ys = [comp.process(np.concatenate(ys) - rest_m) + rest_m]
    elif creep is not None:  # different rates: each run from rest
        ys = [
            creep_compensator_from_params(
                at_sample_period(creep, 1.0 / float(run.sample_rate_hz))
            ).process(y - rest_m)
            + rest_m
            for (_, run), y in zip(named_runs, ys, strict=True)
        ]
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    xv, yv = _virgin_curve(x, y)
    names = ", ".join(n for n, _ in named_runs)
    counts = (
        [int(opts.n_operators)]
        if opts.n_operators is not None
        else list(range(1, int(opts.max_operators) + 1))
    )
    fitted: dict[int, tuple[Any, float]] = {}
    errors: dict[int, float] = {}
    for n in counts:
        try:
            model, fit = _fit_hysteresis(x, y, n, opts, xv, yv)
        except ValueError as exc:
            if fitted:  # too few loading samples for more thresholds: stop the search
                break
            raise IdentificationError(f"{names}: hysteresis fit failed ({exc})") from None
        y_hat = model.process(x)
        model.reset()
        fitted[n] = (model, fit)
        errors[n] = float(np.mean(np.abs(y - y_hat)))
    chosen = max(fitted)
    done = sorted(fitted)
    for i, n in enumerate(done):
        if errors[n] <= (1.0 + opts.operator_rel_tol) * min(errors[m] for m in done[i:]):
            chosen = n
            break
    model, fit = fitted[chosen]
    err = y - model.process(x)
    model.reset()
    details = {
        "runs": [n for n, _ in named_runs],
        "n_operators": chosen,
        "operator_errors": errors if len(errors) > 1 else {},
        "error_range_m": (float(np.min(err)), float(np.max(err))),
        "stroke_m": float(np.ptp(y)),
    }
    return model.to_params(), float(fit), details


def linear_static_gain(x: np.ndarray, y: np.ndarray) -> float:
    """Slope (m/V) of the least-squares straight line y = k x + c: the open-loop gain."""
    a = np.column_stack([x, np.ones_like(x)])
    (k, _), *_ = np.linalg.lstsq(a, y, rcond=None)
    return float(k)


def _static_model(params: Mapping[str, Any]):
    """Static model x (V) -> predicted displacement (m), a fresh block from params."""
    if "hysteresis" in params:
        return hysteresis_from_params(params["hysteresis"])
    k = float(params["static_gain_m_per_v"])

    class _Line:
        def process(self, v: np.ndarray) -> np.ndarray:
            return k * np.asarray(v, dtype=float)

    return _Line()


def at_sample_period(tree: Mapping[str, Any], sample_period: float) -> dict[str, Any]:
    """Copy of a model params tree with every ``sample_period`` key set to ``sample_period``.

    The models are continuous-time (time constants, t0 in s); the sample period stored
    with them is the identification run's and is replaced by the running rate (s).
    """
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out[key] = at_sample_period(value, sample_period)
        elif key == "sample_period":
            out[key] = float(sample_period)
        else:
            out[key] = value
    return out


def creep_model_output(creep: Mapping[str, Any], u: np.ndarray, sample_period: float) -> np.ndarray:
    """Displacement (m) the creep model y = (a + Gcr) u predicts for u (m), from rest.

    ``creep`` is a ``type: linear`` creep compensator params tree (``static_gain`` a,
    ``gcr`` the drift model), run at ``sample_period`` (s).
    """
    gcr = creep_model_from_params(at_sample_period(creep["gcr"], sample_period))
    return float(creep["static_gain"]) * u + gcr.process(u)


# ---------------------------------------------------------------------------- creep
def identify_creep(
    named_runs: Sequence[tuple[str, RunData]],
    params: Mapping[str, Any],
    opts: IdentifyOptions,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Fit the creep model of (hysteresis inverse + actuator); returns (params, fit %, details).

    Uses the run with the longest hold.  Input u = static model of the applied voltage
    (m), output y = measured displacement (m), both relative to their rest values before
    the step; the ``creep_skip_s`` after the step are left out of the fit.
    """
    checked = [
        (name, run, *check_creep_run(run, name, opts.min_hold_s)) for name, run in named_runs
    ]
    name, run, t, x, y, step = max(checked, key=lambda c: c[5].hold_s)
    ts = 1.0 / float(run.sample_rate_hz)
    u = _static_model(params).process(x)
    k = step.index
    u_rel = u - float(np.mean(u[:k]))
    y_rel = y - float(np.mean(y[:k]))
    du = float(np.mean(u_rel[k:]))
    if du == 0:
        raise IdentificationError(f"{name}: the step does not change the modelled displacement")
    try:
        if opts.creep_form == "linear":
            model, fit = identify_linear_creep(
                t,
                u_rel,
                y_rel,
                n_elements=int(opts.creep_elements),
                fit_from=step.t_step + max(opts.creep_skip_s, 1.5 * ts),
                fit_offset=False,
            )
            summary = {"dc_gain": float(model.dc_gain())}
        else:
            d0, lam, fit = identify_log_creep(t, y_rel, step.t_step, subtract_baseline=False)
            model = LogCreepKernel(d0 / du, lam, ts)
            summary = {"gain": float(d0 / du), "lam": float(lam)}
        out = LinearCreepCompensator.from_model(model).to_params()
    except ValueError as exc:
        raise IdentificationError(f"{name}: creep fit failed ({exc})") from None
    drift = creep_drift(t, y, step.t_step, t0=max(0.05, ts))
    details = {
        "runs": [name],
        **summary,
        "measured_drift_m": float(drift),
        "hold_s": step.hold_s,
    }
    return out, float(fit), details


# ---------------------------------------------------------------------------- dynamics
def identify_dynamics(
    named_runs: Sequence[tuple[str, RunData]],
    params: Mapping[str, Any],
    opts: IdentifyOptions,
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Fit the lightly damped mode and design the shaper; returns (params, fit %, details).

    Uses the run with the highest sample rate.  Input = displacement predicted by the
    static (and, if identified, creep) model for the applied voltage; window from up to
    10 % of ``dynamics_window_s`` before the step to ``dynamics_window_s`` after it.
    """
    checked = [(name, run, *check_dynamics_run(run, name)) for name, run in named_runs]
    name, run, t, x, y, step = max(checked, key=lambda c: c[1].sample_rate_hz)
    ts = 1.0 / float(run.sample_rate_hz)
    u = _static_model(params).process(x)
    if "creep" in params:
        u = creep_model_output(params["creep"], u - u[0], ts) + u[0]
    t_lo = step.t_step - 0.1 * opts.dynamics_window_s
    sel = (t >= t_lo) & (t <= step.t_step + opts.dynamics_window_s)
    try:
        model, fit = identify_second_order(t[sel], u[sel], y[sel])
    except ValueError as exc:
        raise IdentificationError(f"{name}: second-order fit failed ({exc})") from None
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
    shaper = {"type": opts.shaper, "wn": float(model.wn), "zeta": float(model.zeta)}
    try:
        shaper_from_params(shaper)
    except ValueError as exc:
        raise IdentificationError(f"{name}: shaper design failed ({exc})") from None
    details = {
        "runs": [name],
        "gain": float(model.gain),
        "overshoot_pct": _overshoot(t[sel], y[sel], step),
    }
    return shaper, float(fit), details


def _overshoot(t: np.ndarray, y: np.ndarray, step: StepInfo) -> float:
    try:
        return overshoot_percent(t, y, step.t_step)
    except ValueError:
        return float("nan")


def _step_static_gain(named_runs: Iterable[tuple[str, RunData]], part: str) -> float:
    """Displacement change per volt of a step (m/V): the fallback static gain."""
    for name, run in named_runs:
        checker = check_creep_run if part == "creep" else check_dynamics_run
        args = (run, name, 0.0) if part == "creep" else (run, name)
        t, _, y, step = checker(*args)
        k = step.index
        after = t >= step.t_step + min(0.05, 0.5 * step.hold_s)
        return float((np.mean(y[after][:50]) - np.mean(y[:k])) / step.size)
    raise IdentificationError(f"no run for {part}")  # pragma: no cover - checked before


# ---------------------------------------------------------------------------- entry
def identify_model(
    runs: Sequence[LabelledRun],
    parts: Iterable[str] = PARTS,
    options: IdentifyOptions | Mapping[str, Any] | None = None,
) -> IdentifiedModel:
    """Identify the requested compensator models from measured runs (MODELS.md s.1-s.4).

    ``runs``: (part label or None, RunData) pairs; a label (hysteresis, creep, dynamics)
    says what the run is for, an unlabelled run is used for every requested part it can
    inform (rules: :mod:`piezo_openloop.identify.checks`).  ``parts``: which models to
    fit; the others are left out of the result.  ``options``: :class:`IdentifyOptions`
    or a mapping of its fields.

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
    params: dict[str, Any] = {}
    fits: dict[str, float] = {}
    details: dict[str, dict[str, Any]] = {}
    if "hysteresis" in assigned:
        params["hysteresis"], fits["hysteresis"], details["hysteresis"] = identify_hysteresis(
            assigned["hysteresis"], opts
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
        params["creep"], fits["creep"], details["creep"] = identify_creep(
            assigned["creep"], params, opts
        )
        if "hysteresis" in assigned:
            for _ in range(int(opts.refine_passes)):
                fixed = replace(opts, n_operators=details["hysteresis"]["n_operators"])
                rest = float(_static_model(params).process(np.zeros(1))[0])
                params["hysteresis"], fits["hysteresis"], details["hysteresis"] = (
                    identify_hysteresis(assigned["hysteresis"], fixed, params["creep"], rest)
                )
                params["creep"], fits["creep"], details["creep"] = identify_creep(
                    assigned["creep"], params, opts
                )
            details["hysteresis"]["refine_passes"] = int(opts.refine_passes)
    if "dynamics" in assigned:
        params["shaper"], fits["dynamics"], details["dynamics"] = identify_dynamics(
            assigned["dynamics"], params, opts
        )
    if notes:
        details["notes"] = {"items": notes}
    return IdentifiedModel(params=params, fits=fits, details=details)


__all__ = [
    "IdentifiedModel",
    "IdentifyOptions",
    "assign_runs",
    "at_sample_period",
    "creep_model_output",
    "identify_creep",
    "identify_dynamics",
    "identify_hysteresis",
    "identify_model",
    "linear_static_gain",
]
