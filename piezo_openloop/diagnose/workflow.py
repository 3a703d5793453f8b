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

5. Evidence (:func:`_evidence`, :mod:`.evidence`): each candidate's signature on what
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
   candidates are tried (:func:`_best_pair`), for two effects that hide each other.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from piezo_openloop.diagnose.anchor import (
    AnchorRecord,
    anchorable,
    anchored_model,
    fit_anchor,
    leave_one_out,
)
from piezo_openloop.diagnose.effects import (
    CATALOGUE,
    EFFECT_NAMES,
    STAGES,
    Record,
    fastest_creep_time_constant,
)
from piezo_openloop.diagnose.events import validation_masks, where_windows
from piezo_openloop.diagnose.evidence import (
    CATCH_ALL,
    FLAT_RATIO,
    correlation_signature,
    saturation_signature,
    signature,
)
from piezo_openloop.diagnose.predictor import ModelPredictor
from piezo_openloop.diagnose.residual import (
    correlation_time,
    disagreement_map,
    independence_test,
    noise_floor,
    rms,
    whiteness_test,
    window_edges,
)
from piezo_openloop.io.run_data import RunData

PAIR_WIDTH = 3  # candidates paired by the one-effect look-ahead
# a catch-all refit is named only when it removes more than this many times the held-out
# RMS (as a fraction of stroke) that it also removes on the reference records: the
# model's own error varies from record to record (a factor 1.5 in RMS, 2.25 in power)
MODEL_ERROR_MULTIPLE = 1.5
# signatures tested beyond the static refit when the record has a nuisance basis
PROJECTED_SIGNATURES = {
    "rate_dependence": "lag against the input rate, beyond a static refit",
    "time_delay": "lag against the input rate, beyond a static refit",
    "thermal_drift": "correlation with the temperature term, beyond a static refit",
}
# effects named only with their signature (no "beats every catch-all" route): a clip is
# a change of the static map, which a catch-all's criterion cannot tell from one
SIGNATURE_REQUIRED = ("saturation",)
# the compensator stage that reads each model section diagnose writes
STAGE_OF_SECTION = {
    "hysteresis": "hysteresis_inverse",
    "static_gain_m_per_v": "hysteresis_inverse (bypassed: V = y / static_gain_m_per_v)",
    "creep": "creep_compensator",
    "shaper": "input_shaper",
}
# why an effect written under diagnosed.<name> is not compensated by the chain
NOT_COMPENSABLE = {
    "thermal_drift": "no stage reads a temperature",
    "time_delay": "a feedforward chain cannot undo a delay without preview of the reference",
    "saturation": "the chain cannot drive beyond the amplifier's limits",
    "hysteresis": "the corrected loading curve is not monotone (or its initial state not "
    "admissible), so the inverse stage cannot run it; its play weights are determined only "
    "along the record's path (a staircase: its few levels), and a monotone PI re-identified "
    "from it tracked worse (bimorph staircase: 2.8 -> 21 um RMS), so it is not written",
    "rate_dependence": "the inverse runs a rate-dependent model only over a plain PI",
    "hysteresis_asymmetry": "the corrected dead-zone map is not monotone, so it has no inverse",
    "creep": "the model's creep section is not a Kelvin-Voigt linear creep",
    "vibration": "the fitted mode gives no valid shaper",
}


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


@dataclass(frozen=True)
class DiagnoseOptions:
    """How to split, test and search.

    n_blocks: contiguous blocks of the record; the odd ones (1, 3, ...) are held out.
    n_windows: windows of the per-window report.
    max_effects: most effects named.
    lags: lags of the whiteness and independence tests.
    alpha: level of those tests (residual white when both p-values exceed it).
    effects: catalogue entries to consider (default all).
    refine_tolerance: a *refinement* (an effect whose stage the model already has:
        ``hysteresis`` or ``static_gain`` on a model with a hysteresis, ``creep`` with a
        creep model, ``vibration`` with a mode; without reference records) is named
        only when the held-out RMS it removes, sqrt(MSE_before - MSE_after), is at
        least this fraction of the stroke (peak to
        peak of the measured displacement): re-identification error of a part the
        model has is not a missing effect.  0.5 % is a third of the PI model class's
        published accuracy (about +-1.5 % of stroke, docs/models.md s.2).
    noise_multiple: every named effect removes at least this many sensor noise floors
        (:func:`.residual.noise_floor`) of held-out RMS.
    anchor: with two or more reference records, start from the model anchored on them
        (:func:`reference_anchor`, :mod:`.anchor`) and measure the model's own error on
        each reference with the model anchored on the others.  Off by default: on the
        foreign plants it did not raise the hit rates (seed 17: static gain 4 -> 2,
        null 24 -> 23, rate dependence 13 -> 17 of 30; ``diagnosis_matrix --anchor``).
    """

    n_blocks: int = 8
    n_windows: int = 10
    max_effects: int = 4
    lags: int = 20
    alpha: float = 0.01
    effects: tuple[str, ...] = EFFECT_NAMES
    refine_tolerance: float = 0.005
    noise_multiple: float = 1.0
    anchor: bool = False

    def __post_init__(self) -> None:
        for name, low in (("n_blocks", 2), ("n_windows", 1), ("max_effects", 0), ("lags", 1)):
            val = getattr(self, name)
            if isinstance(val, bool) or int(val) != val or val < low:
                raise ValueError(f"{name}: must be an integer >= {low}, got {val!r}")
        for name in ("refine_tolerance", "noise_multiple"):
            val = getattr(self, name)
            if isinstance(val, bool) or not (np.isfinite(val) and val >= 0):
                raise ValueError(f"{name}: must be a number >= 0, got {val!r}")
        if not isinstance(self.anchor, bool):
            raise ValueError(f"anchor: must be true or false, got {self.anchor!r}")
        if not 0 < self.alpha < 1:
            raise ValueError(f"alpha: must be in (0, 1), got {self.alpha!r}")
        bad = [e for e in self.effects if e not in CATALOGUE]
        if bad:
            raise ValueError(f"effects: unknown {bad}; known: {list(EFFECT_NAMES)}")

    @classmethod
    def from_any(cls, options: DiagnoseOptions | Mapping[str, Any] | None) -> DiagnoseOptions:
        if options is None:
            return cls()
        if isinstance(options, DiagnoseOptions):
            return options
        if not isinstance(options, Mapping):
            raise ValueError("options: expected a mapping or DiagnoseOptions")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"options: unknown option(s) {unknown}; known: {sorted(known)}")
        opts = dict(options)
        if "effects" in opts:
            opts["effects"] = tuple(opts["effects"])
        return cls(**opts)


@dataclass
class Candidate:
    """One effect tried at one iteration (criteria dimensionless, rms in m)."""

    name: str
    params: dict[str, Any] | None
    criterion_holdout: float = float("inf")
    criterion_train: float = float("inf")
    score: float = 0.0
    holdout_rms: float = float("nan")
    earns_place: bool = False
    note: str = ""
    n_params: int = 0
    n_eff_holdout: float = 2.0
    holdout_rms_before: float = float("nan")
    criterion_rank: float = float("inf")
    evidence: dict[str, Any] = field(default_factory=dict)
    within_model_error: bool = False
    local: bool = False  # judged within event units (effects.Record.centred)
    size_rms: float = 0.0  # held-out RMS of its contribution (m)

    @property
    def removed_rms(self) -> float:
        """Held-out RMS the candidate removes, sqrt(MSE_before - MSE_after) (m)."""
        return float(np.sqrt(max(self.holdout_rms_before**2 - self.holdout_rms**2, 0.0)))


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


class AugmentedModel:
    """The nominal model with the effects in ``effects`` ({name: params}) added."""

    def __init__(self, rec: Record, effects: Mapping[str, Mapping[str, Any]]) -> None:
        self.rec = rec
        self.effects = dict(effects)

    def stage(self, name: str, x: np.ndarray) -> np.ndarray:
        eff = CATALOGUE[name]
        if name in self.effects:
            return eff.apply(x, self.effects[name], self.rec)
        return eff.nominal(x, self.rec)

    def stage_inputs(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Input of every stage, and the prediction (m)."""
        x = self.rec.v
        inputs = {}
        for name in STAGES:
            inputs[name] = x
            x = self.stage(name, x)
        return inputs, x

    def predict(self) -> np.ndarray:
        return self.stage_inputs()[1]

    def tail(self, after: str):
        """Function: output of stage ``after`` -> prediction (the stages after it)."""
        rest = STAGES[STAGES.index(after) + 1 :]

        def run(x: np.ndarray) -> np.ndarray:
            for name in rest:
                x = self.stage(name, x)
            return x

        return run


def _fill(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NaNs linearly interpolated; returns (filled, finite mask)."""
    ok = np.isfinite(x)
    if ok.all():
        return x.astype(float), ok
    if not ok.any():
        return np.zeros_like(x, dtype=float), ok
    idx = np.arange(x.size)
    return np.interp(idx, idx[ok], x[ok]), ok


def block_masks(n: int, n_blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, holdout) masks: contiguous blocks, the odd ones held out."""
    edges = window_edges(n, n_blocks)
    hold = np.zeros(n, dtype=bool)
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        if i % 2 == 1:
            hold[a:b] = True
    return ~hold, hold


def _criterion(r_before: np.ndarray, r_after: np.ndarray, mask: np.ndarray, tau: float, p: int):
    mb = float(np.mean(r_before[mask] ** 2))
    ma = float(np.mean(r_after[mask] ** 2))
    if mb == 0 or ma == 0:
        return (0.0 if ma >= mb else -np.inf), mb, ma
    n_eff = max(2.0, mask.sum() / tau)
    return n_eff * np.log(ma / mb) + p * np.log(n_eff), mb, ma


def _signals(run: RunData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    if not isinstance(run, RunData):
        raise ValueError(f"run: expected a RunData, got {type(run).__name__}")
    v = run.voltage
    if v is None:
        raise ValueError("run: no drive_voltage or voltage_command signal")
    if run.displacement is None:
        raise ValueError("run: no displacement signal")
    if len(run) < 50:
        raise ValueError(f"run: {len(run)} samples are too few to diagnose (need >= 50)")
    if not run.sample_rate_hz > 0:
        raise ValueError("run: unknown sample rate")
    temp = run.temperature
    if temp is not None and not np.any(np.isfinite(temp)):
        temp = None
    if temp is not None:
        temp = _fill(temp)[0]
    return run.time, v, run.displacement, temp


def _judge(cand: Candidate, y, y_cur, y_new, train, hold, p, rec: Record | None = None) -> None:
    """Criteria of ``cand`` (in place); with a ``local`` record (:meth:`Record.centred`)
    on the residuals with each event unit's mean removed, per set."""
    r_b, r_a = y - y_cur, y - y_new
    valid = train | hold
    if rec is not None and (
        (rec.local and rec.units is not None) or (rec.project and rec.nuisance is not None)
    ):
        cb, ca = np.zeros_like(r_b), np.zeros_like(r_a)
        for m in (train, hold):
            cb[m], ca[m] = rec.centred(r_b, m), rec.centred(r_a, m)
        r_b, r_a = cb, ca
    tau = correlation_time(r_a[valid])
    cand.criterion_holdout, mb, ma = _criterion(r_b, r_a, hold, tau, p)
    cand.criterion_train, *_ = _criterion(r_b, r_a, train, tau, p)
    cand.score = float(1.0 - ma / mb) if mb > 0 else 0.0
    cand.holdout_rms = float(np.sqrt(ma))
    cand.holdout_rms_before = float(np.sqrt(mb))
    cand.n_params = int(p)
    cand.n_eff_holdout = max(2.0, hold.sum() / tau)
    cand.earns_place = bool(cand.criterion_holdout < 0 and cand.criterion_train < 0 and ma < mb)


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


def _rank(tried: list[Candidate]) -> None:
    """criterion_rank of every fitted candidate (in place): the held-out criterion on one
    effective sample size, the best-fitting candidate's, so that candidates compare by
    held-out error and parameter count alone."""
    fitted = [c for c in tried if c.params is not None and np.isfinite(c.holdout_rms)]
    if not fitted:
        return
    n_ref = min(fitted, key=_ratio).n_eff_holdout
    for c in fitted:
        if c.holdout_rms_before > 0 and c.holdout_rms > 0:
            ratio = (c.holdout_rms / c.holdout_rms_before) ** 2
            c.criterion_rank = float(n_ref * np.log(ratio) + c.n_params * np.log(n_ref))


def _ratio(c: Candidate) -> float:
    """Held-out MSE after over before (each candidate on the residual it is judged on)."""
    if not c.holdout_rms_before > 0:
        return float("inf")
    return float((c.holdout_rms / c.holdout_rms_before) ** 2)


def _catch_all_prediction(tried: list[Candidate], y_cur: np.ndarray) -> np.ndarray:
    """The prediction of the best-fitting catch-all candidate (held-out RMS), else y_cur."""
    ca = [c for c in tried if c.name in CATCH_ALL and c.params is not None]
    ca = [c for c in ca if np.isfinite(c.holdout_rms) and c.holdout_rms < c.holdout_rms_before]
    return min(ca, key=lambda c: c.holdout_rms)._y if ca else y_cur  # type: ignore[attr-defined]


def _evidence(
    cand: Candidate,
    rec: Record,
    y_cur: np.ndarray,
    fs: float,
    y_catch: np.ndarray,
    catch_criterion: float,
    valid: np.ndarray,
) -> None:
    """The signature test of a candidate (in place), on the residual that the best
    catch-all refit leaves (``y_catch``): a signature counts only where a function of
    the input path cannot draw it.  A physical effect without its signature earns its
    place only if its held-out criterion beats every catch-all's (``catch_criterion``)."""
    if cand.params is None:
        return
    change = cand._y - y_cur  # type: ignore[attr-defined]
    if cand.name in PROJECTED_SIGNATURES and rec.nuisance is not None:
        # beyond the static refit: the residual and the signature's regressor both
        # projected off the nuisance basis, over the valid samples
        proj = dataclasses.replace(rec, local=False, project=True)
        x = change if cand.name == "thermal_drift" else -np.gradient(y_cur)
        cand.evidence = correlation_signature(
            PROJECTED_SIGNATURES[cand.name],
            proj.centred(rec.y - y_cur, valid),
            proj.centred(x, valid),
        )
    else:
        on_model = cand.name in CATCH_ALL or cand.name in SIGNATURE_REQUIRED
        r = rec.y - (y_cur if on_model else y_catch)
        cand.evidence = signature(
            cand.name, rec.t, rec.v, r, y_cur, change, rec.temperature, cand.params, fs
        )
    if cand.name == "saturation" and cand.evidence.get("present"):
        cand.evidence = {**cand.evidence, **_approach_flatness(rec.v, r, y_cur, cand.params)}
    specific = cand.name in ("creep", "vibration", "thermal_drift", "rate_dependence",
                             "time_delay")  # fmt: skip
    if cand.earns_place and cand.name in SIGNATURE_REQUIRED and not cand.evidence["present"]:
        cand.earns_place = False
        cand.note = f"no signature in the residual ({cand.evidence['test']})"
    if cand.earns_place and specific and not cand.evidence["present"]:
        if cand.criterion_rank < catch_criterion:
            cand.evidence["beats_catch_all"] = True  # no refit of the path does as well
        else:
            cand.earns_place = False
            cand.note = f"no signature in the residual ({cand.evidence['test']})"


def _approach_flatness(
    v: np.ndarray, r: np.ndarray, y_hat: np.ndarray, params: Mapping[str, Any]
) -> dict[str, Any]:
    """The saturation signature on the approach side only (evidence entries).

    A clip holds the actuator's input constant from the moment the drive crosses the
    limit, so the output is flat on the way to the drive's extremum as well as after it;
    a hysteresis of another family also flattens the output just after a reversal (its
    branch starts with the small reversible slope), which a clip then fits.  So each
    contiguous run beyond a fitted limit is cut at the drive's extremum within it and
    only its approach (the samples before the extremum: the drive still moving towards
    the limit's side) is tested (:func:`.evidence.saturation_signature`).  A run with no
    approach (a step beyond the limit) keeps the whole-run test.  Returns
    {"approach_ratio", "present"}.
    """
    lo, hi = float(np.min(params["_range"])), float(np.max(params["_range"]))
    ratios = []
    for key, side in (("v_max", 1.0), ("v_min", -1.0)):
        limit = float(params[key])
        if (side > 0 and not limit < hi) or (side < 0 and not limit > lo):
            continue
        beyond = side * (v - limit) >= 0
        keep = np.zeros_like(beyond)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], beyond.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            peak = a + int(np.argmax(side * v[a:b]))
            keep[a : (peak + 1 if peak - a >= 3 else b)] = True
        one = {**params, "v_min": lo, "v_max": hi, key: limit}
        v_cut = np.where(keep, v, limit - side * (hi - lo))  # outside: not beyond
        ratios.append(float(saturation_signature(v_cut, r, y_hat, one)["statistic"]))
    ratio = min(ratios, default=1.0)
    return {"approach_ratio": ratio, "present": bool(ratio <= FLAT_RATIO)}


def _allow(cand: Candidate, allowance: dict[str, Any] | None, stroke: float) -> None:
    """Catch-all gate against the model's own error (in place): a catch-all must remove
    more than ``MODEL_ERROR_MULTIPLE`` x the held-out RMS (fraction of stroke) it
    removes on the reference records; that test is its evidence.  (The time- and
    rate-dependent effects are judged beyond the static refit instead: their removal on
    the slow reference records says little about a faster measured run.)"""
    if allowance is None or cand.params is None:
        return
    limit = MODEL_ERROR_MULTIPLE * float(allowance["removed_fraction"].get(cand.name, 0.0))
    if cand.name not in CATCH_ALL:
        return
    own = float(allowance.get("holdout_rms_fraction", 0.0))
    before = cand.holdout_rms_before / stroke if stroke > 0 else 0.0
    cand.evidence = {
        "test": "removes more than on the reference records",
        "statistic": cand.removed_rms / stroke if stroke > 0 else 0.0,
        "z": 0.0,
        "present": bool(cand.removed_rms > limit * stroke and before > own),
        "limit_fraction_of_stroke": limit,
        "residual_fraction_of_stroke": before,
        "model_error_fraction_of_stroke": own,
    }
    if cand.earns_place and not cand.evidence["present"]:
        cand.earns_place = False
        cand.within_model_error = True
        cand.note = (
            f"within the model's own error: removes {cand.removed_rms:.3g} m held-out RMS "
            f"(the reference records allow {limit * stroke:.3g} m) of a residual "
            f"{before:.3g} x stroke (the references leave {own:.3g})"
        )


def diagnose(
    run: RunData,
    model: Mapping[str, Any],
    options: DiagnoseOptions | Mapping[str, Any] | None = None,
    references: Sequence[RunData] | None = None,
) -> Diagnosis:
    """Find the effects missing from ``model`` (a model tree as identify writes) that
    explain ``run`` (measured drive voltage V and displacement m); see the module
    docstring.  ``references``: calibration-like runs of the same actuator that the
    model was not fitted to (the null: what the model's own error looks like).  Raises
    ValueError naming the run signal or model part at fault."""
    opts = DiagnoseOptions.from_any(options)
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
    train, hold, scheme, units = validation_masks(v, opts.n_blocks)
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
    )


# play thresholds of the static refit basis, fractions of the input's excursion: a narrow
# play draws the branch shape just after a reversal, a wide one the loop's width
STATIC_REFIT_PLAYS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7)
STATIC_REFIT_DEAD_ZONES = (0.25, 0.5, 0.75)  # dead zones at these fractions of the output


def static_refit_basis(rec: Record) -> np.ndarray:
    """What a refit of the nominal static (hysteresis) model can draw, n x k (m).

    The model's own error on a record it was not fitted to is, for a rate-independent
    static model, mostly its loop shape: the sensitivities of the prediction to a
    correction of that static map span it.  Columns, each through the rest of the
    nominal chain (creep, mode): an offset, a gain (the static output u), play
    operators P_r[x] of the static stage's input x at r = STATIC_REFIT_PLAYS of its
    excursion (r = 0 the input itself; docs/models.md s.2) and one-sided dead zones of u
    at STATIC_REFIT_DEAD_ZONES of its range (Kuhnen 2003).  The time- and
    rate-dependent effects (``beyond_static``) are fitted and judged on what is
    orthogonal to these columns (:meth:`.effects.Record.centred`).
    """
    from piezo_openloop.core.hysteresis.play import play_operator_matrix

    aug = AugmentedModel(rec, {})
    inputs, _ = aug.stage_inputs()
    x = inputs["hysteresis"]
    u = inputs["hysteresis_asymmetry"]
    tail = aug.tail("hysteresis")
    zero = tail(np.zeros_like(x))
    span = float(np.max(np.abs(x - x[0])))
    phis = [u]
    if span > 0:
        r = [span * f for f in STATIC_REFIT_PLAYS]
        phis += list(play_operator_matrix(x, r, float(x[0])))
    lo, width = float(np.min(u)), float(np.ptp(u))
    phis += [np.maximum(u - (lo + f * width), 0.0) for f in STATIC_REFIT_DEAD_ZONES]
    cols = [np.ones_like(x)] + [tail(phi) - zero for phi in phis]
    return np.column_stack(cols)


def _sel(x: np.ndarray | None, mask: np.ndarray) -> np.ndarray | None:
    return None if x is None else x[mask]


def _public(params: Mapping[str, Any]) -> dict[str, Any]:
    """Parameters without the fit's private entries (keys starting with '_')."""
    return {k: v for k, v in params.items() if not k.startswith("_")}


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
        rec_e = dataclasses.replace(rec, local=eff.local, project=project)
        rec_f = dataclasses.replace(rec, local=eff.fit_local, project=project)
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
        cand = Candidate(name, params)
        _judge(cand, rec.y, y_cur, y_new, rec.train, hold, eff.n_params(params), rec_e)
        # judged on a shape (within event units, or beyond the static refit): its size
        # is its contribution (_gate)
        cand.local = bool((rec_e.local and rec_e.units is not None) or project)
        cand.size_rms = rms(y_new - y_cur, hold)
        cand._y = y_new  # type: ignore[attr-defined]
        tried.append(cand)
    return tried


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


def _gate(
    cand: Candidate,
    name: str,
    predictor: ModelPredictor,
    tried: list[Candidate],
    opts: DiagnoseOptions,
    stroke: float,
    floor: float,
    references: bool = False,
) -> None:
    """Practical significance of a candidate that passed the criterion (in place).

    Every effect must remove at least ``noise_multiple`` x the sensor noise floor of
    held-out RMS (an effect the sensor cannot resolve sample by sample is not named).  A
    refinement of a part the model has must remove at least ``refine_tolerance`` x the
    stroke beyond what the one-parameter ``static_gain`` removes (the ``hysteresis``
    correction contains a gain, so a gain error alone is ``static_gain``).
    """
    if not cand.earns_place:
        return
    mse_b, mse_a = cand.holdout_rms_before**2, cand.holdout_rms**2
    removed = float(np.sqrt(max(mse_b - mse_a, 0.0)))
    if cand.local:  # judged on a shape (event units, static refit): its size is its contribution
        removed = max(removed, cand.size_rms)
    if removed < opts.noise_multiple * floor:
        cand.earns_place = False
        cand.note = f"removes {removed:.3g} m held-out RMS, below the noise floor {floor:.3g} m"
        return
    if references or not _refines(name, predictor):
        return  # with reference records, the model's own error is measured (_allow)
    simpler = [c for c in tried if c.name == "static_gain" and c.params is not None]
    if name != "static_gain" and simpler and np.isfinite(simpler[0].holdout_rms):
        mse_b = min(mse_b, simpler[0].holdout_rms ** 2)
    extra = float(np.sqrt(max(mse_b - mse_a, 0.0)))
    if extra < opts.refine_tolerance * stroke:
        cand.earns_place = False
        cand.note = (
            f"refinement of the model's {name}: removes {extra:.3g} m held-out RMS beyond "
            f"a gain, below refine_tolerance x stroke ({opts.refine_tolerance * stroke:.3g} m)"
        )


def _refines(name: str, predictor: ModelPredictor) -> bool:
    """Whether effect ``name`` re-fits a part the nominal model already has (the gain of
    an identified hysteresis model is such a part: its re-identification error, below
    ``refine_tolerance`` x stroke, is not a missing effect)."""
    part = {"hysteresis": "hysteresis", "static_gain": "hysteresis", "creep": "creep",
            "vibration": "shaper"}.get(name)  # fmt: skip
    return part is not None and part in predictor.params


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


__all__ = [
    "AugmentedModel",
    "Candidate",
    "DiagnoseOptions",
    "Diagnosis",
    "block_masks",
    "diagnose",
]
