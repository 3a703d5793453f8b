"""Identification of the whole forward model as one (issue 23; no ROS import).

docs/models.md s.1 "One forward model".  The order:

1. a first static map: a plain PI (10 uniform operators, non-negative weights, the
   records' offsets free) on the hysteresis records alone;
2. the linear part L (dead time, amplifier/sensor lag, one or two modes) on the records
   that excite it (:mod:`piezo_openloop.identify.linear_fit`), driven by that map's
   prediction, so that hysteresis and creep are locally linear there;
3. hysteresis and creep weights together over the records and in the frame that
   :func:`fit_setup` chooses (with or without the dynamics records; the records' tares
   as offsets or free offsets), each regressor through L
   (:mod:`piezo_openloop.identify.joint`), for every candidate class; the class is chosen
   on held-out records (each hysteresis record left out in turn, or the last
   ``holdout_fraction`` of a single one) by the largest error in % of stroke, the error
   that compensation inherits; the plain PI of the simple method (10 uniform operators,
   NNLS) is always a candidate, so the choice is never worse than it on held-out data;
4. the chosen class refitted on all records.

Rate-dependent candidates are tried only where rate dependence can show: records at two
or more rates, or a displacement that lags the voltage reversals by more than L explains.

Units: V, m, s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from piezo_openloop.core.shaping import shaper_from_params
from piezo_openloop.identify.checks import (
    MIN_SAMPLE_RATE_HZ,
    MIN_SAMPLES_PER_PERIOD,
    IdentificationError,
    check_signals,
)
from piezo_openloop.identify.joint import (
    JointCandidate,
    JointProblem,
    JointRecord,
    creep_time_constants,
    fit_joint,
    held_out_error_pct,
    predict,
)
from piezo_openloop.identify.joint_models import forced
from piezo_openloop.identify.linear_fit import LinearDynamics, fit_linear_dynamics
from piezo_openloop.identify.linear_params import linear_to_params
from piezo_openloop.identify.options import AUTO_ZV_REL_SIGMA, IdentifyOptions
from piezo_openloop.identify.selection import data_evidence, reversals
from piezo_openloop.identify.shaper_choice import choose_shaper
from piezo_openloop.io.run_data import RunData

PEER = JointCandidate("pi", 10)  # the simple method's structure, always a candidate
SELECTION_TOL_PCT = 0.02  # percentage points of stroke: the smaller candidate wins ties
LAGS_S = (2e-4, 5e-4, 1e-3, 2e-3, 5e-3)  # rate-dependent lag time constants tried (s)
LAG_SAMPLES = (0, 1, 2, 4)  # without a linear part: lag time constants (samples)
MAX_REL_SIGMA_WN = 0.1
MIN_RSS_RATIO = 1.5
SECOND_MODE_SHARE = 0.05  # a second mode with this share of the gain or more is shaped too
SECOND_MODE_MAX_FS = 0.4  # ... when below this fraction of the sample rate,
SECOND_MODE_MIN_RATIO = 1.5  # ... this many times the first mode or more
SECOND_MODE_MAX_ZETA = 0.06  # ... and lightly damped
TARE_SPREAD_SHARE = 0.005  # tares that agree to this share of the stroke: relaxed starts
TARE_S = 0.2  # at most this long at rest before the drive moves is averaged for a tare (s)


def _records(
    assigned: Mapping[str, Sequence[tuple[str, RunData]]], rest: float | None
) -> list[JointRecord]:
    """Every assigned run once, its play states at rest at ``rest`` (V) before its first
    sample, or (None) demagnetised at its first sample."""
    out: list[JointRecord] = []
    seen: set[int] = set()
    for part, runs in assigned.items():
        for name, run in runs:
            if id(run) in seen:
                continue
            seen.add(id(run))
            _, x, y = check_signals(run, name)
            start = float(x[0]) if rest is None else float(rest)
            ts = 1.0 / float(run.sample_rate_hz)
            out.append(JointRecord(name, x, y, ts, part, start, _tare(x, y, rest, ts)))
    return out


def relaxed_starts(records: Sequence[JointRecord]) -> bool:
    """True when the records' tares agree to ``TARE_SPREAD_SHARE`` of the stroke: each
    record then started from the same relaxed rest, and its tare is the sensor offset.
    Scattered tares (records played one after another on an actuator that was not
    relaxed in between: its remanence differs per record) leave only the free offsets."""
    tares = [r.tare for r in records if r.tare is not None]
    if len(tares) < 2:
        return bool(tares)
    stroke = float(np.ptp(np.concatenate([r.y for r in records]))) or 1.0
    return (max(tares) - min(tares)) <= TARE_SPREAD_SHARE * stroke


def fit_setup(
    records: Sequence[JointRecord],
    dyn: LinearDynamics | None,
    creep: bool,
    taus: np.ndarray,
    fraction: float,
) -> tuple[list[JointRecord], list[np.ndarray] | None, dict[str, Any]]:
    """Which records the weights are fitted on and in which frame, chosen with the simple
    method's structure (``PEER``) by its held-out error from rest (each held-out record's
    offset its tare, as compensation sees it):

    - records: the hysteresis and creep records, or also the dynamics records (the step
      train and the PRBS: more levels for a rate-independent H, but their jumps are the
      plan's fastest inputs, where rate-dependent loops are widest);
    - frame: the records' tares as their offsets with H's level at rest fitted
      ("rest-anchored"), or a free offset per record with H(rest) = 0 ("free offsets").

    (records, the PEER's creep input per record, the table for the details)."""
    rows = []
    best: tuple[float, list[JointRecord], Any] | None = None
    frames = (True, False) if relaxed_starts(records) else (False,)
    with_dyn = [list(records)]
    if any(r.part == "dynamics" for r in records) and any(r.part != "dynamics" for r in records):
        with_dyn.insert(0, [r for r in records if r.part != "dynamics"])
    for recs in with_dyn:
        for anchored in frames:
            use = [replace(r, anchored=anchored) for r in recs]
            try:
                prob = JointProblem(PEER, use, dyn)  # built once: the fit and the folds
                _, u = prob.fit(creep, None, passes=2)
                cc = prob.creep_columns(u, taus) if creep else None
                score = _score(prob, dyn, taus, cc, fraction, anchored=True)
            except ValueError:
                continue
            rows.append({"records": "all" if len(recs) == len(records) else "no dynamics",
                         "frame": "rest-anchored" if anchored else "free offsets",
                         "held_out_from_rest_pct": score})  # fmt: skip
            if best is None or score < best[0]:
                best = (score, use, u)
    if best is None:
        raise IdentificationError("no hysteresis candidate could be fitted")
    chosen = rows[[r["held_out_from_rest_pct"] for r in rows].index(best[0])]
    chosen["chosen"] = True
    return best[1], best[2], {"setups": rows}


def _tare(x: np.ndarray, y: np.ndarray, rest: float | None, ts: float) -> float | None:
    """The mean reading (m) over the leading samples (at most ``TARE_S``) where the drive
    is still at rest (V): the record's sensor offset; None without such samples."""
    if rest is None or not np.isclose(x[0], rest, rtol=0.0, atol=1e-9):
        return None
    n = max(1, round(TARE_S / ts))
    moved = np.flatnonzero(~np.isclose(x[:n], rest, rtol=0.0, atol=1e-9))
    return float(np.mean(y[: moved[0] if moved.size else n]))


def record_start(
    assigned: Mapping[str, Sequence[tuple[str, RunData]]], opts: IdentifyOptions
) -> float | None:
    """The start state of the records (IdentifyOptions.record_start): the rest voltage,
    or None (first sample); "auto": the same when every record starts at the rest
    voltage, else the one whose plain PI (the simple method's) fits the records better
    (in-sample RMS: the start state is a fact of the recording, not a model choice)."""
    rest = float(opts.rest_voltage_v)
    if opts.record_start == "first_sample":
        return None
    if opts.record_start == "rest":
        return rest
    firsts = [float(check_signals(r, n)[1][0]) for runs in assigned.values() for n, r in runs]
    if all(f == rest for f in firsts):
        return rest
    scores = {}
    for start in (None, rest):
        records = _records(assigned, start)
        try:
            fit, _ = fit_joint(PEER, records, None, creep=False)
        except ValueError:
            scores[start] = np.inf
            continue
        res = [r.y - fit.offsets[r.name] - predict(fit, r, None) for r in records]
        scores[start] = float(np.sqrt(np.mean(np.concatenate(res) ** 2)))
    return rest if scores[rest] < scores[None] else None


def candidates(
    records: Sequence[JointRecord], dyn: LinearDynamics | None, max_delay: int = 4
) -> list[JointCandidate]:
    """The candidate classes (module docstring)."""
    out = [JointCandidate("pi", n) for n in (4, 6, 10, 16)]
    out.append(JointCandidate("pi", 10, thresholds="partition"))
    out += [JointCandidate("shaped_pi", n, 6) for n in (4, 8)]
    out.append(JointCandidate("bouc_wen", 0))  # a Duhem-class loop without return-point memory
    out.append(JointCandidate("generalized_pi", 8, 6))  # rising and falling envelopes
    hyst = [r for r in records if r.part == "hysteresis"]
    rates = {round(r.ts, 12) for r in records}
    ev = data_evidence([(r.x, r.y) for r in hyst]) if hyst else {"reversal_lag_samples": 0}
    explained = dyn.group_delay_samples() if dyn is not None else 0.0
    lagged = ev["reversal_lag_samples"] - explained >= 1.0
    periods = {_period_s(r) for r in hyst}
    if len(rates) != 1 or not (lagged or len({round(p, 3) for p in periods if p}) >= 2):
        return out
    if dyn is not None:  # the linear part is known: only a lag the hysteresis adds
        return out + [JointCandidate("rate_dependent_pi", 10, 0, lag) for lag in LAGS_S]
    # no record informs L: the rate-dependent PI carries the dead time and lag itself
    ts = records[0].ts
    for n in (4, 6, 10):
        for d in range(int(max_delay) + 1):
            for m in LAG_SAMPLES:
                if d or m:
                    out.append(JointCandidate("rate_dependent_pi", n, 0, m * ts, d))
    return out


def second_mode(dyn: LinearDynamics, ts: float) -> dict[str, float]:
    """The shaper's second mode (``wn2`` rad/s, ``zeta2``) when L has one that carries at
    least ``SECOND_MODE_SHARE`` of the static gain, lies at ``SECOND_MODE_MIN_RATIO`` times
    the first or more and below ``SECOND_MODE_MAX_FS`` of the sample rate (a ZV factor
    then spans at least one sample), and is lightly damped (zeta <= ``SECOND_MODE_MAX_ZETA``:
    a well-damped second "mode" next to the first is the fit trading against the lag, and
    it would rings out by itself); {} otherwise."""
    if len(dyn.modes) < 2:
        return {}
    share = dyn.mode_shares()[1]
    (wn1, _), (wn2, zeta2) = dyn.modes[0], dyn.modes[1]
    if (
        share < SECOND_MODE_SHARE
        or wn2 < SECOND_MODE_MIN_RATIO * wn1
        or zeta2 > SECOND_MODE_MAX_ZETA
        or wn2 / (2 * np.pi) > SECOND_MODE_MAX_FS / ts
    ):
        return {}
    return {"wn2": float(wn2), "zeta2": float(zeta2)}


def _period_s(rec: JointRecord) -> float:
    """Median time between the voltage reversals of a record (s; 0 with fewer than two)."""
    idx = reversals(rec.x)
    return float(np.median(np.diff(idx)) * rec.ts) if len(idx) >= 2 else 0.0


def shaper_type(option: str, sigmas: Mapping[str, float], zeta: float) -> str:
    """The shaper design for ``option`` (IdentifyOptions.shaper; "auto": zv when the mode
    is known to AUTO_ZV_REL_SIGMA in wn and 20 % in zeta, else zvd)."""
    if option not in ("auto", "predicted"):  # predicted: the joint path's own choice
        return option
    precise = sigmas["rel_wn"] <= AUTO_ZV_REL_SIGMA and sigmas["zeta"] <= 0.2 * zeta
    return "zv" if precise else "zvd"


def _score(
    prob: JointProblem,
    dyn: LinearDynamics | None,
    taus: np.ndarray,
    creep_cols: list[np.ndarray] | None,
    fraction: float,
    anchored: bool = False,
) -> float:
    """Largest held-out error (% of stroke) over the folds: each hysteresis record left out
    in turn, or with one only, its last ``fraction`` (module docstring)."""
    records = prob.records
    hyst = [i for i, r in enumerate(records) if r.part == "hysteresis"]
    worst = 0.0
    if len(hyst) >= 2:
        for i in hyst:
            use = [j for j in range(len(records)) if j != i]
            fit = prob.solve(taus, creep_cols, use=use)
            worst = max(worst, held_out_error_pct(fit, records[i], dyn, anchored))
        return worst
    i = hyst[0] if hyst else 0
    rec = records[i]
    cut = max(20, round((1.0 - fraction) * rec.x.size))
    fit = prob.solve(taus, creep_cols, cut=(i, cut))
    e = rec.y - predict(fit, rec, dyn)
    anchor = rec.tare if anchored and rec.tare is not None else float(np.median(e[cut:]))
    e = e[cut:] - anchor
    return float(100.0 * np.max(np.abs(e)) / (float(np.ptp(rec.y)) or 1.0))


def _dynamics_advice(dyn_recs: Sequence[JointRecord]) -> str:
    """What to do when the dynamics records did not inform L: never ask for a record the
    user already gave."""
    span = max(float(np.ptp(r.x)) for r in dyn_recs) or 1.0
    has_steps = any(np.max(np.abs(np.diff(r.x))) >= 0.2 * span for r in dyn_recs)
    has_prbs = any(np.count_nonzero(np.abs(np.diff(r.x)) > 0) > 0.1 * r.x.size for r in dyn_recs)
    if has_steps and has_prbs:
        return (
            "the step train and the small-signal record were given; check that the sensor "
            "resolves the ringing (its bandwidth above the mode, its noise below the "
            "ringing) and that the drive reached the actuator (no slew limit or guard "
            "smoothing the steps), or identify --parts hysteresis,creep and shape by hand"
        )
    missing = "a small-signal PRBS or chirp" if has_steps else "a fast step train"
    return f"record {missing} (the plan's {'small_signal' if has_steps else 'step_train'}.csv)"


def identify_linear_part(
    records: Sequence[JointRecord], opts: IdentifyOptions, dynamics_names: set[str]
) -> LinearDynamics:
    """Step 1 and 2 of the module docstring (IdentificationError when not informative)."""
    hyst = [r for r in records if r.part == "hysteresis"] or list(records)
    first, _ = fit_joint(PEER, hyst, None, creep=False)
    dyn_recs = [r for r in records if r.name in dynamics_names]
    ts = max(r.ts for r in dyn_recs)
    dyn_recs = [r for r in dyn_recs if r.ts == ts]
    from piezo_openloop.identify.joint_models import _with_rest

    pairs = []
    for r in dyn_recs:
        h = _with_rest(first.hysteresis, r.rest)
        h.reset()
        pairs.append((h.process(r.x), r.y))
    names = ", ".join(r.name for r in dyn_recs)
    if 1.0 / ts < MIN_SAMPLE_RATE_HZ["dynamics"]:
        raise IdentificationError(
            f"{names}: sample rate {1.0 / ts:g} Hz is below the "
            f"{MIN_SAMPLE_RATE_HZ['dynamics']:g} Hz dynamics need; record the planned "
            "small-signal and step-train drives at 1 kHz or more"
        )
    try:
        dyn = fit_linear_dynamics(pairs, ts, max_delay=int(opts.max_delay_samples))
    except ValueError as exc:
        raise IdentificationError(f"{names}: dynamics fit failed ({exc})") from None
    wn, zeta = dyn.modes[0]
    fd = wn * np.sqrt(max(0.0, 1 - zeta * zeta)) / (2 * np.pi)
    if not (dyn.sigmas["rel_wn"] <= MAX_REL_SIGMA_WN and dyn.info["rss_ratio"] >= MIN_RSS_RATIO):
        raise IdentificationError(
            f"{names}: not informative for dynamics (the fitted {fd:.4g} Hz mode lowers the "
            f"residual {dyn.info['rss_ratio']:.3g}x, need >= {MIN_RSS_RATIO:g}x; frequency "
            f"uncertain by {100 * dyn.sigmas['rel_wn']:.3g} %): {_dynamics_advice(dyn_recs)}"
        )
    if 1.0 / ts < MIN_SAMPLES_PER_PERIOD * fd:
        dyn.info["note"] = (
            f"the {fd:.4g} Hz mode has fewer than {MIN_SAMPLES_PER_PERIOD} samples per "
            "period: its shaper relies on its robustness"
        )
    return dyn


def _hold_fit(fit, records, dyn, out: dict[str, Any]) -> float:
    """fit % of the creep after the jump of the creep records (from CREEP_T0_S after it
    to the end, each side less its value there: the hold's shape, which the joint fit
    takes from these records; their level is free), with the measured and the modelled
    drift in ``out``."""
    from piezo_openloop.core.metrics import fit_percent
    from piezo_openloop.identify.joint import (
        CREEP_T0_S,
        _creep_cols,
        _hold_jump,
        _run,
        _scaled_to_measured,
    )

    ys, ms = [], []
    for r in records:
        j = _hold_jump(r) if r.part == "creep" else None
        if j is None:
            continue
        k0 = min(r.x.size - 1, j + max(1, round(CREEP_T0_S / r.ts)))
        u = _scaled_to_measured(r, _run(fit.hysteresis, r), j)  # as the fit saw the hold
        m = u + fit.creep_gains @ _creep_cols(u, fit.creep_taus, r.ts)
        if dyn is not None:
            m = dyn.at(r.ts).apply(m[None, :])[0]
        y, m = r.y[k0:], m[k0:]
        ys.append(y - y[0])
        ms.append(m - m[0])
        out.setdefault("measured_drift_m", float(y[-1] - y[0]))
        out.setdefault("model_drift_m", float(m[-1] - m[0]))
        out.setdefault("hold_s", float((r.x.size - k0) * r.ts))
    if not ys:
        return float("nan")
    return float(fit_percent(np.concatenate(ys), np.concatenate(ms)))


def identify_joint(
    assigned: Mapping[str, Sequence[tuple[str, RunData]]],
    opts: IdentifyOptions,
    stage: Any = None,
) -> tuple[dict[str, Any], dict[str, float], dict[str, dict[str, Any]]]:
    """The whole model as one (module docstring); (params, fits %, details)."""
    say = stage if stage is not None else (lambda _t: None)
    start = record_start(assigned, opts)
    records = _records(assigned, start)
    dyn_names = {n for n, _ in assigned.get("dynamics", [])}
    dyn: LinearDynamics | None = None
    details: dict[str, dict[str, Any]] = {}
    if dyn_names:
        say("linear dynamics (amplifier lag, dead time, modes)")
        dyn = identify_linear_part(records, opts, dyn_names)
        details["dynamics"] = {"runs": sorted(dyn_names), **dyn.to_details()}
    creep = "creep" in assigned
    say("hysteresis and creep weights, jointly, per candidate (held-out records)")
    taus = creep_time_constants(records) if creep else np.zeros(0)
    records, u_ref, setup = fit_setup(records, dyn, creep, taus, float(opts.holdout_fraction))
    rows = []
    problems: dict[JointCandidate, JointProblem] = {}
    cc = None  # the creep columns of u_ref: the same for every candidate, built once
    for cand in forced(candidates(records, dyn, int(opts.max_delay_samples)), opts):
        try:
            prob = JointProblem(cand, records, dyn)
            if creep and cc is None:
                cc = prob.creep_columns(u_ref, taus)
            score = _score(prob, dyn, taus, cc, float(opts.holdout_fraction))
        except ValueError:
            continue
        problems[cand] = prob
        rows.append({"label": cand.label(), "held_out_max_error_pct": score,
                     "n_params": cand.n_params(), "_cand": cand, "chosen": False})  # fmt: skip
    if not rows:
        raise IdentificationError("no hysteresis candidate could be fitted")
    best = min(r["held_out_max_error_pct"] for r in rows)
    ok = [r for r in rows if r["held_out_max_error_pct"] <= best + SELECTION_TOL_PCT]
    pick = min(ok, key=lambda r: (r["n_params"], r["held_out_max_error_pct"]))
    pick["chosen"] = True
    cand = pick["_cand"]
    say(f"refit {cand.label()} on all records")
    fit, _ = problems[cand].fit(creep, u_ref)
    problems.clear()
    for r in rows:
        del r["_cand"]
    params: dict[str, Any] = {"hysteresis": fit.hysteresis.to_params()}
    fits: dict[str, float] = {}
    hyst = [r for r in records if r.part == "hysteresis"] or records
    x_all = np.concatenate([r.x for r in hyst])
    y_all = np.concatenate([r.y - fit.offsets[r.name] for r in hyst])
    a = np.column_stack([x_all, np.ones_like(x_all)])
    (k, _), *_ = np.linalg.lstsq(a, y_all, rcond=None)
    params["static_gain_m_per_v"] = float(k)
    errs = []
    for r in hyst:
        e = r.y - fit.offsets[r.name] - predict(fit, r, dyn)
        errs.append(e)
    err = np.concatenate(errs)
    fits["hysteresis"] = float(
        100 * (1 - np.linalg.norm(err) / np.linalg.norm(y_all - y_all.mean()))
    )
    details["hysteresis"] = {
        "runs": [r.name for r in hyst],
        "model": params["hysteresis"]["type"],
        "n_operators": cand.n_operators,
        "joint": {"candidates": rows, "chosen": cand.label(), **setup},
        "error_range_m": (float(np.min(err)), float(np.max(err))),
        "stroke_m": float(np.ptp(y_all)),
        "record_start": "first sample" if start is None else f"rest at {start:g} V",
        "sensor_offsets_m": dict(fit.offsets),
    }
    if creep:
        params["creep"] = fit.creep_params(records[0].ts)
        details["creep"] = {
            "runs": [n for n, _ in assigned["creep"]],
            "joint": True,
            "time_constants_s": [float(v) for v in fit.creep_taus],
            "weights": [float(v) for v in fit.creep_gains],
        }
        fits["creep"] = _hold_fit(fit, records, dyn, details["creep"])
    if dyn is not None:
        wn, zeta = dyn.modes[0]
        second = second_mode(dyn, records[0].ts)
        if opts.shaper == "predicted":  # by the error it predicts (identify/shaper_choice.py)
            refs = [r.y for r in hyst if r.ts == dyn.sample_period]
            shaper, table = choose_shaper(dyn, {"wn": float(wn), "zeta": float(zeta)},
                                          second, refs)  # fmt: skip
            details["dynamics"]["shaper_choice"] = table
        else:
            kind = shaper_type(opts.shaper, dyn.sigmas, zeta)
            shaper = {"type": kind, "wn": float(wn), "zeta": float(zeta), **second}
        try:
            shaper_from_params(shaper)
        except ValueError as exc:
            raise IdentificationError(f"shaper design failed ({exc})") from None
        params["shaper"] = shaper
        params["linear"] = linear_to_params(dyn)
        details["dynamics"]["sigma_wn"] = float(dyn.sigmas["wn"])
        details["dynamics"]["sigma_zeta"] = float(dyn.sigmas["zeta"])
        details["dynamics"]["excitation"] = "joint linear fit"
        fits["dynamics"] = float(dyn.info["fit_pct"])
    return params, fits, details


__all__ = ["candidates", "identify_joint", "identify_linear_part"]
