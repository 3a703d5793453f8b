"""The model-discrepancy workflow: find the disagreement, name the missing effect, add it.

1. Simulate the model on the measured drive voltage (:class:`.predictor.ModelPredictor`)
   and form the residual r = measured - predicted (m).
2. Split the record into training and held-out samples with the events of the drive
   as units (:func:`.events.validation_masks`: leave steps out, a single jump split by
   octaves of time since it, else ``n_blocks`` contiguous blocks); the model runs over
   the whole record, only the loss is split.  Time-dependent (``local``) effects are
   judged with each event unit's mean removed (:meth:`.effects.Record.centred`).
3. For every catalogue effect (:mod:`.effects`) not yet added: fit its augmentation on
   the training samples, then judge it on the held-out ones with an information
   criterion on the *effective* number of samples,

       C = n_eff ln(MSE_after / MSE_before) + p ln(n_eff),  n_eff = n / tau_after,

   tau_after the integrated autocorrelation time of the residual the candidate leaves
   (:func:`.residual.correlation_time`).  A coloured residual is worth few independent
   samples, so an augmentation that only bends a structured model error a little does
   not earn its p parameters, while one that leaves (nearly) white noise does; this is
   BIC (Schwarz 1978) with the sample count a coloured residual supports.  A candidate
   earns its place when C < 0 on the held-out and on the training samples; the one with
   the lowest held-out C is named.
4. Repeat on the augmented model while the residual is not white (Ljung-Box and the
   input cross-correlation test, level ``alpha``) and a candidate earns its place; then
   refit the named effects once in turn with the others fixed.

5. Evidence (:func:`.gates._evidence`, :mod:`.evidence`): each candidate's signature on what
   the best catch-all refit leaves; a physical effect without it earns its place only
   by beating every catch-all, and one that earns its place goes before them.  With
   ``references`` (calibration-like runs the model was not fitted to), a catch-all must
   remove more than ``MODEL_ERROR_MULTIPLE`` x what it removes there, from a residual
   larger than the model's own error on them (:func:`model_error_allowance`,
   :func:`_allow`: the null); one within that error is absorbed
   as a nuisance (in the prediction; neither named nor written to the model) when
   nothing else earns its place.  With references, the time- and rate-dependent
   effects (``beyond_static``) are fitted, judged and signature-tested beyond a refit
   of the static model (:func:`static_refit_basis`, :meth:`.effects.Record.centred`):
   the model's own error on a new signal is mostly such a refit, a lag, a drift after
   steps or a temperature trend is not.  ``saturation`` is named only with its
   signature (a flat measured output beyond the fitted drive limit, on the approach to
   the limit too: :func:`_approach_flatness`).

6. Practical significance (:func:`_gate`): a named effect removes at least the sensor
   noise floor of held-out RMS; a refinement of a part the model has (``hysteresis``,
   ``creep``, ``vibration`` re-fitted) removes at least ``refine_tolerance`` x stroke
   beyond ``static_gain``.  When no single effect earns its place, pairs of the best

This module only orchestrates: the catalogue is :mod:`.effects` (one module per effect),
the chain and the criterion :mod:`.augmented`, the search :mod:`.search`, the gates
:mod:`.gates`, the options :mod:`.options`.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piezo_openloop.diagnose.augmented import (
    AugmentedModel,
    Candidate,
    _fill,
    _public,
    _sel,
    _signals,
    block_masks,
    static_refit_basis,
)
from piezo_openloop.diagnose.disagreement import action, flag_windows, rerun
from piezo_openloop.diagnose.effects import CATALOGUE, STAGES, Record
from piezo_openloop.diagnose.events import validation_masks, where_windows
from piezo_openloop.diagnose.evidence import CATCH_ALL
from piezo_openloop.diagnose.gates import (
    _allow,
    _approach_flatness,
    _catch_all_prediction,
    _evidence,
    _gate,
    _rank,
    _ratio,
)
from piezo_openloop.diagnose.local import event_windows, find_events, window_mask
from piezo_openloop.diagnose.options import DiagnoseOptions
from piezo_openloop.diagnose.predictor import ModelPredictor
from piezo_openloop.diagnose.residual import (
    disagreement_map,
    independence_test,
    noise_floor,
    rms,
    whiteness_test,
)
from piezo_openloop.diagnose.search import (
    _best_pair,
    _candidates,
    _refit,
    _with_time_scale,
    model_error_allowance,
    reference_anchor,
)
from piezo_openloop.identify.model_io import sensor_offset
from piezo_openloop.identify.result import IdentifiedModel
from piezo_openloop.io.run_data import RunData

# the compensator stage that reads each model section diagnose writes
STAGE_OF_SECTION = {
    "hysteresis": "hysteresis_inverse",
    "static_gain_m_per_v": "hysteresis_inverse (bypassed: V = y / static_gain_m_per_v)",
    "creep": "creep_compensator",
    "shaper": "input_shaper",
}
# why an effect written under diagnosed.<name> is not compensated by the chain
# why an effect written under diagnosed.<name> is not compensated by the chain
NOT_COMPENSABLE = {name: eff.not_compensable for name, eff in CATALOGUE.items()}


NUISANCE_SECTION = "none (within the model's own error: not written)"


def compensation(name: str, written_to: str) -> str:
    """The stage that compensates effect ``name`` written to ``written_to``, or
    ``not compensable: <why>``."""
    if written_to == NUISANCE_SECTION:
        return (
            "not compensable: within the model's own error on the reference records "
            "(a refit to this record's path, not written to the model)"
        )
    if written_to in STAGE_OF_SECTION:
        return STAGE_OF_SECTION[written_to]
    return f"not compensable: {NOT_COMPENSABLE.get(name, 'no stage reads it')}"


@dataclass
class Diagnosis:
    """Result of :func:`diagnose`; :func:`piezo_openloop.diagnose.report.report_dict`
    turns it into the JSON report."""

    effects: list[dict[str, Any]]
    time: np.ndarray
    voltage: np.ndarray
    measured: np.ndarray
    predicted_before: np.ndarray
    predicted_after: np.ndarray
    train: np.ndarray
    holdout: np.ndarray
    model_in: dict[str, Any]
    model_out: dict[str, Any]
    sample_rate_hz: float
    iterations: list[list[Candidate]] = field(default_factory=list)
    disagreement_before: dict[str, Any] = field(default_factory=dict)
    disagreement_after: dict[str, Any] = field(default_factory=dict)
    noise_floor_m: float = 0.0
    n_windows: int = 10
    validation: str = "blocks"
    model_error: dict[str, Any] = field(default_factory=dict)
    nuisance: list[dict[str, Any]] = field(default_factory=list)
    disagreement: list[dict[str, Any]] = field(default_factory=list)  # .disagreement
    rerun: dict[str, Any] = field(default_factory=dict)  # .disagreement.rerun
    #: taken off the measured displacement (m; ``measured`` is in the model's frame)
    sensor_offset_m: float = 0.0

    @property
    def unexplained(self) -> list[str]:
        """ "unexplained disagreement at t1-t2 s, N times the rest" for every flagged
        window no named effect explains (:func:`.disagreement.flag_windows`)."""
        return [w["text"] for w in self.disagreement if w["explained_by"] is None]

    @property
    def names(self) -> list[str]:
        return [e["name"] for e in self.effects]

    def _rms(self, y_hat: np.ndarray, mask: np.ndarray) -> float:
        return rms(self.measured - y_hat, mask)

    @property
    def residual_rms_before(self) -> float:
        return self._rms(self.predicted_before, self.train | self.holdout)

    @property
    def residual_rms_after(self) -> float:
        return self._rms(self.predicted_after, self.train | self.holdout)

    @property
    def holdout_rms_before(self) -> float:
        return self._rms(self.predicted_before, self.holdout)

    @property
    def holdout_rms_after(self) -> float:
        return self._rms(self.predicted_after, self.holdout)


def _less_offset(run: RunData, offset_m: float) -> RunData:
    """A copy of ``run`` whose displacement is less ``offset_m`` (m): the model's frame."""
    if not isinstance(run, RunData) or run.displacement is None:
        return run  # _signals names what is wrong
    return dataclasses.replace(run, displacement=run.displacement - offset_m)


def diagnose(
    run: RunData,
    model: Mapping[str, Any] | IdentifiedModel,
    options: DiagnoseOptions | Mapping[str, Any] | None = None,
    references: Sequence[RunData] | None = None,
) -> Diagnosis:
    """Find the effects missing from ``model`` (a model tree as identify writes, or
    the IdentifiedModel identify returns or :func:`read_model` reads: then its sensor
    offset too) that explain ``run`` (measured drive voltage V and displacement m); see
    the module docstring.  ``references``: calibration-like runs of the same actuator
    that the model was not fitted to (the null: what the model's own error looks like).
    The displacement is compared in the model's frame (less ``sensor_offset_m``,
    :class:`DiagnoseOptions`), and so are the predictions returned.  Raises ValueError
    naming the run signal or model part at fault."""
    opts = DiagnoseOptions.from_any(options)
    offset = opts.sensor_offset_m
    if isinstance(model, IdentifiedModel):
        if offset is None:
            offset = sensor_offset(model) or 0.0
        model = model.params
    if offset:
        run = _less_offset(run, float(offset))
        references = [_less_offset(r, float(offset)) for r in references or []] or None
    t, v_raw, y_raw, temp = _signals(run)
    v, v_ok = _fill(v_raw)
    y, y_ok = _fill(y_raw)
    ts = 1.0 / float(run.sample_rate_hz)
    fs = float(run.sample_rate_hz)
    allowance = None
    nominal = dict(model)
    if references:
        held_out, anchor = None, {}
        if opts.anchor:
            nominal, held_out, anchor = reference_anchor(references, model, opts)
        allowance = model_error_allowance(references, model, opts, held_out)
        if anchor:
            allowance["anchor"] = anchor
    predictor = ModelPredictor(nominal, ts)
    events = find_events(v, y, fs)
    train, hold, scheme, units = validation_masks(v, opts.n_blocks, events)
    valid = v_ok & y_ok
    train &= valid
    hold &= valid
    rec = Record(t, v, y, temp, ts, predictor, train, units=units)
    if references:
        rec = dataclasses.replace(rec, nuisance=static_refit_basis(rec))
    stroke = float(np.ptp(y[valid]))
    accepted: dict[str, dict[str, Any]] = {}
    order: list[str] = []
    nuisance: list[str] = []
    contributions: dict[str, np.ndarray] = {}
    scores: dict[str, Candidate] = {}

    def accept(c: Candidate, names: list[str], y_prev: np.ndarray) -> np.ndarray:
        """Take candidate ``c`` into the model (its name appended to ``names``: named
        effects or nuisance refits); the prediction with it."""
        accepted[c.name] = c.params  # type: ignore[assignment]
        names.append(c.name)
        contributions[c.name] = c._y - y_prev  # type: ignore[attr-defined]
        scores[c.name] = c
        return c._y  # type: ignore[attr-defined]

    y_before = AugmentedModel(rec, {}).predict()
    windows = event_windows(y - y_before, events, fs, v)
    if windows:  # the local events' windows: the validation units of a ringing
        rec = dataclasses.replace(rec, event_mask=window_mask(v.size, windows) & valid)
    # the sensor noise from the residual's second differences: the prediction takes the
    # drive's own curvature out (a fast drive would inflate an estimate from y alone)
    floor = noise_floor((y - y_before)[valid])
    y_cur = y_before
    iterations: list[list[Candidate]] = []
    while len(order) < opts.max_effects:
        r = (y - y_cur)[valid]
        white = whiteness_test(r, opts.lags)["p_value"] > opts.alpha
        indep = independence_test(r, v[valid], opts.lags)["p_value"] > opts.alpha
        if white and indep:
            break
        rec = _with_time_scale(rec, accepted)
        tried = _candidates(rec, accepted, opts.effects, y_cur, hold)
        _rank(tried)
        y_catch = _catch_all_prediction(tried, y_cur)
        crit = min([c.criterion_rank for c in tried if c.name in CATCH_ALL], default=np.inf)
        for cand in tried:
            _gate(cand, cand.name, predictor, tried, opts, stroke, floor, allowance is not None)
            _evidence(cand, rec, y_cur, fs, y_catch, crit, train | hold)
            _allow(cand, allowance, stroke)
        iterations.append(tried)
        good = [c for c in tried if c.earns_place]
        if not good and allowance is not None and not nuisance:
            # the model's own error: absorb it (not named) and look again on top of it
            within = [c for c in tried if c.within_model_error]
            if within:
                y_cur = accept(min(within, key=lambda c: c.holdout_rms), nuisance, y_cur)
                continue
        pair = None
        if not good:  # two effects at once may hide each other: look one ahead
            pair = _best_pair(
                rec, accepted, tried, y_cur, hold, opts, predictor, stroke, floor, allowance
            )
        if pair is not None:
            for c in pair[1]:
                y_cur = accept(c, order, y_cur)
            continue
        if not good:
            break
        # a physical effect (its signature in the residual, or no catch-all refit doing as
        # well: _evidence) goes before a catch-all
        physical = [c for c in good if c.name not in CATCH_ALL]  # signature or beats them
        pool = physical or good
        # rank on one effective sample size (the best-fitting candidate's), so that
        # candidates compare by held-out error and parameter count alone
        ref = min(pool, key=_ratio)
        n_ref = ref.n_eff_holdout
        for c in pool:
            ratio = (c.holdout_rms / c.holdout_rms_before) ** 2
            c.criterion_rank = float(n_ref * np.log(ratio) + c.n_params * np.log(n_ref))
        y_cur = accept(min(pool, key=lambda c: c.criterion_rank), order, y_cur)
    if len(accepted) > 1:
        y_cur = _refit(rec, accepted, y)
    y_after = AugmentedModel(rec, accepted).predict()
    model_out = copy.deepcopy(dict(model))
    written: dict[str, str] = {}
    for name in STAGES:
        if name in nuisance:
            # the model's own error on this record, absorbed for the search: fitted to
            # one record's path (a staircase's few levels), it is not a model change
            written[name] = NUISANCE_SECTION
        elif name in accepted:
            written[name] = CATALOGUE[name].write(model_out, _public(accepted[name]), rec)

    def entry(name: str) -> dict[str, Any]:
        return {
            "name": name,
            "score": float(scores[name].score),
            "where": where_windows(t, v, contributions[name], opts.n_windows),
            "parameters": _public(accepted[name]),
            "written_to": written[name],
            "compensated_by": compensation(name, written[name]),
            "criterion_holdout": float(scores[name].criterion_holdout),
            "summary": CATALOGUE[name].summary,
            "evidence": dict(scores[name].evidence),
            "removed_rms_m": scores[name].removed_rms,
            "action": action(name, compensation(name, written[name])),
        }

    effects = [entry(name) for name in order]
    diag = [
        disagreement_map(
            t[valid],
            v[valid],
            yh[valid],
            (y - yh)[valid],
            _sel(temp, valid),
            fs,
            opts.n_windows,
            opts.lags,
        )
        for yh in (y_before, y_after)
    ]
    flagged = flag_windows(t, y, y_before, y_after, valid, opts.n_windows, effects)
    # judged where the named effects were: inside the events' windows when every one is
    # a local event's effect (a ringing after a jump), else the whole held-out record
    local = bool(order) and all(CATALOGUE[n].event_local for n in order)
    scope = hold & rec.event_mask if local and rec.event_mask is not None else hold
    again = rerun(model_out, rec, y_before, y_after, scope, effects, floor)
    again["scope"] = "events" if scope is not hold else "record"
    return Diagnosis(
        effects=effects,
        time=t,
        voltage=v,
        measured=y,
        predicted_before=y_before,
        predicted_after=y_after,
        train=train,
        holdout=hold,
        model_in=copy.deepcopy(dict(model)),
        model_out=model_out,
        sample_rate_hz=fs,
        iterations=iterations,
        disagreement_before=diag[0],
        disagreement_after=diag[1],
        noise_floor_m=floor,
        n_windows=opts.n_windows,
        validation=scheme,
        model_error=allowance or {},
        nuisance=[entry(name) for name in nuisance],
        disagreement=flagged,
        rerun=again,
        sensor_offset_m=float(offset or 0.0),
    )


__all__ = [
    "AugmentedModel",
    "Candidate",
    "DiagnoseOptions",
    "Diagnosis",
    "ModelPredictor",
    "_allow",
    "_approach_flatness",
    "block_masks",
    "diagnose",
    "model_error_allowance",
    "reference_anchor",
    "static_refit_basis",
]
