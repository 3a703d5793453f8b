"""The search: every candidate fitted and judged, the pair look-ahead, the final refit,
and the model's own error on the reference records (:func:`model_error_allowance`)."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.diagnose.anchor import (
    AnchorRecord,
    anchorable,
    anchored_model,
    fit_anchor,
    leave_one_out,
)
from piezo_openloop.diagnose.augmented import (
    AugmentedModel,
    Candidate,
    _fill,
    _judge,
    _signals,
    static_refit_basis,
)
from piezo_openloop.diagnose.effects import (
    CATALOGUE,
    STAGES,
    Record,
    event_gains,
    fastest_creep_time_constant,
)
from piezo_openloop.diagnose.events import validation_masks
from piezo_openloop.diagnose.evidence import CATCH_ALL
from piezo_openloop.diagnose.gates import SIGNATURE_REQUIRED, _allow, _gate
from piezo_openloop.diagnose.options import DiagnoseOptions
from piezo_openloop.diagnose.predictor import ModelPredictor
from piezo_openloop.diagnose.residual import rms
from piezo_openloop.io.run_data import RunData

PAIR_WIDTH = 3  # candidates paired by the one-effect look-ahead
MIN_EVENT_SAMPLES = 16  # samples of each set inside the event windows to judge there


def reference_anchor(
    references: Sequence[RunData], model: Mapping[str, Any], opts: DiagnoseOptions
) -> tuple[dict[str, Any], list[dict[str, Any]] | None, dict[str, Any]]:
    """(the model anchored on all references, one model per reference anchored on the
    others or None, the anchor's summary) (:mod:`.anchor`).

    Only with two or more references: whether a correction transfers between records is
    tested by leaving one record out, which one record cannot do (its own blocks share
    its path).  The model itself when the model is not a plain PI or leave-one-out keeps
    no correction."""
    if len(references) < 2 or not anchorable(model):
        return dict(model), None, {}
    records = []
    for ref in references:
        _, v_raw, y_raw, _ = _signals(ref)
        v, v_ok = _fill(v_raw)
        y, y_ok = _fill(y_raw)
        train, hold, *_ = validation_masks(v, opts.n_blocks)
        records.append(
            AnchorRecord(v, y, v_ok & y_ok, train, hold, 1.0 / float(ref.sample_rate_hz))
        )
    anchor = fit_anchor(model, records)
    if anchor is None or anchor.is_zero:
        return dict(model), None, anchor.summary() if anchor else {}
    return anchored_model(model, anchor), leave_one_out(model, records, anchor), anchor.summary()


def model_error_allowance(
    references: Sequence[RunData],
    model: Mapping[str, Any],
    opts: DiagnoseOptions,
    held_out_models: Sequence[Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """The model's own error on calibration-like records it was not fitted to.

    For each reference run: the nominal model's held-out residual RMS, and the held-out
    RMS each catch-all refit (:data:`.evidence.CATCH_ALL`) removes there, both as a
    fraction of that run's stroke.  With ``held_out_models`` (one per reference: the
    model anchored on the other references, :func:`reference_anchor`), that model is the
    nominal of its reference: reference i is then to its model what the measured run is
    to the model anchored on all of them.  Returns {"records", "holdout_rms_fraction",
    "removed_fraction": {name: largest fraction over the records}}.
    """
    removed: dict[str, float] = {name: 0.0 for name in CATCH_ALL}
    rows = []
    for i, ref in enumerate(references):
        t, v_raw, y_raw, temp = _signals(ref)
        v, v_ok = _fill(v_raw)
        y, y_ok = _fill(y_raw)
        own = model if held_out_models is None else held_out_models[i]
        predictor = ModelPredictor(own, 1.0 / float(ref.sample_rate_hz))
        train, hold, _, units = validation_masks(v, opts.n_blocks)
        valid = v_ok & y_ok
        rec = Record(t, v, y, temp, predictor.sample_period, predictor, train & valid, units=units)
        rec = dataclasses.replace(rec, nuisance=static_refit_basis(rec))
        stroke = float(np.ptp(y[valid]))
        y0 = AugmentedModel(rec, {}).predict()
        names = [n for n in CATCH_ALL if n in opts.effects]
        for c in _candidates(rec, {}, names, y0, hold & valid):
            if c.params is not None and stroke > 0:
                removed[c.name] = max(removed[c.name], c.removed_rms / stroke)
        rows.append(rms(y - y0, hold & valid) / stroke if stroke > 0 else 0.0)
    return {
        "records": len(rows),
        "holdout_rms_fraction": float(max(rows)) if rows else 0.0,
        "removed_fraction": removed,
    }


def _candidates(
    rec: Record,
    accepted: Mapping[str, Mapping[str, Any]],
    names: tuple[str, ...] | list[str],
    y_cur: np.ndarray,
    hold: np.ndarray,
) -> list[Candidate]:
    """Every effect in ``names`` not yet accepted, fitted on the augmented model and
    judged against the current prediction ``y_cur`` (m)."""
    aug = AugmentedModel(rec, accepted)
    inputs, _ = aug.stage_inputs()
    tried: list[Candidate] = []
    for name in names:
        if name in accepted:
            continue
        eff = CATALOGUE[name]
        reason = eff.available(rec)
        if reason:
            tried.append(Candidate(name, None, note=reason))
            continue
        tail = aug.tail(name)
        project = bool(eff.beyond_static and rec.nuisance is not None)
        train, hold_e = _event_masks(rec, eff, hold)
        gain = train is not rec.train  # inside the events' windows: its size per event free
        rec_e = dataclasses.replace(
            rec, local=eff.local, project=project, train=train, event_gain=gain
        )
        rec_f = dataclasses.replace(
            rec, local=eff.fit_local, project=project, train=train, event_gain=gain
        )
        try:
            with np.errstate(all="ignore"):
                params = eff.fit(inputs[name], tail, rec_f)
                y_new = tail(eff.apply(inputs[name], params, rec)) if params else None
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            tried.append(Candidate(name, None, note=f"fit failed: {exc}"))
            continue
        if params is None or y_new is None or not np.all(np.isfinite(y_new)):
            tried.append(Candidate(name, None, note="no fit"))
            continue
        n_params = eff.n_params(params)
        if gain:
            y_new, n_gains = event_gains(rec_f, y_cur, y_new)
            n_params += n_gains
        cand = Candidate(name, params)
        _judge(cand, rec.y, y_cur, y_new, train, hold_e, n_params, rec_e)
        # judged on a shape (within event units, or beyond the static refit): its size
        # is its contribution (_gate)
        cand.local = bool((rec_e.local and rec_e.units is not None) or project)
        cand.size_rms = rms(y_new - y_cur, hold_e)
        cand._y = y_new  # type: ignore[attr-defined]
        tried.append(cand)
    return tried


def _event_masks(rec: Record, eff: Any, hold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(train, held-out) masks of effect ``eff``: for an ``event_local`` effect on a
    record with event windows (:mod:`.local`), only the samples inside them (the event
    is the validation unit), when both sets keep ``MIN_EVENT_SAMPLES``; else as given."""
    m = rec.event_mask if getattr(eff, "event_local", False) else None
    if m is None:
        return rec.train, hold
    train, hold_e = rec.train & m, hold & m
    if min(int(train.sum()), int(hold_e.sum())) < MIN_EVENT_SAMPLES:
        return rec.train, hold
    return train, hold_e


def _best_pair(
    rec: Record,
    accepted: Mapping[str, Mapping[str, Any]],
    tried: list[Candidate],
    y_cur: np.ndarray,
    hold: np.ndarray,
    opts: DiagnoseOptions,
    predictor: ModelPredictor,
    stroke: float,
    floor: float,
    allowance: dict[str, Any] | None = None,
) -> tuple[float, tuple[Candidate, Candidate]] | None:
    """Look one effect ahead: the best pair of effects, with its held-out criterion.

    Two effects present at once leave, after either alone, a residual so coloured that
    its effective sample size cannot support any single candidate.  The ``PAIR_WIDTH``
    candidates that explain most of the held-out residual are paired (the second
    fitted on top of the first); a pair earns its place when the pair, with both
    parameter counts, passes the criterion and each member passes :func:`_gate` on its
    own step.  Returns (criterion, pair) of the lowest held-out criterion, or None.
    """
    top = sorted(
        (c for c in tried if c.params is not None and c.score > 0 and _pairable(c)),
        key=lambda c: -c.score,
    )[:PAIR_WIDTH]
    best: tuple[float, tuple[Candidate, Candidate]] | None = None
    for first in top:
        others = [c.name for c in top if c is not first]
        rec2 = _with_time_scale(rec, {**accepted, first.name: first.params})
        seconds = _candidates(rec2, {**accepted, first.name: first.params}, others, first._y, hold)  # type: ignore[attr-defined]
        for second in seconds:
            if second.params is None or second.name in SIGNATURE_REQUIRED:
                continue  # (a second's signature is not tested: not one that needs it)
            joint = Candidate(second.name, second.params)
            _judge(
                joint, rec.y, y_cur, second._y, rec.train, hold, first.n_params + second.n_params
            )  # type: ignore[attr-defined]
            if not joint.earns_place:
                continue
            _gate(second, second.name, predictor, seconds, opts, stroke, floor)
            _allow(second, allowance, stroke)
            step1 = copy.copy(first)
            step1.earns_place = True
            _gate(step1, first.name, predictor, tried, opts, stroke, floor)
            if not (second.earns_place and step1.earns_place):
                continue
            if best is None or joint.criterion_holdout < best[0]:
                best = (joint.criterion_holdout, (first, second))
    return best


def _pairable(c: Candidate) -> bool:
    """Whether a candidate may start a pair: not one within the model's own error on the
    reference records (:func:`_allow`), and, for an effect named only with its signature
    (``SIGNATURE_REQUIRED``), one whose signature is in the residual."""
    if c.within_model_error or (c.evidence.get("present") is False and c.name in CATCH_ALL):
        return False
    return c.name not in SIGNATURE_REQUIRED or bool(c.evidence.get("present"))


def _with_time_scale(rec: Record, accepted: Mapping[str, Mapping[str, Any]]) -> Record:
    """``rec`` with the fastest creep time constant the model and ``accepted`` allow."""
    fast = fastest_creep_time_constant(rec.predictor.params, accepted, rec.sample_period)
    return dataclasses.replace(rec, fast_time_constant_s=fast)


def _refit(rec: Record, accepted: dict[str, dict[str, Any]], y: np.ndarray) -> np.ndarray:
    """Refit each named effect once, in chain order, with the others fixed; a refit is
    kept only if it lowers the training error."""

    def sse(y_hat: np.ndarray) -> float:
        e = (y - y_hat)[rec.train]
        return float(e @ e)

    current = AugmentedModel(rec, accepted).predict()
    for name in [s for s in STAGES if s in accepted]:
        rec = _with_time_scale(rec, {k: v for k, v in accepted.items() if k != name})
        aug = AugmentedModel(rec, accepted)
        inputs, _ = aug.stage_inputs()
        eff = CATALOGUE[name]
        try:
            with np.errstate(all="ignore"):
                params = eff.fit(
                    inputs[name],
                    aug.tail(name),
                    dataclasses.replace(
                        rec,
                        local=eff.fit_local,
                        project=bool(eff.beyond_static and rec.nuisance is not None),
                        train=_event_masks(rec, eff, rec.train)[0],
                    ),
                )
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            continue
        if not params:
            continue
        trial = AugmentedModel(rec, {**accepted, name: params}).predict()
        if np.all(np.isfinite(trial)) and sse(trial) < sse(current):
            accepted[name] = params
            current = trial
    return current
