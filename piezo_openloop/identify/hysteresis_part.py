"""The hysteresis part of the sequential identification (docs/models.md s.2; no ROS
import): records from runs, start state, operator count, the held-out selection, and the
reference frame (docs/models.md s.1 "Reference frame"): the fitted offset is split into
the records' sensor offset (reported) and H's own level, as the joint path does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from piezo_openloop.core.creep import (
    at_sample_period,
    creep_compensator_from_params,
)
from piezo_openloop.core.hysteresis import hysteresis_from_params
from piezo_openloop.identify.checks import (
    IdentificationError,
    check_hysteresis_run,
)
from piezo_openloop.identify.hysteresis_fit import simulate_records
from piezo_openloop.identify.options import IdentifyOptions
from piezo_openloop.identify.selection import (
    RATE_CLASSES,
    Candidate,
    fit_candidate,
    select_hysteresis,
)
from piezo_openloop.io.run_data import RunData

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


def shift_hysteresis(tree: Mapping[str, Any], delta: float) -> dict[str, Any]:
    """Forward hysteresis params whose output is the original's + ``delta`` (m): the
    offset of a PI, modified, shaped or generalized PI (of the static part of a
    rate-dependent PI: its lag has unit DC gain and starts settled), or the constant
    coefficient of a Bouc-Wen output map."""
    import copy

    out = copy.deepcopy(dict(tree))
    if out.get("type") == "rate_dependent_pi":
        out["pi"] = shift_hysteresis(out["pi"], delta)
    elif out.get("type") == "bouc_wen":
        out["coefficients"] = [float(out["coefficients"][0]) + delta, *out["coefficients"][1:]]
    else:
        out["offset"] = float(out.get("offset", 0.0)) + float(delta)
    return out


def rest_frame(
    tree: Mapping[str, Any],
    grouped: Sequence[tuple[list[str], float, np.ndarray, np.ndarray]],
    rest: float | None,
    rest_voltage: float = 0.0,
) -> tuple[dict[str, Any], float, str]:
    """(H in the reference frame, the records' sensor offset m, the frame's name): as
    the joint path (docs/models.md s.1 "Reference frame").  When every record starts at
    rest and their tares (mean reading before the drive moves) agree, the tare is the
    sensor offset and H keeps its fitted level relative to it ("rest-anchored");
    otherwise the offset is H's output at rest, and H(rest) = 0 ("free offset").  H's
    rest is ``rest`` (V), or the first record's first voltage when records start there;
    records that start at ``rest_voltage`` (V) are tared there (as the joint path).
    """
    from piezo_openloop.identify.joint_workflow import TARE_SPREAD_SHARE, _tare

    at_rest = rest
    if at_rest is None and all(float(x[0]) == float(rest_voltage) for _, _, x, _ in grouped):
        at_rest = float(rest_voltage)
    tares = [_tare(x, y, at_rest, 1.0 / fs) for _, fs, x, y in grouped]
    stroke = float(np.ptp(np.concatenate([y for *_, y in grouped]))) or 1.0
    if all(t is not None for t in tares) and (
        max(tares) - min(tares) <= TARE_SPREAD_SHARE * stroke  # type: ignore[type-var]
    ):
        offset, frame = float(np.mean(tares)), "rest-anchored"  # type: ignore[arg-type]
    else:
        model = hysteresis_from_params(tree)
        model.reset()
        at = float(grouped[0][2][0]) if rest is None else float(rest)
        offset, frame = float(np.asarray(model.process(np.array([at])))[0]), "free offset"
    return shift_hysteresis(tree, -offset), offset, frame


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
    a rate-dependent class choose on held-out data
    (:mod:`piezo_openloop.identify.selection`, the table in ``details["held_out"]``); the
    other classes take ``opts.n_operators`` or the bimorph paper's selection (see IdentifyOptions).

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
    searched = ("auto", "rate_dependent_pi", "rate_dependent_modified_pi", "bouc_wen")
    if fixed is not None or opts.hysteresis_model in searched:
        try:
            if fixed is not None:
                cand = fixed
            else:
                cand, table = select_hysteresis(records, opts, (xv, yv), ts, rest, progress)
            model, fit = fit_candidate(cand, records, opts, (xv, yv), ts or 1.0, rest)
        except ValueError as exc:
            raise IdentificationError(f"{names}: hysteresis fit failed ({exc})") from None
        chosen = cand.n_operators
        if cand.model in RATE_CLASSES:
            lag = {"delay_samples": cand.delay, "pole": cand.pole}
    else:
        chosen, fitted, errors = _select_operator_count(records, opts, xv, yv, rest, names)
        model, fit = fitted[chosen]
    err = y_all - np.concatenate(simulate_records(model, records))
    tree, offset, frame = rest_frame(model.to_params(), grouped, rest, opts.rest_voltage_v)
    details = {
        "runs": [n for n, _ in named_runs],
        "records": len(records),
        "n_operators": chosen,
        "model": model.to_params()["type"],
        "operator_errors": errors if len(errors) > 1 else {},
        "error_range_m": (float(np.min(err)), float(np.max(err))),
        "stroke_m": float(np.ptp(y_all)),
        "record_start": "first sample" if rest is None else f"rest at {rest:g} V",
        "sensor_offsets_m": {n: offset for names, *_ in grouped for n in names},
        "frame": frame,
        "candidate": vars(
            cand if (fixed is not None or table) else Candidate(opts.hysteresis_model, chosen)
        ).copy(),
        **({"held_out": table} if table else {}),
        **({"lag": lag} if lag else {}),
    }
    return tree, float(fit), details


def linear_static_gain(x: np.ndarray, y: np.ndarray) -> float:
    """Slope (m/V) of the least-squares straight line y = k x + c: the open-loop gain."""
    a = np.column_stack([x, np.ones_like(x)])
    (k, _), *_ = np.linalg.lstsq(a, y, rcond=None)
    return float(k)
